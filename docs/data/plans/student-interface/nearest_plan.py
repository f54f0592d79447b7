"""Study (session 19, issue 15): how far does a plan carry to a nearby scenario? Not product code.

Each of the last --holdout planned draws (by name) is flown with the plan of its nearest *other* planned draw, chosen
by target position (m) and orientation (rad, x ORIENT_WEIGHT m/rad) and obstacle centre (x OBSTACLE_WEIGHT): the
time-free tracker law in torques (plan_student_study.py, gains wn 2, 1, 1, 2, 2, 2), then hold-avoid within 0.2 m and
30 deg at rest. A plan generator that interpolated between plans would have at least this density to work from.

    python docs/data/plans/student-interface/nearest_plan.py --holdout 40
"""
from __future__ import annotations

import argparse
import json
import os
import sys

os.environ.setdefault("IFACE", "torque")
os.environ.setdefault("WN", "2,1,1,2,2,2")
os.environ.setdefault("NEAR", "0.2,30")
os.environ.setdefault("SLOW", "0.1")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402

import plan_student_study as S  # noqa: E402
from ffm.training.plan_teacher import Plan  # noqa: E402

ORIENT_WEIGHT = 0.5      # m per rad
OBSTACLE_WEIGHT = 0.5


def key(sc):
    q = np.asarray(sc.target_quat)
    return np.asarray(sc.target_pos), q / np.linalg.norm(q), np.asarray(sc.obstacle_pos)


def distance(a, b):
    (pa, qa, oa), (pb, qb, ob) = a, b
    ang = 2 * np.arccos(min(1.0, abs(float(qa @ qb))))
    return float(np.linalg.norm(pa - pb) + ORIENT_WEIGHT * ang + OBSTACLE_WEIGHT * np.linalg.norm(oa - ob))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--holdout", type=int, default=40)
    ap.add_argument("--substep", type=float, default=5e-4)
    args = ap.parse_args(argv)
    scs, plans = S.planned()
    lib, held = list(range(len(scs) - args.holdout)), list(range(len(scs) - args.holdout, len(scs)))
    keys = [key(s) for s in scs]
    borrowed, dists = [], []
    for i in held:
        j = min(lib, key=lambda j: distance(keys[i], keys[j]))
        dists.append(distance(keys[i], keys[j]))
        p = plans[j]
        borrowed.append(Plan(p.tau, p.q, p.qd, p.obstacle_radius, np.asarray(scs[i].target_pos), p.name))
    teacher = S.TimeFreeTeacher(borrowed)
    scale = np.ones(6)
    res = []
    for b in S.batched([scs[i] for i in held], 8):
        res += S.run_episodes(b, None, teacher, scale, False, args.substep, handover="near-slow", record=False)
    own = S.TimeFreeTeacher([plans[i] for i in held])
    res_own = []
    for b in S.batched([scs[i] for i in held], 8):
        res_own += S.run_episodes(b, None, own, scale, False, args.substep, handover="near-slow", record=False)
    print(json.dumps({"library": len(lib), "held_out": len(held),
                      "nearest_distance_median": float(np.median(dists)),
                      "borrowed_plan": S.summary(res), "own_plan": S.summary(res_own),
                      "borrowed_min_d_median_m": float(np.median([r["min_distance_m"] for r in res]))}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
