"""Time-optimal reference: the minimum time to capture of benchmark scenarios, by trajectory optimisation
of the joint-torque sequence, each result replayed in the simulator and judged by its own verdict.

    python -m ffm.training.time_optimal                         # every 10th benchmark scenario (20): the CSV
    python -m ffm.training.time_optimal --every 10 --limit 2    # the first two of them
    python -m ffm.training.time_optimal --scenarios a.scenario b.scenario --out runs/to.csv
    make time-optimal [EVERY=10] [LIMIT=N] [OUT=file.csv] [FIG=file.png]

The problem (docs/time_optimal.md): from the scenario's start (free-floating base, zero momentum, at rest)
find joint torques |tau_i| <= the URDF's effort limits, held for each 25 ms control period, that bring the
EE into the strict region (d <= strict_d_m, theta <= strict_theta_deg, sim_ode/verdict.conf) as early as
possible, keep it there until the arm is at rest (then zero torque holds it: at zero momentum a resting
arm stays at rest), with every link's capsule clear of the obstacle sphere at every control step, and the
simulator's 15 self pairs (base box and link capsules) clear of each other at every node.

The model is the URDF (sim_ode/robot/ffm_arm.urdf, parsed here, the simulator's one robot description) in
CasADi: the free-floating joint inertia H*(q) = H_mm - H_bm^T H_bb^-1 H_bm (zero momentum), the joint
dynamics the Euler-Lagrange equations of 0.5 qd^T H*(q) qd (the zero-momentum Routhian; their velocity term
by Newton-Euler on the full system, _newton_euler_bias), the base attitude integrated from the momentum
constraint, its position from the fixed centre of mass. tests/training/
test_time_optimal.py checks it against the simulator's reference dynamics (ffm.sim reference_joint_inertia,
reference_rollout) and forward kinematics.

Method: direct multiple shooting (RK4 inside each interval, torque constant per interval), IPOPT with the
exact Hessian (--hessian limited-memory: L-BFGS). Initial guess: the hold-avoid teacher's collision-free
flight (flown_guess; --guess straight: a joint-space move to the IK goal). Obstacle: squared distances of
points sampled along each capsule, the bound widened so that it is never optimistic (_smooth_obstacle_rows).
Self-collision: a separating plane per pair and node, variables of the NLP (_self_rows: exact for the convex
shapes, smooth, and SELF_MARGIN = 0.02 m kept at the nodes).
Stage 1: free time, 16 intervals to the entry and 4 for the hold to rest, minimise the entry time; solved
without the obstacle first, then with it, warm-started (the homotopy; --no-homotopy). Stage 2: intervals of
whole 25 ms control steps (_grid), at least the stage-1 time, warm-started from stage 1, a feasibility solve
(one step more if it fails, up to 2); its torques repeated per step (zoh) are exactly a 25 ms zero-order
hold. Margins: the optimiser aims inside d <= 0.04 m, theta <= 4 deg and keeps 0.01 m of obstacle clearance;
the reported time is never the optimiser's: it is the simulator's. Status (docs/time_optimal.md): 18 of the 20
verified (session 14). Where a replay collides with the obstacle, the whole optimisation once more with rows
between the nodes (run_one, --retry-between).

Plans (--plans DIR, make plan SCENARIO=file): a verified row's torques and the simulator's replay states as a plan
file (training/plan_file.py) that ffm-flight --controller plan flies. A plan at the full bounds flies as verified
but leaves its tracker no authority (2 ms of plant delay: half of them aborted, docs/time_optimal.md "Plans"); the
plans flown are made with --joint-rate-scale 0.1 --torque-scale 0.85.

Verification: the stage-2 torques replayed by ffm.sim.Simulator at the flight's default substep (zero-order
hold, 25 ms), zero torque after them, 400 steps (the 10 s episode); the verdict is
Simulator.episode_result(): strict_time_to_capture_s, strict_longest_hold_s, strict_success, collision.
"""
from __future__ import annotations

import argparse
import csv
import io
import math
import os
import sys
import time
import xml.etree.ElementTree as ET
import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
URDF = REPO / "sim_ode" / "robot" / "ffm_arm.urdf"
CONTROL_DT = 0.025
EPISODE_STEPS = 400
COLUMNS = ["scenario", "time_to_capture_s", "status", "optimised_entry_s", "stage2_steps", "verdict",
           "strict_success", "strict_longest_hold_s", "collision", "min_obstacle_clearance_m",
           "min_self_clearance_m", "min_distance_m", "time_estimate_s", "solve_s", "ipopt_iterations", "method"]


class TimeOptimalError(ValueError):
    """Bad input: the message names the field."""


# ------------------------------------------------------------------------------------------ the model


