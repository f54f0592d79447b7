"""The 2M-step runs' curves beside the paper's Figures 4 and 7:
`python -m ffm.training.paper_curves runs/paper2m-case1-seed0 runs/paper2m-case1-seed1 ... --out docs/img/paper2m`

Reads each run's metrics.csv (one row per training episode, train.py) and eval.csv, and writes
  <out>.csv   run, case, seed, episode, global_step, wall_s, return, min_d, min_theta_deg, captured
              (captured: the paper's capture in that training episode: the EE entered the region
              d < d0, theta < theta0 and stayed in it to the end, capture_fraction_after_entry = 1)
  <out>.png   per run: episode return and its 100-episode moving average (the paper's Fig. 4 / Fig. 7 axes:
              episode reward against episode), min d per episode against d0, and the greedy evaluations
              (flight substep) where eval.csv has them, a ring where one captured and held
  <out>-runs.csv  one row per run: its length (episodes, env steps, wall), its greedy evaluations and how many
              captured and held, when the first did (step, episode, wall), its training captures; printed
              as a Markdown table (the one REPRODUCTION.md and docs/training.md quote)
--prior RUN CSV [EVAL_CSV] adds a run whose folder is gone from an earlier <out>.csv (its training rows) and,
where given, its committed eval.csv: the runs that finished in earlier sessions (docs/data/paper2m/).
The paper: case 1 converges near episode 5,000 (of 10,000), Fig. 4; case 2 Fig. 7.
"""
from __future__ import annotations

import argparse
import csv
import io
import json
from pathlib import Path

from ffm.fileio import atomic_write_bytes
from ffm.training.reward import RewardConfig
from ffm.training.plots import _save, moving_average, plt

SUMMARY_FIELDS = ["run", "case", "seed", "buffer_size", "episodes", "env_steps", "wall_s", "greedy_evals",
                  "greedy_captured_and_held", "first_held_step", "first_held_episode", "first_held_wall_s",
                  "greedy_best_min_d", "training_captured", "first_training_capture_step"]
FIELDS = ["run", "case", "seed", "episode", "global_step", "wall_s", "return", "min_d", "min_theta_deg", "captured"]


def _f(x, default=float("nan")):
    try:
        return float(x)
    except (TypeError, ValueError):
        return default


