"""Training curves against WALL time, runs side by side (docs/training.md "Training speed"):
`python -m ffm.training.speed_curves runs/speed-paper-seed0 runs/speed-fast-seed0 --out docs/img/speed-case1`

Reads each run's metrics.csv and eval.csv (train.py's) and writes <out>.png: the episode return's moving
average against wall minutes (top), min d per episode (moving average) and the greedy evaluations (dots)
against wall minutes (bottom), one colour per run, and prints per run: env steps, wall, steps/s, the return's
moving average at the first and the last episode, the best greedy min d.
"""
from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from ffm.fileio import WriteError
from ffm.training.plots import _save, moving_average, plt


def _rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m ffm.training.speed_curves", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", type=Path, help="train.py run folders")
    p.add_argument("--out", type=Path, required=True, help="output stem (writes <out>.png)")
    p.add_argument("--window", type=int, default=40, help="moving-average window in episodes (default 40)")
    a = p.parse_args(argv)
    if a.window < 1:
        sys.exit(f"--window {a.window}: must be >= 1")
    fig, ax = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    for run in a.runs:
        rows = _rows(run / "metrics.csv")
        if not rows:
            sys.exit(f"{run}: no metrics.csv rows (not a train.py run folder, or no checkpoint yet)")
        try:
            t = [float(r["wall_s"]) / 60 for r in rows]
            ret = moving_average([float(r["return"]) for r in rows], a.window)
            mind = moving_average([float(r["min_d"]) for r in rows], a.window)
        except (KeyError, ValueError) as e:
            sys.exit(f"{run}/metrics.csv: bad row ({e})")
        line, = ax[0].plot(t, ret, label=run.name)
        ax[1].plot(t, mind, color=line.get_color())
        ev = _rows(run / "eval.csv")
        if ev:
            ax[1].plot([float(e["wall_s"]) / 60 for e in ev], [float(e["min_d"]) for e in ev], ".",
                       color=line.get_color(), ms=4)
        steps, wall = int(rows[-1]["global_step"]), float(rows[-1]["wall_s"])
        best = min((float(e["min_d"]) for e in ev), default=float("nan"))
        print(f"{run.name}: {steps} env steps in {wall / 60:.1f} min ({steps / max(wall, 1e-9):.0f} steps/s), "
              f"return (moving avg) {ret[0]:.0f} -> {ret[-1]:.0f}, best greedy min d {best:.3f} m")
    ax[0].set_ylabel(f"episode return, {a.window}-episode mean")
    ax[1].set_ylabel("min d (m); dots: greedy eval")
    ax[1].set_xlabel("wall time (min)")
    ax[0].legend(fontsize=8)
    try:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        _save(fig, a.out.with_suffix(".png"))
    except (OSError, WriteError) as e:
        sys.exit(f"speed_curves: {e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
