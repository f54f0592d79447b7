"""The 2M-step runs' curves beside the paper's Figures 4 and 7:
`python -m ffm.training.paper_curves runs/paper2m-case1-seed0 runs/paper2m-case1-seed1 ... --out docs/img/paper2m`

Reads each run's metrics.csv (one row per training episode, train.py) and eval.csv, and writes
  <out>.csv   run, case, seed, episode, global_step, wall_s, return, min_d, min_theta_deg, captured
              (captured: the paper's capture in that training episode: the EE entered the region
              d < d0, theta < theta0 and stayed in it to the end, capture_fraction_after_entry = 1)
  <out>.png   per run: episode return and its 100-episode moving average (the paper's Fig. 4 / Fig. 7 axes:
              episode reward against episode), min d per episode against d0, and the greedy evaluations
              (flight substep) where eval.csv has them
The paper: case 1 converges near episode 5,000 (of 10,000), Fig. 4; case 2 Fig. 7.
"""
from __future__ import annotations

import argparse
import csv
import io
import json
from pathlib import Path

from ffm.fileio import atomic_write_bytes
from ffm.training.plots import _save, moving_average, plt

FIELDS = ["run", "case", "seed", "episode", "global_step", "wall_s", "return", "min_d", "min_theta_deg", "captured"]


def _f(x, default=float("nan")):
    try:
        return float(x)
    except (TypeError, ValueError):
        return default


def load_run(run: Path):
    cfg = json.loads((run / "config.json").read_text())
    rows = list(csv.DictReader(open(run / "metrics.csv", newline="")))
    ev = list(csv.DictReader(open(run / "eval.csv", newline=""))) if (run / "eval.csv").exists() else []
    case = Path(str(cfg.get("source", run.name))).stem
    out = []
    for r in rows:
        out.append({"run": run.name, "case": case, "seed": cfg["run"]["seed"], "episode": int(r["episode"]),
                    "global_step": int(r["global_step"]), "wall_s": _f(r["wall_s"]), "return": _f(r["return"]),
                    "min_d": _f(r["min_d"]), "min_theta_deg": _f(r["min_theta_deg"]),
                    "captured": int(_f(r.get("time_in_capture_s"), 0) > 0
                                    and _f(r.get("capture_fraction_after_entry"), 0) >= 1.0)})
    return out, ev, cfg


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m ffm.training.paper_curves", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--out", type=Path, required=True, help="output stem (writes <out>.csv and <out>.png)")
    p.add_argument("--window", type=int, default=100)
    a = p.parse_args(argv)
    runs = [load_run(r) for r in a.runs]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=FIELDS)
    w.writeheader()
    for rows, _, _ in runs:
        w.writerows(rows)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(a.out.with_suffix(".csv"), buf.getvalue().encode())
    fig, ax = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    for (rows, ev, cfg), run in zip(runs, a.runs):
        ep = [r["episode"] for r in rows]
        ret = [r["return"] for r in rows]
        line, = ax[0].plot(ep, ret, alpha=0.15, lw=0.5)
        ax[0].plot(ep, moving_average(ret, a.window), color=line.get_color(), label=f"{run.name}")
        ax[1].plot(ep, moving_average([r["min_d"] for r in rows], a.window), color=line.get_color())
        if ev:
            ax[1].plot([int(e["episode"]) for e in ev], [_f(e["min_d"]) for e in ev], ".", color=line.get_color(),
                       ms=3)
        d0 = cfg["reward"]["d0"]
    ax[1].axhline(d0, color="k", ls="--", lw=0.8, label=f"d0 = {d0} m (capture region)")
    ax[0].set_ylabel("episode return (paper Fig. 4 / 7: episode reward)")
    ax[1].set_ylabel(f"min d (m), {a.window}-episode mean; dots: greedy eval")
    ax[1].set_xlabel("episode (paper: converges near 5,000; 2M steps = 5,000 episodes)")
    ax[0].legend(fontsize=7)
    ax[1].legend(fontsize=7)
    ax[0].set_title("paper-faithful DDPG, 2M env steps")
    _save(fig, a.out.with_suffix(".png"))
    print(f"wrote {a.out.with_suffix('.csv')} and {a.out.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
