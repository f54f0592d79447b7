"""Study (session 20, issue 15): how well does a network read a plan's torques off the scenario? Not product code.

The plan students of session 19 fit their own draws and miss every new one. This measures the part of that which
does not depend on DAgger or on flying: the time-free teacher (plan_student_study.py, torque interface) flies each
plan of PLANS (seeds up to MAX_SEED) with a little action noise, its states and labels are recorded, the header's
400-300 actor is fitted on the plans in the first part, and its label error is measured on the states of the plans
held out (whole plans: new scenarios). Printed: the RMS error of the normalized torque, per joint and overall, on
the fitted plans and on the held-out ones, for one plan set; run it on two sets (time-optimal and smoothed) to
compare them.

    SCENARIOS=... PLANS=... MAX_SEED=74 IFACE=torque WN=2,1,1,2,2,2 \\
        python docs/data/plans/student-interface/learnability.py --holdout 15 --fit-steps 20000
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
import torch

os.environ.setdefault("IFACE", "torque")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import plan_student_study as S  # noqa: E402

from ffm.export import ffm_checkpoint  # noqa: E402
from ffm.training.env import obs_layout  # noqa: E402
from ffm.training.imitation import fit  # noqa: E402


def record(scs, teacher, scale, rng, noise):
    obs, lab = [], []
    for b in S.batched(scs, 8):
        _, o, a = S.run_episodes(b, None, teacher, scale, False, 5e-4, action_noise=noise, rng=rng,
                                 handover="near-slow")
        obs.append(o)
        lab.append(a)
    return np.concatenate(obs), np.concatenate(lab)


def rms(actor, O, A):
    with torch.no_grad():
        e = actor(torch.from_numpy(O)).numpy() - A
    return np.sqrt(np.mean(e ** 2, axis=0)), float(np.sqrt(np.mean(e ** 2)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--holdout", type=int, default=15, help="the last N plans (by name) are the new scenarios")
    ap.add_argument("--fit-plans", type=int, nargs="+", default=[0], help="fit on the first K plans before the "
                    "held-out ones, for each K given (0: all of them): the error against the number of plans")
    ap.add_argument("--fit-steps", type=int, default=20000)
    ap.add_argument("--action-noise", type=float, default=0.03, help="white noise on the teacher's actions while "
                    "recording (states beside the plan, as a student's would be)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    scs, plans = S.planned()
    teacher = S.TimeFreeTeacher(plans)
    scale = np.ones(6)
    t0 = time.time()
    n_all = len(scs) - args.holdout
    per_plan = [record([sc], teacher, scale, rng, args.action_noise) for sc in scs[:n_all]]
    Oh, Ah = record(scs[n_all:], teacher, scale, rng, args.action_noise)
    label_rms = float(np.sqrt(np.mean(Ah ** 2)))
    for k in args.fit_plans:
        n_fit = n_all if k == 0 else min(k, n_all)
        O = np.concatenate([o for o, _ in per_plan[:n_fit]])
        A = np.concatenate([a for _, a in per_plan[:n_fit]])
        actor = ffm_checkpoint.Actor(obs_layout().dim)
        actor.obs_mean.copy_(torch.from_numpy(O.mean(0)))
        actor.obs_std.copy_(torch.from_numpy(np.maximum(O.std(0), 0.05)))
        fit(actor, O, A, args.fit_steps // 2, 1e-3, 256, rng)
        loss = fit(actor, O, A, args.fit_steps - args.fit_steps // 2, 3e-4, 256, rng)
        fit_j, fit_all = rms(actor, O, A)
        new_j, new_all = rms(actor, Oh, Ah)
        print(json.dumps({"plans": str(S.PLANS), "fitted_plans": n_fit, "heldout_plans": args.holdout,
                          "fitted_states": len(O), "heldout_states": len(Oh), "loss": round(loss, 5),
                          "rms_fitted": round(fit_all, 4), "rms_heldout": round(new_all, 4),
                          "rms_heldout_per_joint": [round(float(x), 3) for x in new_j],
                          "rms_fitted_per_joint": [round(float(x), 3) for x in fit_j],
                          "heldout_label_rms": round(label_rms, 4), "wall_s": round(time.time() - t0)}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
