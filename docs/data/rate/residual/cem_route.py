"""Study (session 19, issue 15): per-scenario search over a route parameter of hold-avoid. Not product code.

Session 18 left "non-gradient search over a residual's few parameters, judged by the verdict" as the RL-side idea
that does not follow a critic. Here: hold-avoid (C, through training/rate_loop.py: its task rates, its execution, its
hand-over at 0.2 m / 30 deg) plus a constant joint-rate bias b (6 values, at most BMAX rad/s each) for the first T s
(0-6 s), 7 parameters. CEM: 16 candidates, 4 elites, 4 iterations (64 flights), per validation scenario that
hold-avoid misses; in-process, training substep, noise off. Scored by the verdict: strict first (then sooner), else
closer at the end. If the best per scenario docked most misses, a network could learn the parameter per scenario.

    python docs/data/rate/residual/cem_route.py [MISSES] [BMAX]     # from the repository root; ~9 s per scenario
"""
import sys
import time

import numpy as np
from pathlib import Path
from ffm import sim as ffsim
from ffm.training.rate_loop import RateLoop, Handover
REPO = Path('.')
val = [ffsim.load_scenario_file(f) for f in sorted((REPO/'sim_ode/scenarios/validation').glob('*.scenario'))]
loop = RateLoop(0.2)
BMAX = float(sys.argv[2]) if len(sys.argv) > 2 else 0.2
def fly(sc, params_list, substep=5e-4):
    n = len(params_list)
    sims = [ffsim.Simulator(max_substep=substep) for _ in range(n)]
    for s in sims: s.reset(sc, seed=0)
    hands = [Handover(loop.lib) for _ in range(n)]
    for h in hands: h.reset()
    for t in range(400):
        u = np.zeros((n, 6))
        for i, s in enumerate(sims):
            m = s.measured()
            if hands[i].holding(m):
                u[i], _ = loop.hold(m)
            else:
                qd, f = loop.rates(m)
                b, T = params_list[i][:6] * BMAX, (params_list[i][6] + 1) * 3.0
                if t * 0.025 < T: qd = qd + b
                u[i], _ = loop.execute(m, qd)
        ffsim.step_many(sims, u, 1)
    return [s.episode_result().as_dict() for s in sims]
def score(r):
    if r['strict_success']: return 100 - r['strict_time_to_capture_s']
    if r['collision']: return -100
    return -10 * r['final_distance_m'] - 0.1 * r['final_orientation_error_deg'] + 5 * r['strict_longest_hold_s']
t0 = time.time()
base = [fly(sc, [np.array([0,0,0,0,0,0,-1.0])])[0] for sc in val]
miss = [i for i, r in enumerate(base) if not r['strict_success']]
print('hold-avoid strict', sum(r['strict_success'] for r in base), 'of', len(val), 'misses', miss, f'{time.time()-t0:.0f}s', flush=True)
rng = np.random.default_rng(0)
fixed = 0
lim = int(sys.argv[1]) if len(sys.argv) > 1 else len(miss)
for i in miss[:lim]:
    mu, sd = np.zeros(7), np.full(7, 0.5)
    best = (-1e9, None, None)
    for it in range(4):
        P = np.clip(mu + sd * rng.standard_normal((16, 7)), -1, 1)
        rs = fly(val[i], list(P))
        sc = np.array([score(r) for r in rs])
        el = P[np.argsort(sc)[-4:]]
        mu, sd = el.mean(0), el.std(0) + 0.05
        j = int(np.argmax(sc))
        if sc[j] > best[0]: best = (sc[j], P[j], rs[j])
    ok = best[2]['strict_success']
    fixed += ok
    print(i, 'base', base[i]['verdict_name'], round(base[i]['final_distance_m'],3), '-> best', best[2]['verdict_name'], ok, round(best[0],2), np.round(best[1],2).tolist(), f'{time.time()-t0:.0f}s', flush=True)
print('fixed', fixed, 'of', min(lim, len(miss)))