def _rpy(r, p, y):
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _origin(el):
    o = el.find("origin") if el is not None else None
    xyz = np.array([float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()])
    rpy = [float(v) for v in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
    return xyz, _rpy(*rpy)


@dataclass
class Body:
    name: str
    mass: float
    com: np.ndarray          # in the body frame
    com_rot: np.ndarray
    inertia: np.ndarray      # about the COM, in the inertial frame's axes
    capsule: tuple | None    # (p0, p1, radius) in the body frame
    box: tuple | None = None # (centre, half extents) in the body frame, axes aligned (the base's)


@dataclass
class Joint:
    origin_xyz: np.ndarray
    origin_rot: np.ndarray
    axis: np.ndarray
    effort: float
    velocity: float
    """the URDF's joint-rate limit, rad/s: a bound of the problem (the simulator does not enforce it, the flight
    runtime refuses states past twice it; without it the minimum-time optimum ran joint 6 at 26 rad/s, where
    the coarse RK4 is wrong: docs/time_optimal.md)"""


def parse_urdf(path: Path = URDF):
    """The serial chain base -> link1..6 -> tcp: bodies, revolute joints and the TCP offset, from the URDF."""
    root = ET.parse(path).getroot()
    links = {el.get("name"): el for el in root.findall("link")}
    joints = root.findall("joint")
    child_of = {j.find("parent").get("link"): j for j in joints}
    parents = {j.find("child").get("link") for j in joints}
    base = [n for n in links if n not in parents]
    if len(base) != 1:
        raise TimeOptimalError(f"urdf: expected one root link, got {base}")

    def body(name):
        el = links[name]
        inl = el.find("inertial")
        m, com, rot, inertia = 0.0, np.zeros(3), np.eye(3), np.zeros((3, 3))
        if inl is not None:
            com, rot = _origin(inl)
            m = float(inl.find("mass").get("value"))
            a = {k: float(inl.find("inertia").get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
            i_local = np.array([[a["ixx"], a["ixy"], a["ixz"]], [a["ixy"], a["iyy"], a["iyz"]],
                                [a["ixz"], a["iyz"], a["izz"]]])
            inertia = rot @ i_local @ rot.T
        cap, box = None, None
        col = el.find("collision")
        if col is not None and col.find("geometry/cylinder") is not None:
            cyl = col.find("geometry/cylinder")
            c, crot = _origin(col)
            half = crot @ np.array([0, 0, float(cyl.get("length")) / 2])
            cap = (c - half, c + half, float(cyl.get("radius")))
        if col is not None and col.find("geometry/box") is not None:
            c, crot = _origin(col)
            if not np.allclose(crot, np.eye(3)):
                raise TimeOptimalError(f"urdf: link {name!r}: a rotated collision box is not supported")
            size = np.array([float(v) for v in col.find("geometry/box").get("size").split()])
            box = (c, size / 2)
        return Body(name, m, com, rot, inertia, cap, box)

    bodies, chain, name = [body(base[0])], [], base[0]
    tcp = None
    while name in child_of:
        j = child_of[name]
        xyz, rot = _origin(j)
        name = j.find("child").get("link")
        if j.get("type") == "fixed":
            tcp = (xyz, rot)
            continue
        axis = np.array([float(v) for v in j.find("axis").get("xyz").split()])
        lim = j.find("limit")
        chain.append(Joint(xyz, rot, axis / np.linalg.norm(axis), float(lim.get("effort")), float(lim.get("velocity"))))
        bodies.append(body(name))
    if len(chain) != 6 or tcp is None:
        raise TimeOptimalError(f"urdf: expected 6 revolute joints and a fixed tcp joint, got {len(chain)}")
    return bodies, chain, tcp


def _skew(v):
    import casadi as ca
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))


def _inv3(A):
    """Inverse of a symbolic 3x3 matrix by its adjugate."""
    import casadi as ca
    a = [[A[i, j] for j in range(3)] for i in range(3)]
    cof = [[a[(i + 1) % 3][(j + 1) % 3] * a[(i + 2) % 3][(j + 2) % 3] - a[(i + 1) % 3][(j + 2) % 3] * a[(i + 2) % 3][(j + 1) % 3]
            for j in range(3)] for i in range(3)]
    det = a[0][0] * cof[0][0] + a[0][1] * cof[0][1] + a[0][2] * cof[0][2]
    return ca.vertcat(*[ca.horzcat(*[cof[j][i] / det for j in range(3)]) for i in range(3)])


def _axis_rot(axis, q):
    import casadi as ca
    k = ca.DM(axis)
    K = _skew(k)
    return ca.DM.eye(3) + ca.sin(q) * K + (1 - ca.cos(q)) * (K @ K)


def _quat_mat(qt):
    import casadi as ca
    w, x, y, z = qt[0], qt[1], qt[2], qt[3]
    return ca.vertcat(ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
                      ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
                      ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def _mat_quat(R):
    """Rotation matrix -> (w, x, y, z), the branch for w > 0 (the EE stays within 90 deg of... every use here
    compares it with a target by |dot|, so the sign does not matter)."""
    import casadi as ca
    w = ca.sqrt(ca.fmax(1 + R[0, 0] + R[1, 1] + R[2, 2], 1e-12)) / 2
    return ca.vertcat(w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w))


def _newton_euler_bias(bodies, coms, inertias, axes, twist, qd):
    """The velocity-product bias c(q, nu) = [c_b (6); c_m (6)] of the full free-floating system (base + 6
    links) in ArmModel's coordinates nu = [v_base, w_base, qd] and its mass matrix M: M nu_dot + c = [base
    wrench (force, moment about the base origin); joint torques]. Recursive Newton-Euler (O(n)) at zero
    accelerations (nu_dot = 0), no gravity.

    Frames: everything in the base frame, as the rest of ArmModel: coms[i], inertias[i] body i's COM and
    its inertia about the COM; axes[j] = (k_j, p_j) joint j's axis and a point on it; twist = (v, w) the
    base origin's velocity and the base's angular velocity. The dynamics do not depend on the base's pose,
    so the base frame is taken as an inertial frame that coincides with the base at this instant, and the
    velocities are spatial (Featherstone) vectors at its origin O: body i moves with (w_i, v_i), v_i the
    velocity of the body point at O. Why the base's acceleration is zero as a spatial vector, not as a
    classical one: v_base, w_base are body-fixed coordinates, d/dt (R' pdot) = R' pddot - w x v, and that
    is the linear part of Featherstone's spatial acceleration; so nu_dot = 0 means the base origin's
    classical acceleration is w x v. Joint j adds the motion s_j qd_j, s_j = (k_j, p_j x k_j); at qdd = 0 its
    rate is the parent's velocity cross s_j qd_j: (w x k, v x k + w x (p x k)) qd_j. Each body's force and
    moment about O are the rates of its momenta: F = m a_c, N = I_c alpha + w x I_c w + c x F, with a_c = a
    + alpha x c + w x v_c the COM's classical acceleration and v_c = v + w x c. Joint j's bias is its
    subtree's (N, F) along s_j; the base's is the sum over all bodies, (F, N) (the order of v, w).

    The zero-momentum reduction (ArmModel): the base rows Hbb nu_b_dot + Hbm qdd + c_b = 0 give nu_b_dot;
    put into the joint rows, H* qdd + c_m - X' c_b = u (X = Hbb^-1 Hbm). So c* = c_m - X' c_b at nu = (-X
    qd, qd), the zero-momentum twist. (Through the constraint instead, nu_b_dot = -X qdd - Xdot qd, the
    Xdot qd term is multiplied by Hmb - X' Hbb = 0.) It is the Euler-Lagrange term Hdot* qd - dT*/dq of
    T* = 0.5 qd' H* qd: tests/training/test_time_optimal.py holds the two equal to 1e-12 relative."""
    import casadi as ca
    v, w = twist[:3], twist[3:]
    a, alpha = ca.SX.zeros(3), ca.SX.zeros(3)      # the base's spatial acceleration: nu_dot = 0
    F, N, s = [], [], []
    for i, b in enumerate(bodies):
        if i > 0:                                   # body i hangs on joint i - 1
            k, p = axes[i - 1]
            pk = ca.cross(p, k)
            a = a + qd[i - 1] * (ca.cross(v, k) + ca.cross(w, pk))
            alpha = alpha + qd[i - 1] * ca.cross(w, k)
            v, w = v + qd[i - 1] * pk, w + qd[i - 1] * k
            s.append((k, pk))
        c, Ic = coms[i], inertias[i]
        v_c = v + ca.cross(w, c)
        Fi = b.mass * (a + ca.cross(alpha, c) + ca.cross(w, v_c))
        F.append(Fi)
        N.append(Ic @ alpha + ca.cross(w, Ic @ w) + ca.cross(c, Fi))
    tau = [None] * len(s)
    Fs, Ns = ca.SX.zeros(3), ca.SX.zeros(3)
    for i in range(len(bodies) - 1, -1, -1):      # the subtree sums, tip to base
        Fs, Ns = Fs + F[i], Ns + N[i]
        if i > 0:
            k, pk = s[i - 1]
            tau[i - 1] = ca.dot(k, Ns) + ca.dot(pk, Fs)
    return ca.vertcat(Fs, Ns, *tau)


class ArmModel:
    """The URDF's free-floating arm in CasADi. State x = [q (6), qd (6), base quaternion (4, w first)]."""

    def __init__(self, urdf: Path = URDF, rate_scale: float = 1.0, torque_scale: float = 1.0):
        """rate_scale: the joint-rate bound of the problem is the URDF's limit times this (0 < s <= 1). At 1
        the minimum on 000 spins the wrist at its 10 rad/s as a momentum wheel (docs/time_optimal.md); a
        smaller one is the reference for controllers that move smoothly. torque_scale: the torque bound of the
        problem is the URDF's effort limit times this (0 < s <= 1): below 1 a plan leaves the tracker's
        feedback that share of the actuators (a plan at the full bounds has none; docs/time_optimal.md)."""
        import casadi as ca
        if not (0.0 < rate_scale <= 1.0):
            raise TimeOptimalError(f"rate_scale: must be in (0, 1], got {rate_scale}")
        if not (0.0 < torque_scale <= 1.0):
            raise TimeOptimalError(f"torque_scale: must be in (0, 1], got {torque_scale}")
        self.bodies, self.joints, (tcp_xyz, tcp_rot) = parse_urdf(urdf)
        self.effort = np.array([j.effort for j in self.joints])
        self.torque_scale = float(torque_scale)
        self.torque_limit = self.effort * self.torque_scale
        self.rate_scale = float(rate_scale)
        self.velocity = np.array([j.velocity for j in self.joints]) * self.rate_scale
        q, qd = ca.SX.sym("q", 6), ca.SX.sym("qd", 6)
        # forward kinematics in the base frame
        R, p = ca.DM.eye(3), ca.DM.zeros(3)
        frames, axes = [(R, p)], []
        for i, j in enumerate(self.joints):
            p = p + R @ ca.DM(j.origin_xyz)
            R = R @ ca.DM(j.origin_rot)
            axes.append((R @ ca.DM(j.axis), p))
            R = R @ _axis_rot(j.axis, q[i])
            frames.append((R, p))
        R_tcp, p_tcp = frames[-1][0] @ ca.DM(tcp_rot), frames[-1][1] + frames[-1][0] @ ca.DM(tcp_xyz)
        # the 12x12 mass matrix in base coordinates, velocities [v_base, w_base, qd] (all in the base frame)
        M = ca.SX.zeros(12, 12)
        m_tot, mc = 0.0, ca.SX.zeros(3)
        coms, inertias = [], []        # each body's COM and inertia about it, base frame (Newton-Euler's too)
        for i, b in enumerate(self.bodies):
            Ri, pi = frames[i]
            r = pi + Ri @ ca.DM(b.com)
            Jr = ca.jacobian(r, q)
            Jw = ca.SX.zeros(3, 6)
            for k in range(i):             # joints 1..i move body i
                Jw[:, k] = axes[k][0]
            A = ca.horzcat(ca.SX.eye(3), -_skew(r), Jr)
            B = ca.horzcat(ca.SX.zeros(3, 3), ca.SX.eye(3), Jw)
            I_w = Ri @ ca.DM(b.inertia) @ Ri.T
            coms.append(r)
            inertias.append(I_w)
            M += b.mass * (A.T @ A) + B.T @ I_w @ B
            m_tot += b.mass
            mc += b.mass * r
        Hbb, Hbm, Hmm = M[:6, :6], M[:6, 6:], M[6:, 6:]
        # Hbb = [[m I, -m [c]x], [m [c]x, J]] (c: the COM in the base frame, J: the inertia about the base
        # origin): its inverse in closed form through the inertia about the COM, J_c = J + m [c]x [c]x
        c_b = mc / m_tot
        S = _skew(c_b)
        Jc = Hbb[3:, 3:] + m_tot * (S @ S)
        Jc_inv = _inv3(Jc)
        top = Hbm[:3, :] / m_tot
        w_part = Jc_inv @ (Hbm[3:, :] - m_tot * (S @ top))
        X = ca.vertcat(top + S @ w_part, w_part)          # Hbb^-1 Hbm
        Hs = Hmm - Hbm.T @ X
        self.H_free = ca.Function("H_free", [q], [Hs])
        self.H_fixed = ca.Function("H_fixed", [q], [Hmm])
        com_b = mc / m_tot                                  # the system's COM in the base frame
        # dynamics: the Euler-Lagrange equations of L = 0.5 qd' H*(q) qd, H*(q) qdd + c*(q, qd) = u. The
        # velocity-product term c* is not differentiated out of H* (that was Hdot qd - dT/dq by jtimes and
        # gradient, three quarters of the model's graph): it is the full free-floating system's bias by
        # Newton-Euler at the zero-momentum base twist, reduced: c* = c_m - X' c_b (_newton_euler_bias)
        u = ca.SX.sym("u", 6)
        twist = -X @ qd                                     # base twist, base frame
        c_full = _newton_euler_bias(self.bodies, coms, inertias, axes, twist, qd)
        cor = c_full[6:] - X.T @ c_full[:6]
        qdd = ca.solve(Hs, u - cor)
        qb = ca.SX.sym("qb", 4)
        w = twist[3:]
        qb_dot = 0.5 * ca.vertcat(-qb[1] * w[0] - qb[2] * w[1] - qb[3] * w[2],
                                  qb[0] * w[0] + qb[2] * w[2] - qb[3] * w[1],
                                  qb[0] * w[1] - qb[1] * w[2] + qb[3] * w[0],
                                  qb[0] * w[2] + qb[1] * w[1] - qb[2] * w[0])
        x = ca.vertcat(q, qd, qb)
        self.f = ca.Function("f", [x, u], [ca.vertcat(qd, qdd, qb_dot)])
        # world quantities: base attitude from x, base position from the fixed COM (com0: world COM)
        com0 = ca.SX.sym("com0", 3)
        Rb = _quat_mat(qb / ca.norm_2(qb))
        pb = com0 - Rb @ com_b
        ee_p = pb + Rb @ p_tcp
        ee_R = Rb @ R_tcp
        caps = []
        for i, b in enumerate(self.bodies):
            if b.capsule is None:
                continue
            Ri, pi = frames[i]
            caps.append((pb + Rb @ (pi + Ri @ ca.DM(b.capsule[0])), pb + Rb @ (pi + Ri @ ca.DM(b.capsule[1])),
                         b.capsule[2]))
        self.capsule_radii = [c[2] for c in caps]
        self.capsule_lengths = [float(np.linalg.norm(b.capsule[1] - b.capsule[0])) for b in self.bodies
                                if b.capsule is not None]
        self.world = ca.Function("world", [x, com0], [ee_p, _mat_quat(ee_R), pb, ca.horzcat(*[c[0] for c in caps]),
                                                      ca.horzcat(*[c[1] for c in caps])])
        self.com_base = ca.Function("com_base", [q], [com_b])
        # self-collision geometry in the base frame (distances do not depend on the base's pose): the
        # simulator's pairs, read from it (ffm.sim.self_pairs(), in Clearances.self_pairs order; their one
        # definition is sim_ode/robot_model.hpp self_collision_pairs: bodies a, b >= a + 2; 0 is the base's box)
        if self.bodies[0].box is None or any(b.capsule is None for b in self.bodies[1:]):
            raise TimeOptimalError("urdf: expected a box on the base and a capsule on every link")
        cb, hb = self.bodies[0].box
        self.box_vertices = np.array([cb + hb * np.array(sg) for sg in
                                      np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T]).T
        self.caps_base = ca.Function("caps_base", [q], [
            ca.horzcat(*[frames[i][1] + frames[i][0] @ ca.DM(self.bodies[i].capsule[0]) for i in range(1, 7)]),
            ca.horzcat(*[frames[i][1] + frames[i][0] @ ca.DM(self.bodies[i].capsule[1]) for i in range(1, 7)])])
        from ffm import sim as ffsim
        self.self_pairs = ffsim.self_pairs()

    def rk4(self, h: float | object, n_sub: int = 1):
        """x_next = F(x, u, h): n_sub RK4 steps of length h/n_sub, u held."""
        import casadi as ca
        x, u, hh = ca.MX.sym("x", 16), ca.MX.sym("u", 6), ca.MX.sym("h")
        dt, xk = hh / n_sub, x
        for _ in range(n_sub):
            k1 = self.f(xk, u)
            k2 = self.f(xk + dt / 2 * k1, u)
            k3 = self.f(xk + dt / 2 * k2, u)
            k4 = self.f(xk + dt * k3, u)
            xk = xk + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.Function("F", [x, u, hh], [xk])


# ------------------------------------------------------------------------------------------ the problem


@dataclass
class Problem:
    name: str
    q0: np.ndarray
    q_goal: np.ndarray
    target_pos: np.ndarray
    target_quat: np.ndarray
    obstacle_pos: np.ndarray
    obstacle_radius: float
    com0: np.ndarray
    time_estimate_s: float
    scenario: object


def compile_dynamics(model: ArmModel, flags: tuple[str, ...] = ("-O1",)) -> None:
    """model.f (the state derivative) as C compiled by gcc instead of CasADi's virtual machine, in place.
    CasADi's jit compiles the derivatives of it that the NLP asks for too (its forward and reverse
    derivatives, and theirs for the Hessian of the RK4 steps; not f.jacobian(), which the NLP does not
    call), each once per process; the values are the same expression's (the iterates of
    000's first IPOPT steps equal to the last printed digit), per IPOPT iteration about 3x less CPU
    (docs/time_optimal.md, session 14). The price: gcc once per process for each derivative as the
    solves first ask for it (8 functions, 63 MB of C: 20-30 min of wall on a busy 2-core machine), now once
    per machine: each object is kept by training/jit_cache.py (FFM_JIT_CACHE=DIR|off) and later processes
    copy it. -O0 measured slower than the virtual machine; -O2 was not tried."""
    import shutil
    import tempfile
    import casadi as ca
    if shutil.which("gcc") is None:
        raise TimeOptimalError("compile: gcc is not on PATH (make deps installs it; or pass --no-compile)")
    # the generated C and the libraries in a private directory (mode 0700, an unpredictable name: nobody else
    # can swap the library between its compile and its load). CasADi's default is the working directory,
    # which littered the checkout. CasADi removes its files when it unloads them (after atexit has run, so
    # the empty directory stays in the temporary directory).
    work = tempfile.mkdtemp(prefix="ffm-time-optimal-jit-")
    x, u = ca.SX.sym("x", 16), ca.SX.sym("u", 6)
    opts = {"flags": list(flags), "directory": work + os.sep}
    from ffm.training import jit_cache
    if jit_cache.cache_dir() is not None:
        # gcc through the content-addressed object cache (training/jit_cache.py): once per machine, not per process
        opts["compiler"] = jit_cache.wrapper_script(work)
    model.f = ca.Function("f", [x, u], [model.f(x, u)], {"jit": True, "compiler": "shell", "jit_options": opts})
    model.compiled_derivatives = {}


def keep_derivatives(model: ArmModel) -> int:
    """Hold every derivative function CasADi has made of model.f so far (and theirs, recursively) for the
    model's life; the number held. CasADi caches derivatives by weak reference: once a solve's NLP is gone,
    they are freed, and the next solve generated and compiled the same C again (measured: 16.8 MB of C, minutes
    of gcc, in every scenario). No-op for a model that compile_dynamics did not compile."""
    keep = getattr(model, "compiled_derivatives", None)
    if keep is None:
        return 0
    todo = [model.f]
    while todo:
        for name, fn in todo.pop().cache().items():
            if name not in keep:
                keep[name] = fn
                todo.append(fn)
    return len(keep)


PLAN_MAX_ESTIMATE_S = 9.0     # s: the 10 s episode less the 1 s hold


def load_problem(path: Path, kin=None) -> Problem:
    """A scenario file, validated by the one check (training/scenarios.py check_file); the start's world COM
    from the simulator itself (base and links at the reset)."""
    from ffm import sim as ffsim
    from ffm.training import scenarios
    kin = kin or scenarios.Kinematics()
    try:
        # the distribution's rules, but any torque-limited estimate that leaves the 1 s hold in the 10 s episode:
        # the benchmark keeps <= 7 s for margin; a mission's target (the paper's: 7.47 s) may be planned beyond it
        d = scenarios.check_file(path, cfg=scenarios.TaskConfig(max_capture_time_s=PLAN_MAX_ESTIMATE_S), kin=kin)
    except scenarios.ScenarioError as e:
        raise TimeOptimalError(str(e)) from None
    sc = d.scenario
    s = ffsim.Simulator()
    s.reset(sc, 0)
    st = s.state()
    v = lambda k: np.array(getattr(sc, k)[:], float)   # noqa: E731
    return Problem(Path(path).name, v("initial_joint_pos"), np.array(d.goal_joint_pos, float), v("target_pos"),
                   v("target_quat"), v("obstacle_pos"), float(sc.obstacle_radius), _world_com(s, st),
                   float(d.time_estimate_s), sc)


def _world_com(s, st) -> np.ndarray:
    """The system's COM in the world at the reset, from the simulator (base pose + the model's COM offset is
    the model's business; here the simulator's own link COMs, weighted by the URDF's masses)."""
    bodies, _, _ = parse_urdf()
    tot = sum(b.mass for b in bodies)
    c = np.array(st.base_pos) * bodies[0].mass
    for i in range(1, len(bodies)):
        c = c + s.link_com(i) * bodies[i].mass
    return c / tot


def _seg_point_dist(p0, p1, c):
    """The clamped segment-point distance (the former obstacle constraint: kinks at the clamp and the root)."""
    import casadi as ca
    d = p1 - p0
    t = ca.fmin(ca.fmax(ca.dot(c - p0, d) / ca.dot(d, d), 0), 1)
    return ca.norm_2(p0 + t * d - c)


SAMPLE_SPACING = 0.125   # m: the most between two sampled points of a capsule's segment


def capsule_samples(length: float, spacing: float = SAMPLE_SPACING) -> np.ndarray:
    """Where a capsule's segment is sampled for the smooth obstacle constraint: n >= 2 evenly spaced
    fractions in [0, 1], both ends included, at most `spacing` apart along the segment."""
    n = max(2, int(math.ceil(length / spacing - 1e-9)) + 1)
    return np.linspace(0.0, 1.0, n)


def sampled_min_sq_dist(p0, p1, c, fractions) -> float:
    """min over the sampled points p0 + t (p1 - p0) of |p - c|^2 (numbers or CasADi expressions alike)."""
    return min(float(np.sum((np.asarray(p0) + t * (np.asarray(p1) - np.asarray(p0)) - np.asarray(c)) ** 2))
               for t in fractions)


def _smooth_obstacle_rows(p0, p1, c, fractions, required: float, length: float):
    """Smooth obstacle constraints of one capsule: for every sampled point p, |p - c|^2 - (required^2 + (s/2)^2)
    >= 0, s the sample spacing. Why it is exact enough: the nearest point of the segment to c is an end (a
    sample) or the foot of the perpendicular, which lies within s/2 of a sample along the segment; by
    Pythagoras that sample is at |p - c|^2 <= dist^2 + (s/2)^2. So all rows >= 0 imply segment distance >=
    required (never optimistic), and demand at most sqrt(required^2 + (s/2)^2) - required more than it."""
    import casadi as ca
    half = length * (fractions[1] - fractions[0]) / 2
    return [ca.sumsqr(p0 + float(t) * (p1 - p0) - c) - (required ** 2 + half ** 2) for t in fractions]


SELF_MARGIN = 0.02   # m: the self clearance the optimiser keeps at its nodes (between them the replay judges)
PLANE_MODES = ("free", "fixed")


def _segments_closest(p0, p1, q0, q1):
    """The nearest points of the segments p0p1 and q0q1 (Ericson, Real-Time Collision Detection 5.1.9)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c, b = d1 @ r, d1 @ d2
    den = a * e - b * b
    s = float(np.clip((b * f - c * e) / den, 0.0, 1.0)) if den > 1e-15 else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, float(np.clip(-c / a, 0.0, 1.0))
    elif t > 1.0:
        t, s = 1.0, float(np.clip((b - c) / a, 0.0, 1.0))
    return p0 + s * d1, q0 + t * d2


def _closest_pair(model: "ArmModel", q):
    """The nearest points of body a's and body b's collision shapes in the base frame at the joint angles q,
    for every pair of model.self_pairs: [(point on a, point on b)]. Exact (the segment-box distance is
    convex along the segment: golden-section search to 1e-12), because a plane through inexact nearest
    points need not separate two long capsules (0.75 m links: 41 samples left a 0.039 m clearance 0.02 m on
    the wrong side). The separating planes start from these."""
    P0, P1 = (np.array(v) for v in model.caps_base(q))
    lo, hi = model.box_vertices.min(axis=1), model.box_vertices.max(axis=1)
    out = []
    for a, b in model.self_pairs:
        b0, b1 = P0[:, b - 1], P1[:, b - 1]
        if a > 0:
            out.append(_segments_closest(P0[:, a - 1], P1[:, a - 1], b0, b1))
            continue

        def gap(t):
            p = b0 + t * (b1 - b0)
            return float(np.sum((np.clip(p, lo, hi) - p) ** 2))
        x, y = 0.0, 1.0
        g = (math.sqrt(5) - 1) / 2
        while y - x > 1e-12:
            m1, m2 = y - g * (y - x), x + g * (y - x)
            if gap(m1) <= gap(m2):
                y = m2
            else:
                x = m1
        p = b0 + (x + y) / 2 * (b1 - b0)
        out.append((np.clip(p, lo, hi), p))
    return out


def _self_rows(opti, model: "ArmModel", Q, Q_guess: np.ndarray, margin: float = SELF_MARGIN,
               planes: str = "free") -> list:
    """Self-collision rows at the nodes Q (6, n): for every pair (a, b) of the simulator's and every node,
    a separating plane (n, beta) with |n| <= 1, body a's shape on the side n.x - beta >= r_a + margin/2 and
    body b's on beta - n.x >= r_b + margin/2. For convex shapes (a capsule is a segment widened by r; the box
    is its 8 vertices' hull) such a plane exists exactly when the clearance is >= margin (the separating
    hyperplane theorem), and the rows are smooth and bilinear, unlike the clearance itself.
    planes "free": the planes are variables of the NLP (exact), starting from the guess's closest points
    (Q_guess: the guess's joint angles). "fixed": the planes are those starting values, constants (a
    sufficient condition: each body stays on its side of the guess's plane), for a solve that refines a
    solution near the guess."""
    import casadi as ca
    if planes not in PLANE_MODES:
        raise TimeOptimalError(f"planes: {planes!r}: expected one of {PLANE_MODES}")
    n_nodes, n_pairs = Q.shape[1], len(model.self_pairs)
    P0, P1 = model.caps_base.map(n_nodes)(Q)
    n_init, b_init = np.zeros((3, n_pairs * n_nodes)), np.zeros(n_pairs * n_nodes)
    r = [0.0] + list(model.capsule_radii)          # body 0, the box, has no radius
    for k in range(n_nodes):
        nearest = _closest_pair(model, Q_guess[:, k])
        for j, (a, b) in enumerate(model.self_pairs):
            col = k * n_pairs + j
            pa, pb = nearest[j]
            g = pa - pb
            if np.linalg.norm(g) < 1e-6:       # the guess collides here: any plane, IPOPT moves it
                g = np.array([0.0, 0.0, 1.0])
            n_init[:, col] = g / np.linalg.norm(g)
            # between the two surfaces, the same slack on either side; the box does not move in the base
            # frame, so its side is made to hold exactly (a fixed plane then has no constant row)
            b_init[col] = (n_init[:, col] @ (pa + pb) - r[a] + r[b]) / 2
            if a == 0:
                b_init[col] = min(b_init[col], float(np.min(n_init[:, col] @ model.box_vertices)) - margin / 2)
    if planes == "free":
        Nv, Bv = opti.variable(3, n_pairs * n_nodes), opti.variable(1, n_pairs * n_nodes)
        opti.set_initial(Nv, n_init)
        opti.set_initial(Bv, b_init)
    else:
        Nv, Bv = ca.DM(n_init), ca.DM(b_init).T
    rows = []
    for k in range(n_nodes):
        for j, (a, b) in enumerate(model.self_pairs):
            col = k * n_pairs + j
            nv, beta = Nv[:, col], Bv[col]
            if a == 0:
                if planes == "free":
                    rows += [ca.dot(nv, ca.DM(v)) - beta - margin / 2 for v in model.box_vertices.T]
            else:
                rows += [ca.dot(nv, P0[:, k * 6 + a - 1]) - beta - (r[a] + margin / 2),
                         ca.dot(nv, P1[:, k * 6 + a - 1]) - beta - (r[a] + margin / 2)]
            rows += [beta - ca.dot(nv, P0[:, k * 6 + b - 1]) - (r[b] + margin / 2),
                     beta - ca.dot(nv, P1[:, k * 6 + b - 1]) - (r[b] + margin / 2)]
            if planes == "free":
                rows.append(1 - ca.dot(nv, nv))
    return rows


@dataclass
class Solution:
    ok: bool
    entry_s: float
    torques: np.ndarray      # (intervals, 6): one torque per shooting interval
    states: np.ndarray       # (16, intervals + 1)
    status: str
    h1: float = 0.0
    h2: float = 0.0
    steps: tuple = ()        # stage 2: (entry intervals, steps each, hold intervals, steps each)
    iterations: int = 0
    cpu_s: float = 0.0


@dataclass(frozen=True)
class Smoothing:
    """Stage 2's regulariser beyond its small torque norm (session 20, plans for a student). The time-optimal plans
    leave the light joints (1, 4, 5, 6: 0.1-40 kg m^2 against the heavy 130-165) free: they swing 3-6 rad back and
    forth for at most 1.5 rad of net travel, differently for starts 5 mrad apart (docs/time_optimal.md, session 20). These terms pick, among the
    trajectories that enter at stage 2's time, the one with the least joint motion and the smoothest torques."""
    rates: float = 0.0          # weight of the mean squared joint rate (each in units of its bound)
    torque_steps: float = 0.0   # weight of the mean squared torque step between intervals (units of the bound)
    time_slack: float = 0.0     # stage 2 enters this fraction later than stage 1 (room for the terms above)
    free_planes: bool = False   # stage 2's self-collision planes free (optimised), not fixed near stage 1's

    def __post_init__(self):
        for name in ("rates", "torque_steps", "time_slack"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= (1.0 if name == "time_slack" else 1e3)):
                raise TimeOptimalError(f"smoothing {name}: {v!r}: must be finite, >= 0 and at most "
                                       f"{1.0 if name == 'time_slack' else 1e3:g}")

    @property
    def active(self) -> bool:
        return self.rates > 0 or self.torque_steps > 0 or self.time_slack > 0 or self.free_planes

    def tag(self) -> str:
        """The method column's words and the stage-2 cache's suffix; empty when inactive."""
        return (f"smooth rates {self.rates:g}, torque steps {self.torque_steps:g}, time slack {self.time_slack:g}"
                + (", free planes" if self.free_planes else "") if self.active else "")


OBSTACLE_MODES = ("smooth", "segment", "none")
HESSIANS = ("exact", "limited-memory")


def _solve(model: ArmModel, pb: Problem, n1: int, n2: int, h1: float, h2: float, guess, margin_d: float,
           margin_theta_deg: float, free_time: bool, n_sub: int = 2, ob_margin: float = 0.01, max_iter: int = 150,
           quiet: bool = True, obstacle: str = "smooth", hessian: str = "limited-memory",
           self_planes: str = "free", self_margin: float = SELF_MARGIN, ob_between: int = 0,
           smooth: "Smoothing | None" = None) -> Solution:
    """One multiple-shooting NLP: n1 intervals to the entry, n2 of hold to rest, torque constant in each.
    free_time: the interval lengths are variables (h1, h2 their guesses), the objective the entry time;
    else they are fixed at h1, h2 (multiples of the control period) and the objective a small torque norm.
    obstacle: "smooth" (squared distances of sampled capsule points, _smooth_obstacle_rows), "segment" (the
    clamped segment distance) or "none" (the homotopy's first problem). smooth (fixed time only): the
    regulariser's joint-rate and torque-step terms (Smoothing)."""
    import casadi as ca
    if obstacle not in OBSTACLE_MODES:
        raise TimeOptimalError(f"obstacle: {obstacle!r}: expected one of {OBSTACLE_MODES}")
    if hessian not in HESSIANS:
        raise TimeOptimalError(f"hessian: {hessian!r}: expected one of {HESSIANS}")
    t_cpu = time.process_time()
    opti = ca.Opti()
    N = n1 + n2
    X, U = opti.variable(16, N + 1), opti.variable(6, N)
    if free_time:
        H1, H2 = opti.variable(), opti.variable()
        opti.subject_to(opti.bounded(0.02, H1, 0.5))
        opti.subject_to(opti.bounded(0.01, H2, 0.25))
        opti.set_initial(H1, h1)
        opti.set_initial(H2, h2)
        hs = ca.horzcat(*([H1] * n1 + [H2] * n2))
    else:
        H1, H2 = h1, h2
        hs = ca.DM([[h1] * n1 + [h2] * n2])
    F = model.rk4(None, n_sub=n_sub)
    x0 = np.concatenate([pb.q0, np.zeros(6), [1, 0, 0, 0]])
    opti.subject_to(X[:, 0] == x0)
    opti.subject_to(X[:, 1:] == F.map(N)(X[:, :-1], U, hs))
    lim = model.torque_limit
    opti.subject_to(opti.bounded(np.tile(-lim[:, None], (1, N)), U, np.tile(lim[:, None], (1, N))))
    vlim = np.tile(model.velocity[:, None], (1, N + 1))
    opti.subject_to(opti.bounded(-vlim, X[6:12, :], vlim))       # the URDF's joint rates, at every node
    opti.subject_to(X[6:12, N] == 0)
    ee_p, ee_q, _, c0, c1 = model.world.map(N + 1)(X, ca.repmat(ca.DM(pb.com0), 1, N + 1))
    pt, qt = ca.DM(pb.target_pos), ca.DM(pb.target_quat)
    cos_half = math.cos(math.radians(margin_theta_deg) / 2)
    for k in range(n1, N + 1):
        e = ee_p[:, k] - pt
        opti.subject_to(ca.dot(e, e) <= margin_d ** 2)
        opti.subject_to(ca.dot(ee_q[:, k], qt) ** 2 >= cos_half ** 2)
    nc = len(model.capsule_radii)
    oc = ca.DM(pb.obstacle_pos)
    rows = []
    if obstacle != "none" and ob_between > 0:      # the rows on the nodes and on the points between them
        Xo = obstacle_states(X, ob_between)
        _, _, _, c0, c1 = model.world.map(Xo.shape[1])(Xo, ca.repmat(ca.DM(pb.com0), 1, Xo.shape[1]))
        cols = range(Xo.shape[1])
    else:
        cols = range(1, N + 1)
    for k in cols if obstacle != "none" else ():
        for i in range(nc):
            req = model.capsule_radii[i] + pb.obstacle_radius + ob_margin
            p0, p1 = c0[:, k * nc + i], c1[:, k * nc + i]
            if obstacle == "segment":
                rows.append(_seg_point_dist(p0, p1, oc) - req)
            else:
                L = model.capsule_lengths[i]
                rows += _smooth_obstacle_rows(p0, p1, oc, capsule_samples(L), req, L)
    rows += _self_rows(opti, model, X[:6, 1:], np.asarray(guess[0])[:6, 1:], self_margin, self_planes)
    opti.subject_to(ca.vertcat(*rows) >= 0)
    if free_time:
        opti.minimize(n1 * H1 + 0.1 * n2 * H2 + 1e-4 * ca.sumsqr(U / lim[:, None]) / N)
    else:
        cost = 1e-3 * ca.sumsqr(U / lim[:, None]) / N              # feasibility, barely regularised
        if smooth is not None and smooth.rates > 0:                # joint rates in units of their bound
            cost += smooth.rates * ca.sumsqr(X[6:12, :] / vlim[:, :1]) / (N + 1)
        if smooth is not None and smooth.torque_steps > 0:         # torque steps in units of the bound
            cost += smooth.torque_steps * ca.sumsqr((U[:, 1:] - U[:, :-1]) / lim[:, None]) / max(N - 1, 1)
        opti.minimize(cost)
    Xg, Ug = guess
    opti.set_initial(X, Xg)
    opti.set_initial(U, Ug)
    opts = {"ipopt.max_iter": max_iter, "ipopt.tol": 1e-5, "ipopt.acceptable_tol": 1e-3,
            "ipopt.acceptable_iter": 5, "ipopt.hessian_approximation": hessian,
            "ipopt.print_level": 0 if quiet else 5, "print_time": False, "ipopt.sb": "yes"}
    opti.solver("ipopt", opts)
    try:
        sol = opti.solve()
        ok, getv, status = True, sol.value, "solved"
        st = sol.stats()
    except RuntimeError:
        getv, st = opti.debug.value, opti.debug.stats()
        status = str(st.get("return_status", "failed"))
        inf_pr = st.get("iterations", {}).get("inf_pr", [math.inf])[-1]
        # out of iterations on a feasible iterate: a valid (not converged) trajectory, said so in the status
        ok = status == "Maximum_Iterations_Exceeded" and inf_pr < 1e-5
        status = f"iteration limit, feasible (inf_pr {inf_pr:.1e})" if ok else status
    keep_derivatives(model)
    h1v, h2v = (float(getv(H1)), float(getv(H2))) if free_time else (h1, h2)
    return Solution(ok, n1 * h1v, np.array(getv(U)).T.reshape(N, 6), np.array(getv(X)), status, h1v, h2v,
                    iterations=int(st.get("iter_count", 0)), cpu_s=time.process_time() - t_cpu)


def _grid(t_total: float, n_lo: int, n_hi: int) -> tuple[int, int]:
    """(intervals, control steps per interval) covering at least t_total on the 25 ms grid, the fewest steps
    with an interval count in [n_lo, n_hi]."""
    m = max(1, int(math.ceil(t_total / CONTROL_DT - 1e-9)))
    while True:
        for n in range(n_lo, n_hi + 1):
            if m % n == 0:
                return n, m // n
        m += 1


def _resample(Xs, Us, t_old, t_new):
    """Piecewise-linear states and piecewise-constant torques from one grid to another."""
    Xn = np.stack([np.interp(t_new, t_old, Xs[r]) for r in range(Xs.shape[0])])
    idx = np.clip(np.searchsorted(t_old, t_new[:-1] + 1e-9, side="right") - 1, 0, len(Us) - 1)
    return Xn, Us[idx].T


def straight_guess(pb: Problem, n1: int, n2: int):
    """The former initial guess: a smooth joint-space move from the start to the scenario's IK solution in 0.8
    x its torque-limited estimate, then 0.4 s at rest; zero torque. (Xg, Ug, T1, Th)."""
    N = n1 + n2
    T1, Th = 0.8 * pb.time_estimate_s, 0.4
    t = np.concatenate([np.linspace(0, T1, n1 + 1), T1 + np.linspace(0, Th, n2 + 1)[1:]])
    s = np.clip(t / T1, 0, 1)
    s = 3 * s ** 2 - 2 * s ** 3
    q = pb.q0[:, None] + (pb.q_goal - pb.q0)[:, None] * s[None, :]
    qd = np.gradient(q, t, axis=1)
    qd[:, -1] = 0
    return np.vstack([q, qd, np.tile([[1], [0], [0], [0]], (1, N + 1))]), np.zeros((6, N)), T1, Th


def fly_teacher(pb: Problem, steps: int = EPISODE_STEPS, substep: float = 5e-4) -> dict:
    """The privileged hold-and-avoid teacher (training/baselines.py HoldAvoid) flown in-process on the
    scenario: the state x = [q, qd, base quaternion] before every step, its torque, d and theta."""
    from ffm import sim as ffsim
    from ffm.training.baselines import HoldAvoid
    sim = ffsim.Simulator(max_substep=substep)
    sim.reset(pb.scenario, 0)
    # the obstacle as the problem has it (with_plan_radius may have made it larger than the file's)
    teacher = HoldAvoid(assumed_radius=None if pb.obstacle_radius == float(pb.scenario.obstacle_radius)
                        else pb.obstacle_radius)
    xs, us, d, th = [], [], [], []
    for _ in range(steps + 1):
        st = sim.state()
        xs.append(np.concatenate([st.joint_pos, st.joint_vel, st.base_quat]))
        e = np.asarray(st.target_pos) - np.asarray(st.ee_pos)
        d.append(float(np.linalg.norm(e)))
        th.append(float(np.degrees(np.linalg.norm(ffsim.rotation_error(np.asarray(st.target_quat),
                                                                        np.asarray(st.ee_quat))))))
        if len(us) == steps:
            break
        u = teacher.torque(sim, sim.measured())
        us.append(u)
        sim.step(u)
    return {"x": np.array(xs).T, "u": np.array(us), "d": np.array(d), "theta_deg": np.array(th),
            "result": sim.episode_result().as_dict()}


def flown_guess(pb: Problem, n1: int, n2: int, d_in: float = 0.05, theta_in: float = 5.0, flown=None):
    """The initial guess from a collision-free flown trajectory (the teacher's, fly_teacher): its entry into
    the strict region (d <= d_in, theta <= theta_in; if it never enters, its closest approach) is the guess of
    the entry time T1, its states at the node times (linear between steps), its torque the mean over each
    interval; the hold phase the next 0.4 s. (Xg, Ug, T1, Th, flown)."""
    fl = flown if flown is not None else fly_teacher(pb)
    x, u, d, th = fl["x"], fl["u"], fl["d"], fl["theta_deg"]
    inside = np.flatnonzero((d <= d_in) & (th <= theta_in))
    k1 = int(inside[0]) if inside.size else int(np.argmin(d + 0.01 * th))
    T1, Th = max(k1, n1) * CONTROL_DT, 0.4
    t = np.concatenate([np.linspace(0, T1, n1 + 1), T1 + np.linspace(0, Th, n2 + 1)[1:]])
    t_steps = np.arange(x.shape[1]) * CONTROL_DT
    Xg = np.stack([np.interp(t, t_steps, x[r]) for r in range(x.shape[0])])
    Xg[:, 0] = np.concatenate([pb.q0, np.zeros(6), [1, 0, 0, 0]])
    Ug = np.zeros((6, n1 + n2))
    for j in range(n1 + n2):
        a, b = int(round(t[j] / CONTROL_DT)), max(int(round(t[j + 1] / CONTROL_DT)), int(round(t[j] / CONTROL_DT)) + 1)
        Ug[:, j] = u[min(a, len(u) - 1):min(b, len(u))].mean(axis=0) if a < len(u) else 0.0
    return Xg, Ug, T1, Th, fl


GUESSES = ("flown", "straight")
# RK4 substeps per stage-1 interval. 2 (0.14 s steps on 000) let the optimum spin joint 6 to 26 rad/s where
# RK4 is wrong: the same torques under 5 substeps leave defects of 1.0 rad/s (qd6), 0.45 (qd5), 0.26 rad (q6)
# and stage 2 could not repair them (inf_pr 18 -> 0.18 in 36 iterations). The joint-rate bound removed that
# one; with the self-collision rows (session 10) the optimum at 2 substeps again relied on the integrator:
# its torques replayed at 32 substeps per interval end 0.71 rad (chained) from its nodes, 0.68 at 4, and stage
# 2 stalled at inf_pr 0.3 for 40 iterations. So 4. Part of the cache key.
STAGE1_SUBSTEPS = 4


def obstacle_states(X, between: int = 0):
    """The states the obstacle rows look at, one per column: nodes 1..N of X (16, N + 1), and with between > 0
    that many points of the straight line from each node to the next, inside the interval (the quaternion
    normalised). Nodes alone let a fast link sweep through the obstacle between them (benchmark 130,
    validation 008 and 032: 0.10-0.12 m deep in the replay); the interpolated points are the retry's
    (run_one: where the replay collides)."""
    import casadi as ca
    cols = [X[:, k] for k in range(1, X.shape[1])]
    for k in range(X.shape[1] - 1):
        for j in range(1, between + 1):
            a = j / (between + 1)
            x = (1 - a) * X[:, k] + a * X[:, k + 1]
            q = x[12:16]
            cols.append(ca.vertcat(x[:12], q / ca.sqrt(ca.dot(q, q))) if isinstance(x, (ca.MX, ca.SX))
                        else np.concatenate([x[:12], q / np.linalg.norm(q)]))
    return ca.horzcat(*cols) if isinstance(cols[0], (ca.MX, ca.SX)) else np.stack(cols, axis=1)


def obstacle_slack(model: ArmModel, pb: Problem, X: np.ndarray, ob_margin: float = 0.01, between: int = 0) -> float:
    """The smallest smooth obstacle row (m^2) over nodes 1..N of the states X (16, N + 1) (and the points
    between them, obstacle_states): >= 0 where the capsules clear the obstacle as the NLP's rows demand."""
    X = np.concatenate([X[:, :1], obstacle_states(np.asarray(X), between)], axis=1)
    n = X.shape[1]
    _, _, _, c0, c1 = (np.array(v) for v in model.world.map(n)(X, np.tile(pb.com0[:, None], (1, n))))
    nc, worst = len(model.capsule_radii), math.inf
    for k in range(1, n):
        for i in range(nc):
            req = model.capsule_radii[i] + pb.obstacle_radius + ob_margin
            L = model.capsule_lengths[i]
            f = capsule_samples(L)
            half = L * (f[1] - f[0]) / 2
            worst = min(worst, sampled_min_sq_dist(c0[:, k * nc + i], c1[:, k * nc + i], pb.obstacle_pos, f)
                        - (req ** 2 + half ** 2))
    return worst


def optimise(model: ArmModel, pb: Problem, n1: int = 16, n2: int = 4, margin_d: float = 0.04,
             margin_theta_deg: float = 4.0, quiet: bool = True, guess: str = "flown", homotopy: bool = True,
             obstacle: str = "smooth", n_sub1: int | None = None, max_iter: int = 150, hessian: str = "exact",
             log=None, cache: Path | None = None, ob_between: int = 0,
             smooth: Smoothing | None = None) -> tuple[Solution, Solution | None]:
    """Stage 1 (free time) and stage 2 (interval lengths whole multiples of the 25 ms control period, so the
    torque sequence is exactly a 25 ms zero-order hold); (stage 1, stage 2 or None). guess: "flown" (the
    teacher's trajectory, flown_guess) or "straight" (straight_guess). homotopy: stage 1 solved without the
    obstacle first, then with it warm-started from that solution (stage 1's iterations and CPU are both's).
    ob_between: obstacle rows also at that many points between the nodes (obstacle_states; the retry).
    smooth: stage 2's extra regulariser (Smoothing); stage 1, and its cache, do not depend on it."""
    if guess not in GUESSES:
        raise TimeOptimalError(f"guess: {guess!r}: expected one of {GUESSES}")
    if obstacle not in OBSTACLE_MODES:
        raise TimeOptimalError(f"obstacle: {obstacle!r}: expected one of {OBSTACLE_MODES}")
    s1 = load_stage1(cache) if cache is not None else None
    if s1 is not None:
        if log:
            log(f"stage 1 from {cache}: entry {s1.entry_s:.3f} s")
        s2 = load_solution(stage2_cache(cache, smooth))
        if s2 is not None:
            if log:
                log(f"stage 2 from {stage2_cache(cache, smooth)}: {len(zoh(s2))} steps")
            return s1, s2
        return s1, _cached_stage2(cache, _stage2(model, pb, s1, n1, n2, margin_d, margin_theta_deg, quiet, max_iter,
                                                  hessian, obstacle, log, ob_between, smooth), smooth)
    n_sub1 = STAGE1_SUBSTEPS if n_sub1 is None else n_sub1
    Xg, Ug, T1, Th = (flown_guess(pb, n1, n2) if guess == "flown" else straight_guess(pb, n1, n2))[:4]
    common = dict(margin_d=margin_d, margin_theta_deg=margin_theta_deg, quiet=quiet, max_iter=max_iter,
                  hessian=hessian, ob_between=ob_between)
    h1, h2 = T1 / n1, Th / n2
    it, cpu, stages = 0, 0.0, []
    if homotopy and obstacle != "none":
        s0 = _solve(model, pb, n1, n2, h1, h2, (Xg, Ug), free_time=True, n_sub=n_sub1, obstacle="none", **common)
        it, cpu = s0.iterations, s0.cpu_s
        stages.append(f"obstacle-free {s0.status}, {s0.iterations} it, entry {s0.entry_s:.3f} s")
        if log:
            log(stages[-1])
        if s0.ok:
            Xg, Ug, h1, h2 = s0.states, s0.torques.T, s0.h1, s0.h2
    slack = obstacle_slack(model, pb, Xg, between=ob_between) if homotopy and obstacle == "smooth" and s0.status == "solved" else -1.0
    if slack > 1e-9:
        # the obstacle-free optimum clears the obstacle strictly at every node: it is a KKT point of the
        # problem with the obstacle too (its rows inactive, multipliers zero), and IPOPT's restart would only
        # move it off and back (000: 51 iterations, 4.454 -> 4.448 s)
        s1 = s0
        s1.status = f"solved (obstacle inactive: slack {slack:.2e} m^2)"
        if log:
            log(s1.status)
    else:
        s1 = _solve(model, pb, n1, n2, h1, h2, (Xg, Ug), free_time=True, n_sub=n_sub1, obstacle=obstacle, **common)
        s1.iterations += it
        s1.cpu_s += cpu
    if log:
        log(f"stage 1 {s1.status}, {s1.iterations} it, {s1.cpu_s:.1f} CPU s, entry {s1.entry_s:.3f} s")
    if not s1.ok:
        return s1, None
    if cache is not None:
        save_stage1(cache, s1)
    return s1, _cached_stage2(cache, _stage2(model, pb, s1, n1, n2, margin_d, margin_theta_deg, quiet, max_iter,
                                              hessian, obstacle, log, ob_between, smooth), smooth)


def _stage2(model, pb, s1, n1, n2, margin_d, margin_theta_deg, quiet, max_iter, hessian, obstacle, log,
            ob_between=0, smooth: Smoothing | None = None):
    common = dict(margin_d=margin_d, margin_theta_deg=margin_theta_deg, quiet=quiet, max_iter=max_iter,
                  hessian=hessian, ob_between=ob_between)
    t_old = np.concatenate([np.arange(n1 + 1) * s1.h1, s1.entry_s + np.arange(1, n2 + 1) * s1.h2])
    # at least as many intervals as stage 1 had: coarser torque steps cannot follow a time-optimal (nearly
    # bang-bang) profile (000: 10 intervals of 18 steps for stage 1's 16 started stage 2 at inf_pr 28)
    m2n, m2k = _grid(n2 * s1.h2, n2, n2 + 4)
    s2 = None
    for extra in range(3):
        slack = smooth.time_slack * s1.entry_s if smooth is not None else 0.0
        m1n, m1k = _grid(s1.entry_s + slack + extra * CONTROL_DT, n1, n1 + 8)
        h1, h2 = m1k * CONTROL_DT, m2k * CONTROL_DT
        t_new = np.concatenate([np.arange(m1n + 1) * h1, m1n * h1 + np.arange(1, m2n + 1) * h2])
        t_old_scaled = t_old * (m1n * h1 / s1.entry_s) if t_new[m1n] != s1.entry_s else t_old
        Xn, Un = _resample(s1.states, s1.torques, t_old_scaled, t_new)
        # the self rows on fixed planes through the closest points of stage 1's trajectory, at half its margin: a
        # refinement near stage 1 (the free planes at the full margin did not converge here: 000's inf_pr stuck at
        # 0.3-0.5 for 40 iterations)
        s2 = _solve(model, pb, m1n, m2n, h1, h2, (Xn, Un), free_time=False,
                    n_sub=max(2, int(math.ceil(max(m1k, m2k) / 2))), obstacle=obstacle,
                    self_planes="free" if smooth is not None and smooth.free_planes else "fixed",
                    self_margin=SELF_MARGIN / 2, smooth=smooth, **common)
        s2.steps = (m1n, m1k, m2n, m2k)
        if log:
            log(f"stage 2 +{extra}: {s2.status}, {s2.iterations} it, {s2.cpu_s:.1f} CPU s, {m1n}x{m1k}+{m2n}x{m2k} steps")
        if s2.ok:
            break
    return s2


def save_stage1(path: Path, s1: Solution) -> None:
    """A solved stage 1 (arrays only, no pickle), so that a stopped run does not solve it again."""
    from ffm.fileio import atomic_write_via
    atomic_write_via(path, lambda tmp: np.savez(tmp, states=s1.states, torques=s1.torques,
                                                 scalars=np.array([s1.entry_s, s1.h1, s1.h2, s1.iterations,
                                                                   s1.cpu_s])), suffix=".npz")


def load_stage1(path: Path) -> Solution | None:
    if not Path(path).exists():
        return None
    with np.load(path, allow_pickle=False) as z:
        e, h1, h2, it, cpu = (float(v) for v in z["scalars"])
        return Solution(True, e, z["torques"], z["states"], "solved (cached)", h1, h2, iterations=int(it),
                        cpu_s=cpu)


def stage2_cache(stage1_path: Path, smooth: Smoothing | None = None) -> Path:
    """Where a solved stage 2 is kept, beside its stage 1 (same key: a stage 2 is a function of its stage 1 and,
    where active, of its Smoothing, whose own hash then ends the name)."""
    p = Path(stage1_path)
    name = p.name.replace("-stage1-", "-stage2-")
    if smooth is not None and smooth.active:
        import hashlib
        name = name.replace(".npz", "-" + hashlib.sha256(smooth.tag().encode()).hexdigest()[:8] + ".npz")
    return p.with_name(name)


def _cached_stage2(cache: Path | None, s2: Solution | None, smooth: Smoothing | None = None) -> Solution | None:
    """Keep a solved stage 2 (its torques are what a plan file flies: --plans on a later run needs no solve)."""
    if cache is not None and s2 is not None and s2.ok:
        from ffm.fileio import atomic_write_via
        atomic_write_via(stage2_cache(cache, smooth), lambda tmp: np.savez(
            tmp, states=s2.states, torques=s2.torques, steps=np.array(s2.steps, dtype=np.int64),
            scalars=np.array([s2.entry_s, s2.h1, s2.h2, s2.iterations, s2.cpu_s])), suffix=".npz")
    return s2


def load_solution(path: Path) -> Solution | None:
    """A stage 2 _cached_stage2 kept, or None."""
    if not Path(path).exists():
        return None
    with np.load(path, allow_pickle=False) as z:
        e, h1, h2, it, cpu = (float(v) for v in z["scalars"])
        steps = tuple(int(v) for v in z["steps"])
        if len(steps) != 4 or min(steps) < 1:
            raise TimeOptimalError(f"{path}: steps {steps}: not a stage 2 (4 positive counts)")
        return Solution(True, e, z["torques"], z["states"], "solved (cached)", h1, h2, steps=steps,
                        iterations=int(it), cpu_s=cpu)


def zoh(sol: Solution) -> np.ndarray:
    """The stage-2 torques on the 25 ms control grid: (steps, 6)."""
    m1n, m1k, m2n, m2k = sol.steps
    return np.concatenate([np.repeat(sol.torques[:m1n], m1k, axis=0), np.repeat(sol.torques[m1n:], m2k, axis=0)])


# ------------------------------------------------------------------------------------------ verification


HOLDS = ("zero", "hold-avoid")


def verify(pb: Problem, torques: np.ndarray, steps: int = EPISODE_STEPS, hold: str = "zero") -> dict:
    """Replay torques (zero-order hold, one row per 25 ms step) in the simulator at the flight's default
    substep for steps steps; the simulator's episode result. After the torques: zero torque (hold="zero"), or
    the hold-and-avoid teacher (training/baselines.py HoldAvoid) flying on from the state they leave
    (hold="hold-avoid": the hand-over, for when the model's small mismatch lets the arm drift out of the
    strict region after the optimised torques have brought it in and to rest)."""
    from ffm import sim as ffsim
    if hold not in HOLDS:
        raise TimeOptimalError(f"hold: {hold!r}: expected one of {HOLDS}")
    s = ffsim.Simulator()
    s.reset(pb.scenario, 0)
    z = np.zeros(6)
    teacher = None
    if hold == "hold-avoid":
        from ffm.training.baselines import HoldAvoid
        teacher = HoldAvoid()
    for k in range(steps):
        if k < len(torques):
            s.step(torques[k])
        else:
            s.step(z if teacher is None else teacher.torque(s, s.measured()))
    return s.episode_result().as_dict()


def replay_states(pb: Problem, torques: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The simulator's joint angles and rates at the start of each torque step of the replay (what verify
    flies): (steps, 6) each, the reference a plan file carries for the C tracker's feedback."""
    from ffm import sim as ffsim
    s = ffsim.Simulator()
    s.reset(pb.scenario, 0)
    q, qd = np.zeros((len(torques), 6)), np.zeros((len(torques), 6))
    for k in range(len(torques)):
        st = s.state()
        q[k], qd[k] = st.joint_pos, st.joint_vel
        s.step(torques[k])
    return q, qd


def write_plan(plans_dir: Path, pb: Problem, torques: np.ndarray) -> Path:
    """The plan file of a verified row: plans_dir/<scenario stem>.plan (training/plan_file.py's format):
    the stage-2 torques, the replay's states, and for the hold after them the scenario's obstacle radius."""
    from ffm import sim as ffsim
    from ffm.training import plan_file
    q, qd = replay_states(pb, torques)
    return plan_file.write_plan(plan_path(plans_dir, pb.name), torques, q, qd,
                                start_joint_pos=pb.q0, target_pos=pb.target_pos, target_quat=pb.target_quat,
                                obstacle_radius_m=pb.obstacle_radius, effort_limits=ffsim.Simulator().effort_limits())


def plan_path(plans_dir: Path, scenario_name: str) -> Path:
    """The one naming rule of plan files: DIR/<scenario stem>.plan (write_plan, --resume, eval-set --plans)."""
    return Path(plans_dir) / (Path(scenario_name).stem + ".plan")


def handed_over(r_zero: dict, r_hold: dict, n_torque_steps: int, period: float = CONTROL_DT) -> bool:
    """Whether the hand-over's result counts as the reference: strict in the simulator's verdict, and the
    strict region entered while the optimised torques still flew (at or before their last step), so that the
    time is the optimised one, not the teacher's; only asked where the zero-torque replay is not strict."""
    if r_zero.get("strict_success") or not r_hold.get("strict_success"):
        return False
    return float(r_hold["strict_time_to_capture_s"]) <= n_torque_steps * period + 1e-9


def method_name(guess: str, obstacle: str, homotopy: bool, hessian: str, rate_scale: float = 1.0,
                torque_scale: float = 1.0, plan_radius: float | None = None, smooth: Smoothing | None = None) -> str:
    """The CSV's method column: what produced the row (--resume keeps only rows of the same method)."""
    if smooth is not None and smooth.active:
        return method_name(guess, obstacle, homotopy, hessian, rate_scale, torque_scale, plan_radius) + \
            "; " + smooth.tag()
    rate = "joint-rate bound" + ("" if rate_scale == 1.0 else f" x {rate_scale:g}") + \
        ("" if torque_scale == 1.0 else f"; torque bound x {torque_scale:g}")
    radius = "" if plan_radius is None else f"; obstacle planned as radius {plan_radius:g} m"
    return (f"{guess} guess; {obstacle} obstacle{'; homotopy' if homotopy else ''}; {hessian} Hessian; {rate}; "
            f"self-collision planes{radius}")


def with_plan_radius(pb: Problem, radius: float | None) -> Problem:
    """The problem with the obstacle optimised as a sphere of radius (m) about the same centre: a plan whose route
    is a function of what the flight observation carries (the obstacle's centre; it carries no radius), for a
    student to learn. Never smaller than the file's radius: the replay (verify) flies the file's scenario, so the
    plan is judged against the true obstacle, with the difference as extra margin."""
    if radius is None:
        return pb
    if not (math.isfinite(radius) and radius >= pb.obstacle_radius - 1e-12):
        raise TimeOptimalError(f"{pb.name}: --plan-obstacle-radius {radius:g} m is smaller than its obstacle's "
                               f"{pb.obstacle_radius:g} m: a plan must not assume less obstacle than there is")
    return dataclasses.replace(pb, obstacle_radius=float(radius))


# where the replay collides with the obstacle, the retry's obstacle rows at this many points between the nodes
OB_RETRY_BETWEEN = 3


def run_one(model: ArmModel, path: Path, kin=None, quiet: bool = True, guess: str = "flown",
            homotopy: bool = True, obstacle: str = "smooth", max_iter: int = 150, hessian: str = "exact",
            log=None, cache_dir: Path | None = None, plans_dir: Path | None = None,
            retry_between: int = OB_RETRY_BETWEEN, plan_radius: float | None = None,
            smooth: Smoothing | None = None) -> dict:
    """One scenario's row; with plans_dir, a verified row's plan file is written there too (write_plan).
    Where the replay collides with the obstacle (a link through it between two nodes, where the rows do not
    look), the whole optimisation once more with obstacle rows at retry_between points between the nodes
    (0: no retry); the status says so."""
    t0 = time.process_time()
    pb = with_plan_radius(load_problem(path, kin), plan_radius)
    method = method_name(guess, obstacle, homotopy, hessian, model.rate_scale, model.torque_scale, plan_radius, smooth)
    stage1_method = method_name(guess, obstacle, homotopy, hessian, model.rate_scale, model.torque_scale, plan_radius)
    row = {}
    for between in (0, retry_between) if retry_between > 0 and obstacle != "none" else (0,):
        cache = None
        if cache_dir is not None:
            import hashlib
            key = hashlib.sha256((Path(path).read_text() + stage1_method + f"{max_iter} {STAGE1_SUBSTEPS}"
                                  + (f" between {between}" if between else "")).encode()).hexdigest()[:16]
            cache = Path(cache_dir) / f"{pb.name}-stage1-{key}.npz"
        if between and log:
            log(f"the replay collides with the obstacle: again with obstacle rows at {between} points between the nodes")
        s1, s2 = optimise(model, pb, quiet=quiet, guess=guess, homotopy=homotopy, obstacle=obstacle,
                          max_iter=max_iter, hessian=hessian, log=log, cache=cache, ob_between=between, smooth=smooth)
        row, r, u = _judge(pb, s1, s2, method, log)
        if between:      # "verified" -> "verified (obstacle rows between nodes)", "x (y)" -> "x (y; obstacle ...)"
            st = row["status"]
            note = "obstacle rows between nodes"
            row["status"] = st[:-1] + f"; {note})" if st.endswith(")") else f"{st} ({note})"
        if r is None or not (r["collision"] and r["min_obstacle_clearance_m"] < 0):
            break
    if plans_dir is not None and is_verified(row.get("status")):
        write_plan(plans_dir, pb, u)
    row["solve_s"] = round(time.process_time() - t0, 1)
    return row


def _judge(pb: Problem, s1: Solution, s2: Solution | None, method: str, log=None) -> tuple[dict, dict | None, np.ndarray | None]:
    """The row of one optimisation (the simulator's verdict of its torques, with the hand-over), the
    verify result (None without a solution) and the torques."""
    row = {"scenario": pb.name, "time_estimate_s": round(pb.time_estimate_s, 3),
           "optimised_entry_s": round(s1.entry_s, 4) if s1.ok else "", "stage2_steps": "",
           "ipopt_iterations": f"{s1.iterations}+{s2.iterations if s2 is not None else 0}", "method": method}
    u = None
    if s2 is None or not s2.ok:
        row.update({"status": f"no solution ({'stage 1' if s2 is None else 'stage 2'}: "
                              f"{(s1 if s2 is None else s2).status})", "time_to_capture_s": ""})
        return row, None, None
    u = zoh(s2)
    row["stage2_steps"] = len(u)
    r = verify(pb, u)
    hand_over = False
    if not r["strict_success"]:
        r_hold = verify(pb, u, hold="hold-avoid")
        if handed_over(r, r_hold, len(u)):
            r, hand_over = r_hold, True
            if log:
                log(f"the zero-torque replay is not strict; handed over to hold-avoid after the torques: strict entry "
                    f"{r['strict_time_to_capture_s']:.3f} s")
    t = r["strict_time_to_capture_s"]
    row.update({"verdict": r["verdict_name"], "strict_success": r["strict_success"],
                "strict_longest_hold_s": round(r["strict_longest_hold_s"], 3), "collision": r["collision"],
                "min_obstacle_clearance_m": round(r["min_obstacle_clearance_m"], 4),
                "min_self_clearance_m": round(r["min_self_clearance_m"], 4),
                "min_distance_m": round(r["min_distance_m"], 4)})
    if r["strict_success"]:
        row.update({"status": "verified (held by hold-avoid after the torques)" if hand_over else "verified",
                    "time_to_capture_s": round(t, 3)})
    else:
        row.update({"status": "not verified (" + ("collision" if r["collision"] else
                                                  f"strict hold {r['strict_longest_hold_s']:.2f} s") + ")",
                    "time_to_capture_s": ""})
    return row, r, u


def select(set_name: str, every: int, limit: int) -> list[Path]:
    from ffm.training import scenarios
    files = scenarios.set_files(set_name)[::every]
    return files[:limit] if limit else files


def write_csv(path: Path, rows: list[dict]) -> None:
    from ffm.fileio import atomic_write_text
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k, "") for k in COLUMNS})
    atomic_write_text(path, buf.getvalue())


