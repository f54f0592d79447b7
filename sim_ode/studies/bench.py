"""Simulator benchmark: control steps per second on one core per substep, the angular-momentum drift
each substep costs over a 10 s episode of aggressive torques, and the speed-up of stepping two
simulators at once. Ratios are measured in this one run; absolute numbers depend on the machine.

    .venv/bin/python -m ffm.sim.studies.bench [--steps N]
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

from ffm import sim as ffsim  # noqa: E402
from ffm.sim.studies.profiles import sinusoids  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=400, help="control steps per measurement (default 400 = 10 s)")
    args = ap.parse_args()
    torques = sinusoids(args.steps)
    default = ffsim.default_substep()
    rows = []
    for h in (1e-3, 5e-4, 2e-4, 1e-4, 5e-5, default):
        sim = ffsim.Simulator(max_substep=h)
        sim.reset()
        drift = 0.0
        t0 = time.perf_counter()
        for u in torques:
            sim.step(u)
        wall = time.perf_counter() - t0
        sim.reset()
        for u in torques:
            sim.step(u)
            drift = max(drift, float(np.linalg.norm(sim.momentum()[1])))
        rows.append((h, len(torques) / wall, drift))
    base_rate = rows[-1][1]
    print(f"simulator throughput, one core, {args.steps} control steps of 0.025 s (80%-of-bound sinusoids)")
    print(f"{'substep (ms)':>13} {'steps/s':>10} {'x real time':>12} {'x default':>10} {'max |L| (kg m^2/s)':>20}")
    for h, rate, drift in rows:
        tag = "  <- flight default" if h == default else ""
        print(f"{h * 1e3:13.4f} {rate:10.0f} {rate * 0.025:12.1f} {rate / base_rate:10.1f} {drift:20.2e}{tag}")

    h = 2e-4
    sims = [ffsim.Simulator(max_substep=h) for _ in range(2)]
    for s in sims:
        s.reset()
    u2 = np.stack([torques, -torques], axis=1)
    t0 = time.perf_counter()
    for k in range(args.steps):
        ffsim.step_many(sims, u2[k], n_threads=1)
    seq = time.perf_counter() - t0
    t0 = time.perf_counter()
    for k in range(args.steps):
        ffsim.step_many(sims, u2[k], n_threads=2)
    par = time.perf_counter() - t0
    print(f"\nstep_many, 2 simulators at {h * 1e3:g} ms substep: 2 threads are {seq / par:.2f}x one thread")


if __name__ == "__main__":
    main()
