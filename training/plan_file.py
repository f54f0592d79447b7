"""Plan files: a ground-planned torque sequence for one scenario, flown by ffm-flight --controller plan.

The format (version 1) is defined by its one reader, the C parser (runtime/baselines/ffm_plan.h, which the
flight runtime and the tests use; docs/baselines.md "plan"). This module writes it:

    ffm-plan 1
    dt_s 0.025
    steps N
    obstacle_radius_m R
    start_joint_pos q1 .. q6
    target_pos x y z
    target_quat w x y z
    k tau1 .. tau6 q1 .. q6 qd1 .. qd6          N lines, k = 0 .. N-1: the torque held during control step k,
                                                 and the joint state at the start of that step
    crc32 xxxxxxxx                               CRC-32 (zlib) of every byte before this line

Numbers are printed with %.17g, so the C side reads back the same doubles. Nothing here trusts its input:
every array is checked for shape and finiteness and every torque against the effort limits before a byte
is written, and the file is written atomically (a failed write leaves no plan under the final name).
"""
from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np

FORMAT_VERSION = 1
MAX_STEPS = 400          # one 10 s episode at 25 ms: ffm_plan.h FFM_PLAN_MAX_STEPS
CONTROL_DT = 0.025
NUM_JOINTS = 6


class PlanError(ValueError):
    """Bad plan content: the message names the field."""


def _num(x: float) -> str:
    return "%.17g" % float(x)


def _vec(name: str, v, n: int) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (n,):
        raise PlanError(f"{name}: expected {n} numbers, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise PlanError(f"{name}: not finite: {a.tolist()}")
    return a


def format_plan(torques, q, qd, *, start_joint_pos, target_pos, target_quat, obstacle_radius_m: float,
                effort_limits, dt_s: float = CONTROL_DT) -> bytes:
    """The file's bytes. torques, q, qd: (steps, 6); q[0] must be start_joint_pos (the state the plan starts
    from), |torques| within effort_limits (the URDF's, Simulator.effort_limits())."""
    tau = np.asarray(torques, dtype=float)
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    if tau.ndim != 2 or tau.shape[1] != NUM_JOINTS or not 1 <= tau.shape[0] <= MAX_STEPS:
        raise PlanError(f"torques: expected (1..{MAX_STEPS}, {NUM_JOINTS}), got shape {tau.shape}")
    n = tau.shape[0]
    for name, a in (("q", q), ("qd", qd)):
        if a.shape != (n, NUM_JOINTS):
            raise PlanError(f"{name}: expected shape ({n}, {NUM_JOINTS}) like the torques, got {a.shape}")
    for name, a in (("torques", tau), ("q", q), ("qd", qd)):
        if not np.all(np.isfinite(a)):
            raise PlanError(f"{name}: not finite at step {int(np.argwhere(~np.isfinite(a))[0][0])}")
    lim = _vec("effort_limits", effort_limits, NUM_JOINTS)
    over = np.abs(tau) > lim + 1e-9
    if over.any():
        k, j = (int(i) for i in np.argwhere(over)[0])
        raise PlanError(f"torques: step {k} joint {j + 1}: {tau[k, j]:.6g} Nm exceeds the effort limit {lim[j]:g} Nm")
    start = _vec("start_joint_pos", start_joint_pos, NUM_JOINTS)
    if np.max(np.abs(q[0] - start)) > 1e-9:
        raise PlanError(f"q: step 0 ({q[0].tolist()}) is not start_joint_pos ({start.tolist()})")
    p = _vec("target_pos", target_pos, 3)
    qt = _vec("target_quat", target_quat, 4)
    if abs(np.linalg.norm(qt) - 1.0) > 1e-6:
        raise PlanError(f"target_quat: not unit (norm {np.linalg.norm(qt):.9f})")
    r = float(obstacle_radius_m)
    if not (np.isfinite(r) and 0.0 <= r <= 10.0):
        raise PlanError(f"obstacle_radius_m: {r} is not in [0, 10]")
    if abs(float(dt_s) - CONTROL_DT) > 1e-12:
        raise PlanError(f"dt_s: {dt_s} is not the control period {CONTROL_DT}")
    lines = [f"ffm-plan {FORMAT_VERSION}", f"dt_s {_num(dt_s)}", f"steps {n}", f"obstacle_radius_m {_num(r)}",
             "start_joint_pos " + " ".join(map(_num, start)), "target_pos " + " ".join(map(_num, p)),
             "target_quat " + " ".join(map(_num, qt))]
    for k in range(n):
        lines.append(f"{k} " + " ".join(map(_num, np.concatenate([tau[k], q[k], qd[k]]))))
    body = ("\n".join(lines) + "\n").encode("ascii")
    return body + b"crc32 %08x\n" % (zlib.crc32(body) & 0xFFFFFFFF)


def write_plan(path, torques, q, qd, **header) -> Path:
    """format_plan, written atomically to path."""
    from ffm.fileio import atomic_write_bytes
    return atomic_write_bytes(Path(path), format_plan(torques, q, qd, **header))