def read_csv(path: Path) -> list[dict]:
    """The rows of a CSV write_csv wrote (for --resume); a file without the columns is refused, naming it."""
    with open(path, newline="") as fh:
        r = csv.DictReader(fh)
        if r.fieldnames != COLUMNS:
            raise TimeOptimalError(f"--resume: {path}: not this tool's columns ({r.fieldnames})")
        return list(r)


def is_verified(status) -> bool:
    """A row's status says its time counts: "verified", or "verified (...)" saying how it was held. The one
    rule: --resume, the figure, the summary line and eval-set's --reference all ask this."""
    return str(status or "").strip().startswith("verified")


def kept_rows(rows: list[dict], method: str) -> dict[str, dict]:
    """What --resume keeps of an earlier CSV, by scenario: the verified rows of this method. Any other row
    (not verified, no solution, another method) is optimised again; its stage 1 comes from the cache."""
    return {r["scenario"]: r for r in rows
            if r.get("method") == method and is_verified(r.get("status"))}


def figure(path: Path, rows: list[dict]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ffm.fileio import atomic_write_via
    ok = [r for r in rows if is_verified(r.get("status"))]
    fig, ax = plt.subplots(figsize=(8, 3.6))
    x = np.arange(len(rows))
    est = [float(r["time_estimate_s"]) for r in rows]
    ax.bar(x - 0.2, est, 0.4, label="torque-limited estimate (bang-bang per joint, scenarios.py)", color="#bbbbbb")
    ax.bar([i + 0.2 for i, r in enumerate(rows) if r in ok], [float(r["time_to_capture_s"]) for r in ok], 0.4,
           label="time-optimal, verified in the simulator (strict entry, held)", color="#1f77b4")
    ax.set_xticks(x, [r["scenario"].replace(".scenario", "") for r in rows], rotation=90, fontsize=7)
    ax.set_ylabel("time to capture (s)")
    ax.set_title(f"time-optimal reference: {len(ok)} of {len(rows)} benchmark scenarios verified")
    ax.set_ylim(0, 1.35 * max(est + [1.0]))
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    atomic_write_via(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110), suffix=".png")
    plt.close(fig)


