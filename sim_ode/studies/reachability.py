"""Reachability of the paper's target pose for candidate joint layouts (SPEC section 4).

    .venv/bin/python -m ffm.sim.studies.reachability [--out docs/reachability.json] [--plot docs/img/reachability.png]

For each layout: inverse kinematics of the target pose from many starts (fixed base, as the SPEC's rough
estimate), the per-joint bang-bang time 2 sqrt(|dq| M_jj / u_max) with M_jj from the fixed-base and from
the free-floating joint inertia (the larger of start and goal), the clearances at the solution, and then
a dynamic check in the free-floating ODE simulator: a saturated joint-space PD toward the IK solution,
re-solved against the base attitude it actually reaches, recording when the EE enters the capture region
(d < 0.2 m and theta < 30 deg) and its best d and theta within the 10 s episode.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from ffm import sim as ffsim  # noqa: E402

URDF = Path(__file__).resolve().parents[1] / "robot" / "ffm_arm.urdf"
LAYOUTS = {
    "z-y-x-y-y-y (shipped)": ["0 0 1", "0 1 0", "1 0 0", "0 1 0", "0 1 0", "0 1 0"],
    "z-y-z-y-z-y (yaw-pitch-roll-pitch-roll-pitch)": ["0 0 1", "0 1 0", "0 0 1", "0 1 0", "0 0 1", "0 1 0"],
}
BOUNDS = np.array([6.0, 6.0, 6.0, 3.0, 3.0, 3.0])
D0, THETA0 = 0.2, np.radians(30.0)


def layout_urdf(axes: list[str]) -> str:
    text = URDF.read_text()
    shipped = LAYOUTS["z-y-x-y-y-y (shipped)"]
    parts = text.split("<axis xyz=")
    assert len(parts) == 7
    out = parts[0]
    for i, p in enumerate(parts[1:]):
        assert p.startswith(f'"{shipped[i]}"')
        out += f'<axis xyz="{axes[i]}"' + p[len(shipped[i]) + 2:]
    f = tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False)
    f.write(out)
    f.close()
    return f.name


def quat_err(qa, qb):
    return 2 * np.arccos(min(1.0, abs(float(np.dot(qa, qb)))))


rotvec_error = ffsim.rotation_error
quat_mul, quat_conj, quat_to_matrix = ffsim.quat_mul, ffsim.quat_conj, ffsim.quat_to_matrix


class Kinematics:
    """Forward kinematics through the simulator itself (the URDF the simulator loads)."""

    def __init__(self, urdf: str):
        self.sim = ffsim.Simulator(urdf=urdf, max_substep=1e-3)
        self.scenario = ffsim.default_scenario()

    def fk(self, q):
        self.scenario.set(initial_joint_pos=np.clip(q, -6.28, 6.28))
        self.sim.reset(self.scenario)
        s = self.sim.state()
        return np.array(s.ee_pos), np.array(s.ee_quat)

    def pose_error(self, q, p_t, q_t):
        p, qe = self.fk(q)
        return np.concatenate([p_t - p, rotvec_error(q_t, qe)])

    def ik(self, q_init, p_t, q_t, iters=200):
        q = np.array(q_init, dtype=float)
        for _ in range(iters):
            e = self.pose_error(q, p_t, q_t)
            if np.linalg.norm(e) < 1e-10:
                break
            J = np.zeros((6, 6))
            for j in range(6):
                dq = np.zeros(6); dq[j] = 1e-6
                J[:, j] = -(self.pose_error(q + dq, p_t, q_t) - e) / 1e-6
            q = q + np.linalg.solve(J.T @ J + 1e-6 * np.eye(6), J.T @ e)
            q = (q + np.pi) % (2 * np.pi) - np.pi
        return q, float(np.linalg.norm(self.pose_error(q, p_t, q_t)))

    def inertias(self, q):
        self.scenario.set(initial_joint_pos=q)
        self.sim.reset(self.scenario)
        return self.sim.reference_joint_inertia()

    def clearances(self, q):
        self.scenario.set(initial_joint_pos=q)
        self.sim.reset(self.scenario)
        return self.sim.clearances()


def bang_bang_time(dq, m_diag):
    return 2 * np.sqrt(np.abs(dq) * m_diag / BOUNDS)


def fly_pd(urdf, q_goal, p_t, q_t, kin, rounds=3):
    """Saturated PD in the free-floating simulator; the goal is re-solved against the base attitude reached."""
    best = None
    goal = q_goal.copy()
    for _ in range(rounds):
        sim = ffsim.Simulator(urdf=urdf, max_substep=2e-4)
        sim.reset()
        M_free, _ = kin.inertias(goal)
        wn = 1.2  # rad/s, slow enough for 6/3 Nm on the heavy joints
        kp = np.diag(M_free) * wn ** 2
        kd = np.diag(M_free) * 2 * wn
        entered, d_min, th_min, trace = None, np.inf, np.inf, []
        for k in range(400):
            s = sim.state()
            u = np.clip(kp * (goal - s.joint_pos) - kd * s.joint_vel, -BOUNDS, BOUNDS)
            sim.step(u)
            s = sim.state()
            d = float(np.linalg.norm(np.array(s.target_pos) - s.ee_pos))
            th = quat_err(s.target_quat, s.ee_quat)
            trace.append((s.sim_time, d, np.degrees(th)))
            d_min, th_min = min(d_min, d), min(th_min, th)
            if entered is None and d < D0 and th < THETA0:
                entered = s.sim_time
        clear = sim.clearances()
        result = {"enter_capture_s": entered, "min_d_m": d_min, "min_theta_deg": float(np.degrees(th_min)),
                  "final_d_m": trace[-1][1], "trace": trace}
        if best is None or d_min < best["min_d_m"]:
            best = result
        # re-solve: the target expressed in the base frame reached at the end of this flight
        qb = np.array(sim.state().base_quat); pb = np.array(sim.state().base_pos)
        R = quat_to_matrix(qb)
        p_local = R.T @ (p_t - pb)
        q_local = quat_mul(quat_conj(qb), q_t)
        goal, _ = kin.ik(goal, p_local, q_local)
    return best


def analyse(name, axes, starts=40, seed=0):
    urdf = layout_urdf(axes)
    kin = Kinematics(urdf)
    sc = ffsim.default_scenario()
    p_t, q_t = np.array(sc.target_pos[:]), np.array(sc.target_quat[:])
    rng = np.random.default_rng(seed)
    q0 = np.zeros(6)
    M0_free, M0_fixed = kin.inertias(q0)
    candidates = []
    for i in range(starts):
        init = rng.uniform(-np.pi, np.pi, 6) if i else np.zeros(6)
        q, err = kin.ik(init, p_t, q_t)
        if err > 1e-6:
            continue
        c = kin.clearances(q)
        if c.self_min <= 0 or c.obstacle_min <= 0:
            continue
        M_free, M_fixed = kin.inertias(q)
        t_fixed = bang_bang_time(q - q0, np.maximum(np.diag(M_fixed), np.diag(M0_fixed)))
        t_free = bang_bang_time(q - q0, np.maximum(np.diag(M_free), np.diag(M0_free)))
        candidates.append({"q": q.tolist(), "t_fixed_s": float(t_fixed.max()), "t_free_s": float(t_free.max()),
                           "t_fixed_per_joint": t_fixed.tolist(), "self_clearance_m": c.self_min,
                           "obstacle_clearance_m": c.obstacle_min})
    if not candidates:
        return {"layout": name, "reachable": False}
    best = min(candidates, key=lambda c: c["t_fixed_s"])
    flight = fly_pd(urdf, np.array(best["q"]), p_t, q_t, kin)
    Path(urdf).unlink()
    return {"layout": name, "axes": axes, "reachable": True, "ik_solutions": len(candidates), "best": best, "pd_flight": flight}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, help="write the result as JSON here")
    ap.add_argument("--plot", type=Path, help="write d and theta of the PD flights (PNG) here")
    ap.add_argument("--starts", type=int, default=40, help="IK starts per layout (default 40)")
    args = ap.parse_args()
    results = []
    for name, axes in LAYOUTS.items():
        print(f"analysing {name} ...", file=sys.stderr, flush=True)
        results.append(analyse(name, axes, args.starts))
    print("| layout | IK solutions (collision-free) | bang-bang estimate, fixed base (s) | free-floating (s) | PD flight: enters capture at (s) | min d (m) | min theta (deg) |")
    print("|---|---|---|---|---|---|---|")
    for r in results:
        if not r["reachable"]:
            print(f"| {r['layout']} | 0 | - | - | - | - | - |")
            continue
        f = r["pd_flight"]
        enter = f"{f['enter_capture_s']:.2f}" if f["enter_capture_s"] is not None else "never"
        print(f"| {r['layout']} | {r['ik_solutions']} | {r['best']['t_fixed_s']:.1f} | {r['best']['t_free_s']:.1f} | {enter} | "
              f"{f['min_d_m']:.3f} | {f['min_theta_deg']:.1f} |")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        slim = [{k: v for k, v in r.items()} for r in results]
        for r in slim:
            if "pd_flight" in r:
                r["pd_flight"] = {k: v for k, v in r["pd_flight"].items() if k != "trace"}
        args.out.write_text(json.dumps(slim, indent=1) + "\n")
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(1, 2, figsize=(11, 3.8))
        for r in results:
            if r["reachable"]:
                tr = np.array(r["pd_flight"]["trace"])
                ax[0].plot(tr[:, 0], tr[:, 1], label=r["layout"])
                ax[1].plot(tr[:, 0], tr[:, 2], label=r["layout"])
        ax[0].axhline(D0, color="r", ls="--", label="d0 = 0.2 m")
        ax[1].axhline(30, color="r", ls="--", label="theta0 = 30 deg")
        ax[0].set(xlabel="time (s)", ylabel="d (m)", title="Saturated PD to the IK solution, free-floating")
        ax[1].set(xlabel="time (s)", ylabel="theta (deg)", title="Orientation error")
        for a in ax:
            a.grid(alpha=0.3); a.legend(fontsize=8)
        fig.tight_layout()
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.plot, dpi=110)


if __name__ == "__main__":
    main()