def _read_csv(path: Path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def load_run(run: Path):
    for name in ("config.json", "metrics.csv"):
        if not (run / name).is_file():
            raise SystemExit(f"paper_curves: {run}: no {name} (not a training run folder)")
    cfg = json.loads((run / "config.json").read_text())
    rows = _read_csv(run / "metrics.csv")
    if not rows:
        raise SystemExit(f"paper_curves: {run}/metrics.csv: no rows")
    ev = _read_csv(run / "eval.csv") if (run / "eval.csv").exists() else []
    case = Path(str(cfg.get("source", run.name))).stem
    out = []
    for r in rows:
        out.append({"run": run.name, "case": case, "seed": cfg["run"]["seed"], "episode": int(r["episode"]),
                    "global_step": int(r["global_step"]), "wall_s": _f(r["wall_s"]), "return": _f(r["return"]),
                    "min_d": _f(r["min_d"]), "min_theta_deg": _f(r["min_theta_deg"]),
                    "captured": int(_f(r.get("time_in_capture_s"), 0) > 0
                                    and _f(r.get("capture_fraction_after_entry"), 0) >= 1.0)})
    return out, ev, cfg


def load_prior(spec, d0):
    if len(spec) not in (2, 3):
        raise SystemExit(f"paper_curves: --prior {' '.join(spec)}: give RUN CSV [EVAL_CSV]")
    name, path = spec[0], Path(spec[1])
    if not path.is_file():
        raise SystemExit(f"paper_curves: --prior {name}: no file {path}")
    all_rows = _read_csv(path)
    if all_rows and not set(FIELDS) <= set(all_rows[0]):
        raise SystemExit(f"paper_curves: --prior {name}: {path} is not a paper_curves CSV (columns {', '.join(FIELDS)})")
    rows = [r for r in all_rows if r["run"] == name]
    if not rows:
        raise SystemExit(f"paper_curves: --prior {name}: {path} has no rows of run {name}")
    out = [{"run": name, "case": r["case"], "seed": int(r["seed"]), "episode": int(r["episode"]),
            "global_step": int(r["global_step"]), "wall_s": _f(r["wall_s"]), "return": _f(r["return"]),
            "min_d": _f(r["min_d"]), "min_theta_deg": _f(r["min_theta_deg"]), "captured": int(r["captured"])}
           for r in rows]
    ev = _read_csv(Path(spec[2])) if len(spec) == 3 else []
    return out, ev, {"reward": {"d0": d0}}


def _held(e) -> bool:
    return str(e.get("captured_and_held", "")).strip().lower() in ("true", "1")


def run_summary(rows, ev, cfg) -> dict:
    """One run's line of the table: the last training row says how far it went (its wall_s counts every
    session it ran in), the greedy evaluations (eval.csv, flight substep) say when it first captured and held."""
    last = rows[-1]
    held = [e for e in ev if _held(e)]
    first = held[0] if held else None
    captured = [r for r in rows if r["captured"]]
    mins = [_f(e["min_d"]) for e in ev if _f(e["min_d"]) == _f(e["min_d"])]
    return {"run": last["run"], "case": last["case"], "seed": last["seed"],
            "buffer_size": cfg.get("agent", {}).get("buffer_size", ""), "episodes": last["episode"] + 1,
            "env_steps": last["global_step"], "wall_s": round(last["wall_s"], 1), "greedy_evals": len(ev),
            "greedy_captured_and_held": len(held),
            "first_held_step": int(first["global_step"]) if first else "",
            "first_held_episode": int(first["episode"]) if first else "",
            "first_held_wall_s": round(_f(first["wall_s"]), 1) if first else "",
            "greedy_best_min_d": round(min(mins), 3) if mins else "",
            "training_captured": len(captured),
            "first_training_capture_step": captured[0]["global_step"] if captured else ""}


def _n(x) -> str:
    return f"{x:,}" if isinstance(x, int) else str(x)


def markdown_table(summaries) -> str:
    head = ("| run | buffer | episodes | env steps | wall (h) | greedy evaluations captured and held | first "
            "captured and held (step, episode, wall h) | best greedy min d (m) | training episodes captured |")
    lines = [head, "|" + "---|" * 9]
    for s in summaries:
        first = (f"{s['first_held_step']:,}, {s['first_held_episode']:,}, {s['first_held_wall_s'] / 3600:.2f}"
                 if s["first_held_step"] != "" else "never" if s["greedy_evals"] else "-")
        greedy = f"{s['greedy_captured_and_held']} of {s['greedy_evals']}" if s["greedy_evals"] else "- (no eval.csv)"
        lines.append(f"| {s['run']} | {_n(s['buffer_size'])} | {s['episodes']:,} | {s['env_steps']:,} | "
                     f"{s['wall_s'] / 3600:.2f} | {greedy} | {first} | "
                     f"{s['greedy_best_min_d']} | {s['training_captured']:,} of {s['episodes']:,} |")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m ffm.training.paper_curves", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="*", type=Path)
    p.add_argument("--prior", nargs="+", action="append", default=[], metavar="RUN CSV [EVAL_CSV]",
                   help="a finished run's rows from an earlier <out>.csv (and its eval.csv)")
    p.add_argument("--out", type=Path, required=True, help="output stem (writes <out>.csv and <out>.png)")
    p.add_argument("--window", type=int, default=100)
    p.add_argument("--title", default="paper-faithful DDPG, 2M env steps")
    a = p.parse_args(argv)
    if a.window < 1:
        p.error(f"--window {a.window}: must be at least 1")
    runs = [load_run(r) for r in a.runs]
    if not runs and not a.prior:
        p.error("no runs: give run folders or --prior")
    d0 = runs[0][2]["reward"]["d0"] if runs else RewardConfig().d0
    runs += [load_prior(spec, d0) for spec in a.prior]
    names = [rows[0]["run"] for rows, _, _ in runs]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=FIELDS)
    w.writeheader()
    for rows, _, _ in runs:
        w.writerows(rows)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(a.out.with_suffix(".csv"), buf.getvalue().encode())
    summaries = [run_summary(rows, ev, cfg) for rows, ev, cfg in runs]
    sbuf = io.StringIO()
    sw = csv.DictWriter(sbuf, fieldnames=SUMMARY_FIELDS)
    sw.writeheader()
    sw.writerows(summaries)
    runs_csv = a.out.with_name(a.out.name + "-runs.csv")
    atomic_write_bytes(runs_csv, sbuf.getvalue().encode())
    fig, ax = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    for (rows, ev, cfg), name in zip(runs, names):
        ep = [r["episode"] for r in rows]
        ret = [r["return"] for r in rows]
        line, = ax[0].plot(ep, ret, alpha=0.15, lw=0.5)
        ax[0].plot(ep, moving_average(ret, a.window), color=line.get_color(), label=name)
        ax[1].plot(ep, moving_average([r["min_d"] for r in rows], a.window), color=line.get_color())
        if ev:
            ax[1].plot([int(e["episode"]) for e in ev], [_f(e["min_d"]) for e in ev], ".", color=line.get_color(),
                       ms=3)
            held = [e for e in ev if _held(e)]
            ax[1].plot([int(e["episode"]) for e in held], [_f(e["min_d"]) for e in held], "o", mfc="none",
                       color=line.get_color(), ms=6)
        d0 = cfg["reward"]["d0"]
    ax[1].axhline(d0, color="k", ls="--", lw=0.8, label=f"d0 = {d0} m (capture region)")
    ax[0].set_ylabel("episode return")
    ax[1].set_ylabel("min d per episode (m)")
    ax[1].set_xlabel("episode (2M steps = 5,000 episodes; the paper's case 1 converges near 5,000, Fig. 4)")
    ax[0].legend(fontsize=7, title=f"training episodes, {a.window}-episode mean", title_fontsize=7)
    ax[1].plot([], [], ".", color="gray", label="greedy evaluation (flight substep)")
    ax[1].plot([], [], "o", mfc="none", color="gray", label="greedy evaluation captured and held")
    ax[1].legend(fontsize=7)
    ax[0].set_title(a.title + " (the paper's Fig. 4 / 7 axes: episode reward against episode)", fontsize=10)
    _save(fig, a.out.with_suffix(".png"))
    print(markdown_table(summaries))
    print(f"wrote {a.out.with_suffix('.csv')}, {runs_csv} and {a.out.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
