"""Study (session 19, issue 15): can a plan fly from its reference states alone? Not product code.

A plan *generator* (a network proposing a scenario's reference states, C's tracker closing the loop) would give C
states, not torques, so C would make the feed-forward. Here the feed-forward is H*(q_k) qdd_k, with qdd by central
differences of the plan's 25 ms states (the velocity terms of the free-floating dynamics left out, as ffm_free_floating
has none), in place of the plan's torque tau_k; the rest is plan_student_study.py's time-free law in torques, wn 4,
and the hand-over at rest. Modes: fd (rates by differences too), trueqd (the plan's rates), tau (the plan's own
torque: the control, 100 %). The 75 plans of seeds 0-74.

    python docs/data/plans/student-interface/reference_only.py fd|trueqd|tau
"""
import os
import sys

import numpy as np
os.environ.setdefault("IFACE", "torque"); os.environ.setdefault("NEAR", "0.2,30"); os.environ.setdefault("SLOW", "0.1")
os.environ.setdefault("SCENARIOS", "docs/data/plans/train-r0.2"); os.environ.setdefault("PLANS", "docs/data/plans/train-r0.2"); os.environ.setdefault("MAX_SEED", "74")
sys.path.insert(0, "docs/data/plans/student-interface")
import plan_student_study as S  # noqa: E402
from ffm import sim as ffsim  # noqa: E402
from ffm.training.plan_teacher import Plan  # noqa: E402
scs, plans = S.planned()
sim = ffsim.Simulator(max_substep=5e-4)
mode = sys.argv[1]
out, errs = [], []
for p in plans:
    dt = 0.025
    q = np.unwrap(p.q, axis=0)
    qd = np.gradient(q, dt, axis=0) if mode != "trueqd" else p.qd
    qdd = np.gradient(qd, dt, axis=0)
    tau = np.zeros_like(p.tau)
    for k in range(p.steps):
        sim.reset(ffsim.default_scenario().set(initial_joint_pos=p.q[k]), seed=0)
        M, _ = sim.reference_joint_inertia()
        tau[k] = M @ qdd[k]
    out.append(Plan(tau if mode != "tau" else p.tau, p.q, qd if mode == "fd" else p.qd, p.obstacle_radius, p.target_pos, p.name))
    errs.append(np.sqrt(np.mean(((tau - p.tau) / S.TORQUE_BOUNDS) ** 2)))
teacher = S.TimeFreeTeacher(out)
res = []
for b in S.batched(scs, 8):
    res += S.run_episodes(b, None, teacher, np.ones(6), False, 5e-4, handover="near-slow", record=False)
print(mode, S.summary(res), "feed-forward RMS error / bound: median", round(float(np.median(errs)), 3))
