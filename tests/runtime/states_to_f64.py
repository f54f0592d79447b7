"""Writes recorded simulator states (record_sim_states.py's .npy, ffm_state records) as raw little-endian
doubles, 41 per state in ffm_state order: the input of check-bits and of the int8 parity and deviation runs.

    python tests/runtime/states_to_f64.py IN.npy OUT.f64 [--n 10000]
"""
import argparse
from pathlib import Path

import numpy as np

from ffm import obs as ffm_obs


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("inp", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--n", type=int, default=10000)
    args = ap.parse_args()
    lay = ffm_obs.ObsLayout()
    rec = np.load(args.inp)
    if len(rec) < args.n:
        raise SystemExit(f"states_to_f64: {args.inp} holds {len(rec)} states, {args.n} asked")
    rec = rec[: args.n]
    out = np.concatenate([np.asarray(rec[name], "<f8").reshape(len(rec), -1) for name in lay.state_dtype.names], axis=1)
    assert out.shape[1] * 8 == lay.state_dtype.itemsize, (out.shape, lay.state_dtype.itemsize)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_bytes(np.ascontiguousarray(out).tobytes())
    print(f"states_to_f64: {len(rec)} states -> {args.out}")


if __name__ == "__main__":
    main()
