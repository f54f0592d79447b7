"""Classical controllers of the free-floating arm, for comparison with RL and as the teacher of
training/imitation.py.

ResolvedRate: resolved-rate control on the generalized Jacobian of Eq. 9 (base motion accounted for).
Each step: the EE pose error e = [p_T - p_e; rotvec(q_T q_e^-1)] (from the measured target) asks for an EE
twist (proportional, speed-limited), damped least squares through J_g gives joint rates, and a velocity
loop scaled by the free-floating joint inertia turns them into torques, clamped to the bounds. It needs
J_g and the joint inertia, which it takes from the simulator's reference model at the true joint angles
and base attitude: a privileged teacher, not a policy that flies on the observation alone.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ffm import sim as ffsim

TORQUE_BOUNDS = np.array([6.0, 6.0, 6.0, 3.0, 3.0, 3.0])


def _limit(v, vmax):
    n = np.linalg.norm(v)
    return v if n <= vmax else v * (vmax / n)


@dataclass
class ResolvedRate:
    # Gains measured on the paper scenario at the flight substep (seed 1; noise on, seeds 1-3, alike):
    # kp 0.6/0.6 ends the episode still closing in exponentially (min d 0.054 m at t = 10 s); 1.5/1.0
    # gives min d 0.006 m, theta 0.1 deg, capture 8.4 s, the same peak sum qdot^2 (0.90). The capture time
    # hardly moves with v_max (0.3: 8.1 s; 0.4: 8.9 s and theta 9.8 deg): the torque bounds set it
    # (docs/physics.md, reachability: 7.9 s bang-bang).
    kp_lin: float = 1.5       # 1/s, EE position error -> EE velocity
    kp_ang: float = 1.0       # 1/s, EE rotation error -> EE angular velocity
    v_max: float = 0.2        # m/s; faster gains fold links 3 and 5 into each other on the way (measured)
    w_max: float = 0.4        # rad/s
    damping: float = 0.05     # damped least squares lambda: bounded joint rates near singularities
    k_vel: float = 8.0        # 1/s, joint-rate loop bandwidth (times the joint inertia)

    def torque(self, sim: ffsim.Simulator, measured: ffsim.State) -> np.ndarray:
        e_p = np.asarray(measured.target_pos) - np.asarray(measured.ee_pos)
        e_r = ffsim.rotation_error(np.asarray(measured.target_quat), np.asarray(measured.ee_quat))
        twist = np.concatenate([_limit(self.kp_lin * e_p, self.v_max), _limit(self.kp_ang * e_r, self.w_max)])
        J = sim.reference_jacobian()
        qd_des = J.T @ np.linalg.solve(J @ J.T + self.damping ** 2 * np.eye(6), twist)
        m_free, _ = sim.reference_joint_inertia()
        u = self.k_vel * np.diag(m_free) * (qd_des - np.asarray(measured.joint_vel))
        return np.clip(u, -TORQUE_BOUNDS, TORQUE_BOUNDS)


def _scale_into_bounds(u, bounds=TORQUE_BOUNDS):
    """The whole torque vector scaled down until every joint is within its bound: the direction the
    controller asked for is kept (per-joint clipping rotates it, and on the coupled joints 4/5 that is
    what made ResolvedRate chatter between the bounds at the goal)."""
    r = float(np.max(np.abs(u) / bounds))
    return u / r if r > 1.0 else u


class _KinematicCopy:
    """The arm at the measured joint angles, base fixed at the origin (scenarios.Kinematics: a reset of a
    simulator, 0.1 ms), with the obstacle placed where it is relative to the true base: the clearances of a
    configuration, and by finite differences their gradient in the joint angles, the base's reaction to
    the joint motion included (reference_base_twist)."""

    def __init__(self):
        from ffm.training.scenarios import Kinematics
        self.kin = Kinematics()

    def clearances(self, q, obstacle_in_base, radius):
        q = (np.asarray(q, dtype=float) + np.pi) % (2 * np.pi) - np.pi   # continuous joints: a wound-up wrist is legal
        sim = self.kin.reset(q, obstacle_pos=obstacle_in_base, obstacle_radius=radius)
        c = sim.clearances()
        return np.array(c.obstacle_per_link[:])[1:], float(np.min(np.array(c.self_pairs[:])))

    def gradients(self, sim, st, radius, eps=1e-4):
        """(obstacle clearance per link 1..6, its gradient (6 links, 6 joints), min self clearance, its
        gradient (6,)); clearances in m, gradients in m/rad, all from the true state."""
        rb = ffsim.quat_to_matrix(np.asarray(st.base_quat))
        pb = np.asarray(st.base_pos)
        o_w = np.asarray(st.obstacle_pos)
        o_b = rb.T @ (o_w - pb)
        q = np.asarray(st.joint_pos, dtype=float)
        c0, s0 = self.clearances(q, o_b, radius)
        g_ob, g_self = np.zeros((6, 6)), np.zeros(6)
        for j in range(6):
            e = np.zeros(6)
            e[j] = 1.0
            tw = sim.reference_base_twist(e)            # base (v, w) per unit rate of joint j, inertial
            do_w = -(tw[:3] + np.cross(tw[3:], o_w - pb))
            c1, s1 = self.clearances(q + eps * e, o_b + eps * (rb.T @ do_w), radius)
            g_ob[:, j] = (c1 - c0) / eps
            g_self[j] = (s1 - s0) / eps
        return c0, g_ob, s0, g_self


@dataclass
class HoldAvoid:
    """Privileged teacher that reaches, holds and goes around the obstacle (issue 15).

    Task: the resolved-rate twist (kp e, speed-limited; coordinated: position and orientation on one line in
    pose space, at the pace of the slower) through damped least squares on the generalized Jacobian J_g
    gives joint rates qd_task, limited to what the torque bounds can stop within the joint motion left (per
    joint on the diagonal inertia, optionally along qd_task with the coupled inertia). Avoidance: for every
    link whose obstacle clearance c is below c_act, a velocity damper (Faverjon-Tournassoud) asks
    dc/dt >= -xi (c - c_safe) / (c_act - c_safe); the same for the smallest self clearance; qd_task is
    projected onto those half-spaces (the task keeps every component that does not close in on the
    obstacle: the arm slides around it). Execution: a joint-rate
    loop through the full free-floating joint inertia, u = k_vel M (qd_des - qd), the whole vector scaled into
    the torque bounds (no integrator, so nothing winds up). It uses the true state, the reference model and
    the true obstacle radius (or assumed_radius, so that its action is a function of what the runtime's
    observation carries)."""
    kp_lin: float = 1.5
    kp_ang: float = 1.0
    v_max: float = 0.2
    w_max: float = 0.4
    damping: float = 0.05
    k_vel: float = 8.0
    c_act: float = 0.25          # m: the damper acts below this clearance (0.12 let 2 of 20 hit: too late to brake)
    c_safe: float = 0.03         # m: approach speed zero here
    xi: float = 0.1              # m/s: the approach speed allowed at c_act
    self_act: float = 0.04
    self_safe: float = 0.01
    assumed_radius: float | None = None
    brake: float = 0.8           # share of the torque-limited deceleration the speed limit counts on
    # the same for joints 4-6 (None: brake): 0.8 let the wrist overshoot (joint 4 at its 3 Nm bound for 1.5 s,
    # theta 3 -> 15 deg after arrival); validation 0-19 at 5e-4: 0.8 65 %, 0.4 70 % strict
    brake_wrist: float | None = 0.4
    # Issue 15, measured in-process on the 50 validation scenarios at 5e-4 (python -m ffm.training.baselines;
    # docs/baselines.md, hold-avoid): the previous defaults (neither) 66 % strict, 92 % capture, 0 collisions;
    # the coordinated twist 72 / 88 / 0 (the paper target still strict, held 1.07 s); with the coupled brake
    # at 0.8 too 74 / 88 / 0, but the paper target then holds 0.92 s only (not strict): off by default.
    # Coupled-brake shares 0.5 / 1.0 / 1.3: 66 / 72 / 72 % strict (from 1.0 on it never binds).
    coordinate: float = 1.0      # 1: the coordinated twist (position and orientation arrive together); 0: apart
    brake_coupled: float = 0.0   # > 0: also limit |qd| by the coupled stopping distance (this share of alpha); 0: off

    def __post_init__(self):
        self._copy = None

    def torque(self, sim: ffsim.Simulator, measured: ffsim.State) -> np.ndarray:
        e_p = np.asarray(measured.target_pos) - np.asarray(measured.ee_pos)
        e_r = ffsim.rotation_error(np.asarray(measured.target_quat), np.asarray(measured.ee_quat))
        twist = self._twist(e_p, e_r)
        J = sim.reference_jacobian()
        dls = J.T @ np.linalg.inv(J @ J.T + self.damping ** 2 * np.eye(6))
        qd = dls @ twist
        m_free, _ = sim.reference_joint_inertia()
        if self.brake > 0:
            # no faster than the torque bounds can stop before the goal: |qd_j| <= sqrt(2 brake a_j |dq_j|),
            # dq the joint motion left (J_g^+ e), a_j the joint's torque-limited deceleration; the whole
            # vector scaled, so the EE keeps its direction
            dq = dls @ np.concatenate([e_p, e_r])
            a = TORQUE_BOUNDS / np.diag(m_free)
            with np.errstate(divide="ignore", invalid="ignore"):
                share = np.full(6, self.brake)
                if self.brake_wrist is not None:
                    share[3:] = self.brake_wrist
                ratio = np.sqrt(2.0 * share * a * np.abs(dq)) / np.abs(qd)
            ratio = ratio[np.isfinite(ratio)]
            if ratio.size:
                qd = qd * min(1.0, float(ratio.min()))
        if self.brake_coupled > 0:
            qd = qd * self._coupled_brake_factor(qd, dls @ np.concatenate([e_p, e_r]), m_free)
        qd = self._avoid(sim, qd)
        u = self.k_vel * m_free @ (qd - np.asarray(measured.joint_vel))
        return _scale_into_bounds(u)

    def _twist(self, e_p, e_r):
        """The EE twist asked for. coordinate: position and orientation arrive together, both errors on one
        straight line in pose space at the pace of the slower one's speed limit (proportional, min(kp_lin,
        kp_ang), near the goal). Otherwise each error proportional and speed-limited on its own."""
        if self.coordinate:
            pace = min(self.v_max / max(np.linalg.norm(e_p), 1e-12), self.w_max / max(np.linalg.norm(e_r), 1e-12))
            pace = min(pace, self.kp_lin, self.kp_ang)
            return np.concatenate([pace * e_p, pace * e_r])
        return np.concatenate([_limit(self.kp_lin * e_p, self.v_max), _limit(self.kp_ang * e_r, self.w_max)])

    def _coupled_brake_factor(self, qd, dq, m_free):
        """The factor (<= 1) that keeps the joint-rate vector qd stoppable within the joint motion left dq
        under the coupled torque bounds: |qd| <= sqrt(2 brake_coupled alpha |dq|), alpha the largest
        acceleration along qd, min_j u_max_j / |(H* s)_j| with s = qd / |qd| (the wrist's 3 Nm carry joint
        2's coupling: a_j = u_max_j / H*_jj alone overestimates what the arm can brake)."""
        n = float(np.linalg.norm(qd))
        if n < 1e-12:
            return 1.0
        alpha = float(np.min(TORQUE_BOUNDS / np.maximum(np.abs(m_free @ (qd / n)), 1e-12)))
        cap = float(np.sqrt(2.0 * self.brake_coupled * alpha * np.linalg.norm(dq)))
        return min(1.0, cap / n)

    def _avoid(self, sim, qd):
        if self._copy is None:
            self._copy = _KinematicCopy()
        st = sim.state()
        c_ref, g, s, gs = self._copy.gradients(sim, st, _COPY_RADIUS)
        tc = sim.clearances()
        c = np.array(tc.obstacle_per_link[:])[1:]         # the truth: its own obstacle radius
        if self.assumed_radius is not None:               # the radius the observation does not carry
            c = c_ref + _COPY_RADIUS - self.assumed_radius  # c_ref is the copy's, at _COPY_RADIUS
        rows, lows = [], []
        for l in range(6):
            if c[l] < self.c_act and np.linalg.norm(g[l]) > 1e-6:
                rows.append(g[l])
                lows.append(-self.xi * (c[l] - self.c_safe) / (self.c_act - self.c_safe))
        s = float(tc.self_min)
        if s < self.self_act and np.linalg.norm(gs) > 1e-6:
            rows.append(gs)
            lows.append(-self.xi * (s - self.self_safe) / (self.self_act - self.self_safe))
        for _ in range(10):                      # cyclic projection onto the violated half-spaces
            worst = 0.0
            for a, b in zip(rows, lows):
                v = b - a @ qd
                if v > 1e-9:
                    qd = qd + a * (v / (a @ a))
                    worst = max(worst, v)
            if worst < 1e-6:
                break
        return qd


_COPY_RADIUS = 0.1   # the kinematic copy's obstacle radius: the gradients do not depend on it


TEACHERS = {"resolved-rate": ResolvedRate, "hold-avoid": HoldAvoid}


def fly_teacher(teacher, scenario, seed: int = 0, noise: bool = False, max_substep: float = 5e-4,
                steps: int = 400) -> dict:
    """One 10 s episode of a teacher in-process (Simulator, the simulator's own verdict); the episode
    result as a dict."""
    sim = ffsim.Simulator(max_substep=max_substep, noise_on=int(bool(noise)))
    try:
        sim.reset(scenario, seed=seed)
        for _ in range(steps):
            sim.step(teacher.torque(sim, sim.measured()))
        return sim.episode_result().as_dict()
    finally:
        sim.close()


def summarize(rows: list[dict]) -> dict:
    n = len(rows)
    cap = [r["time_to_capture_s"] for r in rows if r["paper_success"]]
    return {"n": n,
            "strict": sum(r["strict_success"] for r in rows) / n if n else float("nan"),
            "capture": sum(r["paper_success"] for r in rows) / n if n else float("nan"),
            "collisions": sum(r["collision"] for r in rows),
            "median_capture_s": float(np.median(cap)) if cap else float("nan"),
            "p90_capture_s": float(np.percentile(cap, 90)) if cap else float("nan"),
            "min_obstacle_clearance_m": min(r["min_obstacle_clearance_m"] for r in rows) if n else float("nan")}


def _main(argv=None) -> int:
    """python -m ffm.training.baselines: a teacher over a scenario set in-process."""
    import argparse
    import csv
    import io
    import sys
    from ffm import fileio
    from ffm.training import scenarios
    ap = argparse.ArgumentParser(prog="python -m ffm.training.baselines",
                                 description="Fly a privileged teacher in-process (ffm.sim Simulator, the simulator's "
                                             "own verdict) over a held-out scenario set, print strict success, "
                                             "capture, collisions and the median capture time.")
    ap.add_argument("--teacher", choices=sorted(TEACHERS), default="hold-avoid")
    ap.add_argument("--set", dest="set_name", default="validation", help="validation or benchmark (default validation)")
    ap.add_argument("--only", default="", help="comma-separated scenario indices (default: the whole set)")
    ap.add_argument("--noise", action="store_true", help="the paper's sensor noise (seed of scenario i = i)")
    ap.add_argument("--substep", type=float, default=5e-4, help="simulator max substep, s (default 5e-4, training's)")
    ap.add_argument("--set-param", action="append", default=[], metavar="NAME=VALUE",
                    help="override a teacher parameter (float or None), repeatable")
    ap.add_argument("--csv", default="", help="write the per-episode rows here (atomic)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    a = ap.parse_args(argv)
    try:
        files = scenarios.set_files(a.set_name)
    except KeyError:
        print(f"error: --set: unknown set {a.set_name!r}", file=sys.stderr)
        return 2
    idx = list(range(len(files)))
    if a.only:
        try:
            idx = [int(s) for s in a.only.split(",") if s.strip()]
        except ValueError:
            print(f"error: --only: not a list of integers: {a.only!r}", file=sys.stderr)
            return 2
        if not idx or any(i < 0 or i >= len(files) for i in idx):
            print(f"error: --only: indices must lie in 0..{len(files) - 1}", file=sys.stderr)
            return 2
    if not (a.substep > 0 and np.isfinite(a.substep)):
        print("error: --substep: must be a positive finite number", file=sys.stderr)
        return 2
    cls = TEACHERS[a.teacher]
    fields = {f for f in cls.__dataclass_fields__}
    kw = {}
    for s in a.set_param:
        name, eq, val = s.partition("=")
        if not eq or name not in fields:
            print(f"error: --set-param: {s!r}: not NAME=VALUE with NAME one of {sorted(fields)}", file=sys.stderr)
            return 2
        try:
            kw[name] = None if val == "None" else float(val)
        except ValueError:
            print(f"error: --set-param: {name}: not a number or None: {val!r}", file=sys.stderr)
            return 2
    rows = []
    for k, i in enumerate(idx):
        r = fly_teacher(cls(**kw), ffsim.load_scenario_file(files[i]), seed=i, noise=a.noise, max_substep=a.substep)
        r = {"scenario": files[i].stem, **{key: v for key, v in r.items() if key != "thresholds"}}
        rows.append(r)
        if not a.quiet:
            done = k + 1
            bar = "#" * (30 * done // len(idx))
            print(f"\r[{bar:<30}] {done}/{len(idx)} {files[i].stem} "
                  f"{'strict' if r['strict_success'] else ('capture' if r['paper_success'] else 'miss')}",
                  end="", file=sys.stderr, flush=True)
    if not a.quiet:
        print(file=sys.stderr)
    s = summarize(rows)
    for r in rows:
        if not r["strict_success"]:
            print(f"  miss {r['scenario']}: capture {r['time_to_capture_s']}, strict entry "
                  f"{r['strict_time_to_capture_s']}, hold {r['strict_longest_hold_s']:.2f} s, min d "
                  f"{r['min_distance_m']:.3f} m, min theta {r['min_orientation_error_deg']:.2f} deg, final d "
                  f"{r['final_distance_m']:.3f} m / {r['final_orientation_error_deg']:.2f} deg, collision {r['collision']}")
    print(f"{a.teacher} {kw or 'defaults'} set {a.set_name} ({s['n']}) noise {'on' if a.noise else 'off'}: "
          f"strict {100 * s['strict']:.1f} %, capture {100 * s['capture']:.1f} %, collisions {s['collisions']}, "
          f"median capture {s['median_capture_s']:.2f} s (p90 {s['p90_capture_s']:.2f}), min obstacle clearance "
          f"{s['min_obstacle_clearance_m']:.3f} m")
    if a.csv:
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
        fileio.atomic_write_text(a.csv, buf.getvalue())
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
