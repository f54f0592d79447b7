"""Convergence study: the ODE simulator at several substeps against the independent RK4 reference.

    .venv/bin/python -m ffm.sim.studies.convergence [--out docs/convergence.json] [--plot docs/img/convergence.png]

For each substep: the largest end-effector position error over the 10 s episode, each joint's largest
angle error as a share of that joint's motion (max - min of the reference angle), the angular momentum
drift at the end, and the wall time per 0.025 s control step. The reference is RK4 at 1 ms; its own
error is estimated against RK4 at 0.25 ms and printed first.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from ffm import sim as ffsim  # noqa: E402
from ffm.sim.studies.profiles import sinusoids  # noqa: E402

SUBSTEPS = [1e-3, 5e-4, 2e-4, 1e-4, 5e-5, 2.5e-5]


def ode_rollout(torques: np.ndarray, substep: float):
    sim = ffsim.Simulator(max_substep=substep)
    sim.reset()
    rows = [sim.state().data.copy()]
    h_max = 0.0
    t0 = time.perf_counter()
    for u in torques:
        sim.step(u)
        rows.append(sim.state().data.copy())
        h_max = max(h_max, float(np.linalg.norm(sim.momentum()[1])))
    wall = time.perf_counter() - t0
    lin, ang = sim.momentum()
    return np.array(rows), wall / len(torques), float(np.linalg.norm(lin)), h_max


def compare(traj: np.ndarray, ref: np.ndarray) -> dict:
    ee = ffsim.field_slice("ee_pos")
    q = ffsim.field_slice("joint_pos")
    ee_err = np.linalg.norm(traj[:, ee] - ref[:, ee], axis=1)
    motion = ref[:, q].max(axis=0) - ref[:, q].min(axis=0)
    joint_err = np.abs(traj[:, q] - ref[:, q]).max(axis=0) / motion
    return {"ee_err_max_mm": 1e3 * float(ee_err.max()), "ee_err_final_mm": 1e3 * float(ee_err[-1]),
            "joint_err_pct": (100 * joint_err).tolist(), "joint_err_max_pct": float(100 * joint_err.max()),
            "joint_motion_rad": motion.tolist()}


def run(substeps=SUBSTEPS, n_steps: int = 400, progress: bool = True) -> dict:
    torques = sinusoids(n_steps)
    sim = ffsim.Simulator()
    sim.reset()
    ref = sim.reference_rollout(torques, rk4_dt=1e-3)
    fine = sim.reference_rollout(torques, rk4_dt=2.5e-4)
    result = {"profile": "80% of bound sinusoids, 0.13-0.37 Hz, 10 s", "reference": "RK4 1 ms",
              "reference_self_error": compare(ref, fine), "rows": []}
    for h in substeps:
        traj, cost, p_lin, h_max = ode_rollout(torques, h)
        row = {"substep_s": h, "cost_ms_per_step": 1e3 * cost, "linear_momentum_final": p_lin,
               "angular_momentum_max": h_max, **compare(traj, ref)}
        result["rows"].append(row)
        if progress:
            print(f"substep {h * 1e3:7.4f} ms  ee {row['ee_err_max_mm']:8.2f} mm  joint {row['joint_err_max_pct']:6.2f} %  "
                  f"|L| {h_max:.2e}  {row['cost_ms_per_step']:.2f} ms/step", file=sys.stderr, flush=True)
    return result


def markdown(result: dict) -> str:
    lines = ["| substep (ms) | max EE error (mm) | max joint error (% of motion) | max abs(L) (kg m^2/s) | cost (ms per control step) |",
             "|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['substep_s'] * 1e3:g} | {r['ee_err_max_mm']:.2f} | {r['joint_err_max_pct']:.2f} | "
                     f"{r['angular_momentum_max']:.2e} | {r['cost_ms_per_step']:.2f} |")
    s = result["reference_self_error"]
    lines.append(f"\nReference (RK4 1 ms) against RK4 0.25 ms: {s['ee_err_max_mm']:.4f} mm, {s['joint_err_max_pct']:.4f} % of motion.")
    return "\n".join(lines)


def plot(result: dict, path: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    h = np.array([r["substep_s"] for r in result["rows"]]) * 1e3
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    ax[0].loglog(h, [r["ee_err_max_mm"] for r in result["rows"]], "o-")
    ax[0].axhline(10, color="r", ls="--", label="10 mm bar")
    ax[0].set(xlabel="substep (ms)", ylabel="max EE error (mm)", title="End-effector error vs RK4 reference")
    ax[1].loglog(h, [r["joint_err_max_pct"] for r in result["rows"]], "o-")
    ax[1].axhline(2, color="r", ls="--", label="2 % bar")
    ax[1].set(xlabel="substep (ms)", ylabel="max joint error (% of motion)", title="Joint error")
    ax[2].loglog(h, [r["angular_momentum_max"] for r in result["rows"]], "o-")
    ax[2].set(xlabel="substep (ms)", ylabel="max |L| (kg m^2/s)", title="Angular momentum drift (L0 = 0)")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
        a.invert_xaxis()
    ax[0].legend(); ax[1].legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, help="write the result as JSON here")
    ap.add_argument("--plot", type=Path, help="write the error-vs-substep figure (PNG) here")
    ap.add_argument("--substeps", type=float, nargs="+", default=SUBSTEPS, help="substeps in seconds")
    args = ap.parse_args()
    result = run(args.substeps)
    print(markdown(result))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1) + "\n")
    if args.plot:
        plot(result, args.plot)


if __name__ == "__main__":
    main()
