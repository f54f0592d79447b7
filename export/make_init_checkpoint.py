#!/usr/bin/env python3
"""Write a seeded, untrained checkpoint: the source of build/gen/init_policy.h (the bench's policy) and of
the parity tests' fixture. Deterministic: same arguments, same tensors,
fixed provenance date (so the exported header is byte-identical build after build)."""
import argparse
import sys
from pathlib import Path

import torch

HERE = Path(__file__).resolve().parent

from ffm.export import ffm_checkpoint  # noqa: E402
from ffm import obs as ffm_obs  # noqa: E402


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--gain", type=float, default=1.0,
                   help="multiply the initial weights (the parity fixture uses > 1 so tanh saturates "
                        "as in a trained actor)")
    p.add_argument("--norm", choices=["identity", "ranges"], default="identity",
                   help="obs normalization: identity, or centred and scaled by the layout's plausible ranges")
    p.add_argument("--obs-lib")
    a = p.parse_args(argv)

    lay = ffm_obs.ObsLayout(a.obs_lib)
    torch.manual_seed(a.seed)
    actor = ffm_checkpoint.Actor(lay.dim)
    with torch.no_grad():
        for prm in actor.parameters():
            prm.mul_(a.gain)
    mean, std = torch.zeros(lay.dim), torch.ones(lay.dim)
    if a.norm == "ranges":
        for name, off, n, _, _, lo, hi in lay.fields:
            mean[off:off + n] = (lo + hi) / 2
            std[off:off + n] = (hi - lo) / 4  # +-2 std covers the range
    ck = ffm_checkpoint.make(
        actor.mlp_state_dict(), mean, std, lay.version, lay.hash,
        config={"kind": "random-init", "seed": a.seed, "gain": a.gain, "norm": a.norm},
        provenance={"git_commit": "none", "date": "1970-01-01T00:00:00Z",
                    "source": f"export/make_init_checkpoint.py --seed {a.seed} --gain {a.gain} --norm {a.norm}"})
    ffm_checkpoint.save(a.out, ck)
    return 0


if __name__ == "__main__":
    sys.exit(main())