_WORKER_SOLVE = None   # a --jobs worker's solve function, set once by _worker_init (inherited through fork, never pickled)


def _worker_init(solve):
    global _WORKER_SOLVE
    _WORKER_SOLVE = solve


def _worker_task(path):
    return _WORKER_SOLVE(path)


def solve_rows(files, solve, done: dict, on_row, jobs: int = 1) -> list[dict]:
    """Every file's row, in file order: the rows of done (by file name) kept, solve(file) for the others, in this
    process (jobs 1) or in `jobs` forked worker processes, each solving one scenario at a time (IPOPT is serial:
    one process per core). on_row(rows) after every row, with the rows so far in file order (a stopped run keeps
    them). Fork, not spawn: the workers inherit the compiled model and solve itself, which are not picklable."""
    names = [Path(f).name for f in files]
    have = {n: done[n] for n in names if n in done}
    ordered = lambda: [have[n] for n in names if n in have]   # noqa: E731
    todo = [f for f in files if Path(f).name not in have]
    if have:
        on_row(ordered())
    if jobs <= 1 or len(todo) <= 1:
        for f in todo:
            have[Path(f).name] = solve(f)
            on_row(ordered())
        return ordered()
    import concurrent.futures as cf
    import multiprocessing as mp
    with cf.ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=mp.get_context("fork"),
                                initializer=_worker_init, initargs=(solve,)) as pool:
        futures = {pool.submit(_worker_task, f): Path(f).name for f in todo}
        for fut in cf.as_completed(futures):
            have[futures[fut]] = fut.result()
            on_row(ordered())
    return ordered()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ffm.training.time_optimal", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--set", default="benchmark", help="benchmark | validation (default benchmark)")
    ap.add_argument("--every", type=int, default=10, help="every N-th scenario of the set, from 000 (default 10: 20)")
    ap.add_argument("--limit", type=int, default=0, help="only the first N selected (default all)")
    ap.add_argument("--scenarios", nargs="+", type=Path, default=None, metavar="FILE", help="these files instead")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "data" / "time_optimal.csv", help="the CSV")
    ap.add_argument("--figure", type=Path, default=None, help="a PNG of the times (default: none)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    ap.add_argument("--guess", default="flown", help="initial guess: flown (the hold-avoid teacher's "
                    "trajectory, default) | straight (a joint-space move to the IK goal)")
    ap.add_argument("--obstacle", default="smooth", help="obstacle constraint: smooth (sampled squared "
                    "distances, default) | segment (the clamped segment distance) | none")
    ap.add_argument("--no-homotopy", action="store_true", help="no obstacle-free first solve")
    ap.add_argument("--hessian", default="exact", help="IPOPT's Hessian: exact (CasADi's, default) | "
                    "limited-memory (L-BFGS)")
    ap.add_argument("--max-iter", type=int, default=150, help="IPOPT iteration limit per solve (default 150)")
    ap.add_argument("--joint-rate-scale", type=float, default=1.0, help="the joint-rate bound is the URDF's limit "
                    "times this, in (0, 1] (default 1; the method column says so): a reference for smooth controllers")
    ap.add_argument("--torque-scale", type=float, default=1.0, help="the torque bound is the URDF's effort limit "
                    "times this, in (0, 1] (default 1): a plan below 1 leaves its tracker's feedback the rest")
    ap.add_argument("--resume", action="store_true", help="keep the verified rows --out already has for the "
                    "selected scenarios (same method column) and optimise only the others: how a stopped run goes on")
    ap.add_argument("--cache", type=Path, default=REPO / "runs" / "time-optimal-cache",
                    help="where each solved stage 1 is kept (npz, keyed by the scenario file and the method) and "
                    "taken from on a later run (default runs/time-optimal-cache)")
    ap.add_argument("--no-cache", action="store_true", help="neither read nor write the stage-1 and stage-2 cache")
    ap.add_argument("--plans", type=Path, default=None, metavar="DIR", help="write each verified scenario's plan "
                    "file to DIR/<name>.plan (flown by ffm-flight --controller plan --plan FILE); with --resume a "
                    "verified row whose plan is missing is solved again (from the cache where it has it)")
    ap.add_argument("--no-compile", action="store_true", help="evaluate the dynamics in CasADi's virtual machine "
                    "instead of compiling them with gcc (about 3x more CPU per IPOPT iteration, no compile wait)")
    ap.add_argument("--retry-between", type=int, default=OB_RETRY_BETWEEN, metavar="N",
                    help="where the replay collides with the obstacle, optimise once more with obstacle rows at N "
                    f"points between the nodes (default {OB_RETRY_BETWEEN}; 0: no retry)")
    ap.add_argument("--plan-obstacle-radius", type=float, default=None, metavar="R",
                    help="optimise with the obstacle as a sphere of R m about its centre (at least each file's "
                    "radius; verified against the file's): plans whose route depends only on what the flight "
                    "observation carries, for a student (training/plan_teacher.py); the plan's hold assumes R too")
    ap.add_argument("--smooth-rates", type=float, default=0.0, metavar="W",
                    help="stage 2 also minimises W x the mean squared joint rate (units of the bound): plans without "
                    "the light joints' free swinging, for a student (default 0: the time-optimal plan as before)")
    ap.add_argument("--smooth-torques", type=float, default=0.0, metavar="W",
                    help="stage 2 also minimises W x the mean squared torque step between intervals (default 0)")
    ap.add_argument("--time-slack", type=float, default=0.0, metavar="F",
                    help="stage 2 enters the fraction F later than stage 1's optimum (0-1; default 0), room for the "
                    "smoothing terms; stage 1 and its cache are unchanged")
    ap.add_argument("--free-planes", action="store_true", help="stage 2's self-collision planes optimised too, not "
                    "fixed near stage 1's trajectory: room to leave stage 1's choice (default: fixed)")
    ap.add_argument("--jobs", type=int, default=1, metavar="N", help="solve N scenarios at a time, one worker process "
                    "each (default 1; a 16-core machine: 16). Rows and plans are the same as one at a time")
    ap.add_argument("--verbose", action="store_true", help="IPOPT's output and each stage's line")
    a = ap.parse_args(argv)
    try:
        if a.set not in ("benchmark", "validation"):
            raise TimeOptimalError(f"--set: {a.set!r}: expected benchmark or validation")
        if a.every < 1:
            raise TimeOptimalError(f"--every: must be >= 1, got {a.every}")
        if a.limit < 0:
            raise TimeOptimalError(f"--limit: must be >= 0, got {a.limit}")
        if a.guess not in GUESSES:
            raise TimeOptimalError(f"--guess: {a.guess!r}: expected one of {GUESSES}")
        if a.obstacle not in OBSTACLE_MODES:
            raise TimeOptimalError(f"--obstacle: {a.obstacle!r}: expected one of {OBSTACLE_MODES}")
        if a.hessian not in HESSIANS:
            raise TimeOptimalError(f"--hessian: {a.hessian!r}: expected one of {HESSIANS}")
        if a.max_iter < 1:
            raise TimeOptimalError(f"--max-iter: must be >= 1, got {a.max_iter}")
        if not 1 <= a.jobs <= 256:
            raise TimeOptimalError(f"--jobs: must be in 1..256, got {a.jobs}")
        if not 0 <= a.retry_between <= 20:
            raise TimeOptimalError(f"--retry-between: must be in 0..20, got {a.retry_between}")
        if not (0.0 < a.joint_rate_scale <= 1.0):
            raise TimeOptimalError(f"--joint-rate-scale: must be in (0, 1], got {a.joint_rate_scale}")
        if not (0.0 < a.torque_scale <= 1.0):
            raise TimeOptimalError(f"--torque-scale: must be in (0, 1], got {a.torque_scale}")
        for flag, v, hi in (("--smooth-rates", a.smooth_rates, 1e3), ("--smooth-torques", a.smooth_torques, 1e3),
                            ("--time-slack", a.time_slack, 1.0)):
            if not (math.isfinite(v) and 0.0 <= v <= hi):
                raise TimeOptimalError(f"{flag}: must be finite and in [0, {hi:g}], got {v}")
        smooth = Smoothing(a.smooth_rates, a.smooth_torques, a.time_slack, a.free_planes)
        files = list(a.scenarios) if a.scenarios else select(a.set, a.every, a.limit)
        from ffm.training import scenarios
        kin = scenarios.Kinematics()
        for f in files:          # every file checked before any optimisation
            with_plan_radius(load_problem(f, kin), a.plan_obstacle_radius)
        try:
            import casadi  # noqa: F401
        except ImportError:
            raise TimeOptimalError("casadi: not installed (make deps installs it)") from None
        method = method_name(a.guess, a.obstacle, not a.no_homotopy, a.hessian, a.joint_rate_scale, a.torque_scale,
                             a.plan_obstacle_radius, smooth)
        done = {}
        if a.resume and a.out.exists():
            done = kept_rows(read_csv(a.out), method)
            if a.plans is not None:
                done = {k: r for k, r in done.items() if plan_path(a.plans, k).exists()}
    except TimeOptimalError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from tqdm import tqdm
    model = ArmModel(rate_scale=a.joint_rate_scale, torque_scale=a.torque_scale)
    if not a.no_compile and len(done) < len(files):
        try:
            compile_dynamics(model)
        except TimeOptimalError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        print("time-optimal: the dynamics and their derivatives are compiled by gcc as the first solves ask for them "
              "(20-30 min on a busy 2-core machine the first time; kept in the jit cache for later runs, "
              "training/jit_cache.py; --no-compile to skip)", file=sys.stderr)
    bar = tqdm(total=len(files), desc="time-optimal", unit="scenario", file=sys.stderr, disable=a.no_progress)

    def solve(f):
        log = (lambda m: print(f"{Path(f).name}: {m}", file=sys.stderr)) if a.verbose else None
        return run_one(model, f, kin, quiet=not a.verbose, guess=a.guess, homotopy=not a.no_homotopy,
                       obstacle=a.obstacle, max_iter=a.max_iter, hessian=a.hessian,
                       cache_dir=None if a.no_cache else a.cache, plans_dir=a.plans,
                       retry_between=a.retry_between, plan_radius=a.plan_obstacle_radius, log=log,
                       smooth=smooth if smooth.active else None)

    def on_row(rows_so_far):
        bar.update(len(rows_so_far) - bar.n)
        write_csv(a.out, rows_so_far)     # after every scenario: a stopped run keeps what it had

    rows = solve_rows(files, solve, done, on_row, jobs=a.jobs)
    bar.close()
    if a.figure:
        figure(a.figure, rows)
    ok = [float(r["time_to_capture_s"]) for r in rows if is_verified(r["status"])]
    med = f"{np.median(ok):.2f} s" if ok else "n/a"
    if a.plans is not None:
        by_name = {Path(f).name: f for f in files}
        for r in rows:
            if is_verified(r["status"]):
                print(f"plan: {plan_path(a.plans, r['scenario'])} (fly it: make run CONTROLLER=plan "
                      f"PLAN={plan_path(a.plans, r['scenario'])} SCENARIO={by_name[r['scenario']]})")
            else:
                print(f"plan: none for {r['scenario']}: {r['status']}")
    print(f"time-optimal: {len(ok)} of {len(rows)} verified, median time to capture {med} -> {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
