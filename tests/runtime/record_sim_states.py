"""Records simulator states for the parity test: the measured (sensor-model) states a flight would see,
over a few noisy episodes of bounded random and sinusoidal torques, in the observation builder's state
record layout (the field names come from libffm_obs, the values from libffsim).

    python tests/runtime/record_sim_states.py --out build/gen/recorded_states.npy [--episodes 6]
"""
import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
from ffm import obs as ffm_obs  # noqa: E402
from ffm import sim as ffsim  # noqa: E402
from ffm.sim.studies.profiles import random_bounded, sinusoids  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--episodes", type=int, default=6, help="episodes of 400 steps (default 6: 2406 states)")
    args = ap.parse_args()
    dtype = ffm_obs.ObsLayout().state_dtype
    sim = ffsim.Simulator(max_substep=5e-4, noise_on=1)  # coarse is fine: these are inputs, not physics
    records = []
    for ep in range(args.episodes):
        # moderate torques: a flight's joints stay inside the builder's plausible ranges (two turns); the
        # full-bound profiles of the physics tests spin the light wrist past them, which the guards refuse
        torques = sinusoids(400, fraction=0.1 + 0.05 * ep) if ep % 2 else random_bounded(400, seed=ep, fraction=0.3)
        sim.reset(seed=ep)
        for k in range(401):
            m = sim.measured()
            rec = np.zeros((), dtype=dtype)
            for name in dtype.names:
                rec[name] = getattr(m, name)
            records.append(rec)
            if k < 400:
                sim.step(torques[k])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.save(args.out, np.array(records, dtype=dtype))
    print(f"recorded {len(records)} simulator states -> {args.out}")


if __name__ == "__main__":
    main()
