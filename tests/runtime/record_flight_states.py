"""Records the states of flights of a policy: the paper scenario flown closed loop in the simulator (ffm.sim,
the flight-default substep) by the checkpoint's fp32 actor on the runtime's observation builder (ffm.obs),
400 control steps an episode, without and with sensor noise. The measured state of every step is written
as raw little-endian doubles in ffm_state order (41 per state): the state set of the int8 deviation
(make bench-runtime, runtime/README.md "int8").

    python tests/runtime/record_flight_states.py --ckpt runtime/policy/default_policy.pt --out states.f64
"""
import argparse
from pathlib import Path

import numpy as np
import torch

from ffm import obs as ffm_obs
from ffm import sim as ffsim
from ffm.export import ffm_checkpoint
from ffm.fileio import atomic_write_bytes


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ckpt", required=True, type=Path, help="the checkpoint that flies")
    ap.add_argument("--out", required=True, type=Path, help="states file to write (n x 41 doubles)")
    ap.add_argument("--noisy-seeds", type=int, default=3, help="noisy episodes after the noise-free one (default 3)")
    ap.add_argument("--steps", type=int, default=400, help="control steps per episode (default 400: 10 s)")
    args = ap.parse_args()
    if args.noisy_seeds < 0 or args.steps < 1:
        ap.error("--noisy-seeds must be >= 0 and --steps >= 1")
    lay = ffm_obs.ObsLayout()
    ck = ffm_checkpoint.load(args.ckpt)
    actor = ffm_checkpoint.actor_from_checkpoint(ck)
    scale = ck["action_scale"].numpy().astype(np.float64)
    rows = []
    for ep in range(1 + args.noisy_seeds):
        sim = ffsim.Simulator(noise_on=1 if ep > 0 else 0)
        sim.reset(seed=ep)
        for k in range(args.steps + 1):
            m = sim.measured()
            rec = lay.new_states(1)
            for name in lay.state_dtype.names:
                rec[name][0] = getattr(m, name)
            rows.append(np.concatenate([np.asarray(rec[name][0], "<f8").reshape(-1) for name in lay.state_dtype.names]))
            if k == args.steps:
                break
            obs, faults = lay.build(rec)
            if faults:
                torque = np.zeros(6)   # what the runtime flies on a refused state: the safe action
            else:
                with torch.no_grad():
                    a = actor(torch.from_numpy(obs[None, :])).numpy()[0].astype(np.float64)
                torque = a * scale
            sim.step(torque)
        print(f"record_flight_states: episode {ep} ({'noise' if ep else 'no noise'}): {args.steps + 1} states")
    out = np.ascontiguousarray(np.stack(rows), "<f8")
    assert out.shape[1] * 8 == lay.state_dtype.itemsize
    atomic_write_bytes(args.out, out.tobytes())
    print(f"record_flight_states: {len(rows)} states -> {args.out}")


if __name__ == "__main__":
    main()
