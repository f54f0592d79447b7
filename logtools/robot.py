"""The arm's links for the viewers, derived from the one robot description (sim_ode/robot/ffm_arm.urdf).

The URDF is parsed here (stdlib xml): the joint chain (origin xyz/rpy, axis), each link's collision
<cylinder> (the simulator reads it as a capsule along link z: a segment of the cylinder's length plus its
radius) and the base <box>. forward() places every link frame for a logged base pose and joint angles; the
result is checked against the simulator's own capsules (ffm.sim Simulator.capsule) by the tests. Nothing of
the model is restated here: change the URDF and the MCAP scene and the replay follow.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ffm import REPO

URDF = REPO / "sim_ode" / "robot" / "ffm_arm.urdf"


@dataclass
class Joint:
    name: str
    parent: str
    child: str
    kind: str                  # revolute, continuous, fixed
    xyz: np.ndarray            # origin in the parent frame
    rot: np.ndarray            # 3x3 origin rotation (from rpy)
    axis: np.ndarray


@dataclass
class Capsule:
    link: str
    center: np.ndarray         # in the link frame
    rot: np.ndarray            # 3x3: the capsule's axis is this rotation's z
    length: float              # of the segment (the cylinder's length)
    radius: float


@dataclass
class Robot:
    base: str
    base_box: np.ndarray                                 # edge lengths of the base's collision box
    joints: list = field(default_factory=list)           # in chain order, root first
    capsules: list = field(default_factory=list)
    _origin_quats: list | None = None                    # caches of local_quats
    _axes: list | None = None
    _xyz: list | None = None

    @property
    def frames(self) -> list[str]:
        return [self.base] + [j.child for j in self.joints]

    @property
    def moving(self) -> list[Joint]:
        return [j for j in self.joints if j.kind != "fixed"]


class RobotError(Exception):
    """The URDF cannot be used (missing, not XML, a tree the viewers do not handle)."""


def rpy_matrix(r, p, y) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def axis_angle(axis, angle) -> np.ndarray:
    x, y, z = np.asarray(axis, float) / np.linalg.norm(axis)
    c, s = np.cos(angle), np.sin(angle)
    C = 1 - c
    return np.array([[c + x * x * C, x * y * C - z * s, x * z * C + y * s],
                     [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
                     [z * x * C - y * s, z * y * C + x * s, c + z * z * C]])


def quat_matrix(q) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def matrix_quat(R) -> np.ndarray:
    """(w, x, y, z), w >= 0."""
    t = np.trace(R)
    if t > 0:
        s = 2 * np.sqrt(t + 1)
        q = np.array([s / 4, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * np.sqrt(1 + R[i, i] - R[j, j] - R[k, k])
        q = np.zeros(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = s / 4
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def _vec(el, attr, default):
    text = el.get(attr) if el is not None else None
    if text is None:
        return np.array(default, float)
    try:
        v = np.array([float(x) for x in text.split()], float)
    except ValueError:
        raise RobotError(f"bad {attr}=\"{text}\"") from None
    if v.size != len(default) or not np.all(np.isfinite(v)):
        raise RobotError(f"bad {attr}=\"{text}\"")
    return v


def load(path: str | Path = URDF) -> Robot:
    """The serial chain of the URDF from its root link."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise RobotError(f"{path}: {e}") from None
    links = {l.get("name"): l for l in root.findall("link")}
    joints = {}
    for j in root.findall("joint"):
        o = j.find("origin")
        joints[j.find("parent").get("link")] = Joint(
            j.get("name"), j.find("parent").get("link"), j.find("child").get("link"), j.get("type"),
            _vec(o, "xyz", [0, 0, 0]), rpy_matrix(*_vec(o, "rpy", [0, 0, 0])), _vec(j.find("axis"), "xyz", [1, 0, 0]))
    children = {j.child for j in joints.values()}
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise RobotError(f"{path}: expected one root link, found {roots}")
    rob = Robot(base=roots[0], base_box=np.zeros(3))
    name = roots[0]
    while name in joints:
        rob.joints.append(joints[name])
        name = joints[name].child
    for lname in rob.frames:
        col = links[lname].find("collision")
        if col is None:
            continue
        o, g = col.find("origin"), col.find("geometry")
        cyl, box = g.find("cylinder"), g.find("box")
        if cyl is not None:
            rob.capsules.append(Capsule(lname, _vec(o, "xyz", [0, 0, 0]), rpy_matrix(*_vec(o, "rpy", [0, 0, 0])),
                                        float(cyl.get("length")), float(cyl.get("radius"))))
        elif box is not None and lname == rob.base:
            rob.base_box = _vec(box, "size", [0, 0, 0])
    return rob


def forward(rob: Robot, base_pos, base_quat, joint_pos) -> dict:
    """Frame name -> (position (3,), rotation 3x3) in the inertial frame, for the base pose and the joint
    angles (one per moving joint, URDF convention, as robot_state_t.joint_pos)."""
    p, R = np.asarray(base_pos, float), quat_matrix(np.asarray(base_quat, float))
    out = {rob.base: (p, R)}
    q = iter(np.asarray(joint_pos, float))
    for j in rob.joints:
        p = p + R @ j.xyz
        R = R @ j.rot
        if j.kind != "fixed":
            R = R @ axis_angle(j.axis, next(q))
        out[j.child] = (p, R)
    return out


def local(rob: Robot, joint_pos) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """(parent, child, translation, rotation 3x3) of every joint for these joint angles: the transforms a
    viewer's frame tree holds."""
    out = []
    q = iter(np.asarray(joint_pos, float))
    for j in rob.joints:
        R = j.rot if j.kind == "fixed" else j.rot @ axis_angle(j.axis, next(q))
        out.append((j.parent, j.child, j.xyz, R))
    return out


def _qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def local_quats(rob: Robot, joint_pos) -> list[tuple[str, str, tuple, tuple]]:
    """local() with (w, x, y, z) quaternions, in plain floats (the per-state path of the MCAP scene)."""
    if rob._origin_quats is None:
        rob._origin_quats = [tuple(matrix_quat(j.rot)) for j in rob.joints]
        rob._axes = [tuple(j.axis / np.linalg.norm(j.axis)) for j in rob.joints]
        rob._xyz = [tuple(float(v) for v in j.xyz) for j in rob.joints]
    out = []
    k = 0
    for j, qo, ax, xyz in zip(rob.joints, rob._origin_quats, rob._axes, rob._xyz):
        if j.kind == "fixed":
            q = qo
        else:
            h = 0.5 * float(joint_pos[k])
            k += 1
            s = math.sin(h)
            q = _qmul(qo, (math.cos(h), ax[0] * s, ax[1] * s, ax[2] * s))
        out.append((j.parent, j.child, xyz, q))
    return out


def capsule_segments(rob: Robot, frames: dict) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """(p0, p1, radius) of every capsule in the inertial frame (the simulator's Simulator.capsule)."""
    out = []
    for c in rob.capsules:
        p, R = frames[c.link]
        mid, ax = p + R @ c.center, R @ c.rot[:, 2]
        out.append((mid - ax * c.length / 2, mid + ax * c.length / 2, c.radius))
    return out
