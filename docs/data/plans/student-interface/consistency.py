"""Study (session 20, issue 15): is a plan a function of its scenario? Not product code.

A student can only learn what its teacher repeats. This moves a committed training draw's start by 5 mrad on every
joint (random signs, seeded), plans the moved draws with the same method, and compares each plan with its original:
the torque difference (RMS over the common steps, in units of the plan's torque bound, 0.85 x the effort limit) and
the largest joint-angle difference. For scale, two different draws differ by about 0.68.

    python docs/data/plans/student-interface/consistency.py make --out runs/consistency train-3 train-7 train-12
    python -m ffm.training.time_optimal --joint-rate-scale 0.1 --torque-scale 0.85 --plan-obstacle-radius 0.2 \\
        --scenarios runs/consistency/*.scenario --plans runs/consistency/plans --out runs/consistency/plans.csv
    python docs/data/plans/student-interface/consistency.py compare --plans runs/consistency/plans train-3 train-7 train-12

(with --smooth-rates 0.1 --smooth-torques 0.1 --time-slack 0.1 into runs/consistency/plans-s10, and
--original-plans docs/data/plans/train-s10: the same for the smoothed plans; with --time-slack 0.2, and the three
originals planned the same way into their own folder, consistency-smoothed-slack0.2.md; adding --free-planes and
planning the originals in the same run, --original-plans the same folder: consistency-smoothed-slack0.2-free-planes.md).
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[4]
COMMITTED = REPO / "docs/data/plans/train-r0.2"
BOUND = 0.85 * np.array([6.0, 6.0, 6.0, 3.0, 3.0, 3.0])     # the plans' torque bound (--torque-scale 0.85)
START = 0.005       # rad: the start's move on every joint
COPIES = 2


def make(names, out: Path, seed: int) -> None:
    rng = np.random.default_rng(seed)
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        text = (COMMITTED / f"{name}.scenario").read_text()
        m = re.search(r"^initial_joint_pos\s*=\s*(.*)$", text, re.M)
        if m is None:
            raise SystemExit(f"error: {name}.scenario: no initial_joint_pos line")
        q0 = np.array([float(x) for x in m.group(1).split()])
        for k in range(COPIES):
            q = q0 + START * rng.choice([-1.0, 1.0], size=6)
            moved = text.replace(m.group(0), "initial_joint_pos = " + " ".join(repr(float(x)) for x in q))
            (out / f"{name}-p{k}.scenario").write_text(moved)
    print(f"consistency: {COPIES * len(names)} moved draws in {out}")


def compare(names, plans: Path, originals: Path) -> None:
    from ffm.training.plan_teacher import read_plan

    def load(path):
        p = read_plan(path)
        return p.tau / BOUND, np.unwrap(p.q, axis=0)
    print("| draw | copy | steps (original, moved) | torque difference, RMS / bound: joints 1-6 | all | "
          "largest joint-angle difference, rad: joints 1-6 |")
    print("|---|---|---|---|---|---|")
    for name in names:
        tau0, q0 = load(originals / f"{name}.plan")
        for k in range(COPIES):
            path = plans / f"{name}-p{k}.plan"
            if not path.exists():
                print(f"| {name} | p{k} | no plan | | | |")
                continue
            tau, q = load(path)
            n = min(len(tau0), len(tau))
            d = np.sqrt(np.mean((tau0[:n] - tau[:n]) ** 2, axis=0))
            dq = np.max(np.abs(q0[:n] - q[:n]), axis=0)
            print(f"| {name} | p{k} | {len(tau0)}, {len(tau)} | {', '.join(f'{x:.2f}' for x in d)} | "
                  f"{np.sqrt(np.mean(d ** 2)):.2f} | {', '.join(f'{x:.2f}' for x in dq)} |")
    a, b = load(originals / f"{names[0]}.plan")[0], load(originals / f"{names[1]}.plan")[0]
    n = min(len(a), len(b))
    print(f"\nfor scale, {names[0]} against {names[1]} (two draws): {np.sqrt(np.mean((a[:n] - b[:n]) ** 2)):.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["make", "compare"])
    ap.add_argument("names", nargs="+", help="committed training draws, e.g. train-3")
    ap.add_argument("--out", type=Path, default=REPO / "runs/consistency", help="make: where the moved draws go")
    ap.add_argument("--plans", type=Path, default=REPO / "runs/consistency/plans", help="compare: the moved plans")
    ap.add_argument("--original-plans", type=Path, default=COMMITTED, help="compare: the originals' plans")
    ap.add_argument("--seed", type=int, default=7)
    a = ap.parse_args(argv)
    if a.mode == "make":
        make(a.names, a.out, a.seed)
    else:
        compare(a.names, a.plans, a.original_plans)
    return 0


if __name__ == "__main__":
    sys.exit(main())
