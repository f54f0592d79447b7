"""Strict entry times of flown controllers against the time-optimal reference, one figure.

    python -m ffm.training.against_reference --run plan=runs/evalset-plan-noise1 --run hold-avoid=runs/evalset-ha-noise1 \\
        [--reference docs/data/time_optimal.csv] --out docs/img/against_reference.png

Each --run NAME=DIR is an eval-set output folder (its episodes.csv, training/eval_set.py). For every benchmark
scenario with a verified reference (time_optimal.is_verified), a point at (the reference's strict entry, the
run's strict entry); a miss is drawn at the top edge. Lines: y = x (the optimum) and y = 1.2 x (issue 15's bar).
The legend gives each run's strict count and median ratio over the reference scenarios (a miss counts as
infinitely slow, as eval-set's summary does).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from ffm import REPO


def load_runs(specs: list[str]) -> list[tuple[str, list[dict]]]:
    from ffm.training.eval_set import EvalError, read_episodes
    runs = []
    for spec in specs:
        name, sep, d = spec.partition("=")
        if not sep or not name or not d:
            raise SystemExit(f"against_reference: --run {spec!r}: expected NAME=DIR")
        try:
            runs.append((name, read_episodes(Path(d) / "episodes.csv")))
        except EvalError as e:
            raise SystemExit(f"against_reference: --run {spec}: {e}") from None
    return runs


def pairs(rows: list[dict], refs: dict[str, float]) -> list[tuple[str, float, float]]:
    """(scenario, reference s, flown strict entry s or inf) for the rows with a reference."""
    out = []
    for r in rows:
        name = Path(r["scenario"]).name
        if name not in refs:
            continue
        t = r.get("strict_time_to_capture_s")
        ok = r.get("strict_success") == 1 and t is not None and math.isfinite(t)
        out.append((name, refs[name], float(t) if ok else math.inf))
    return out


def figure(path: Path, runs: list[tuple[str, list[dict]]], refs: dict[str, float]) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ffm.fileio import atomic_write_via
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    lo, hi = 0.0, 10.0
    ax.plot([lo, hi], [lo, hi], "k-", lw=1, label="the reference (y = x)")
    ax.plot([lo, hi], [lo, 1.2 * hi], "k--", lw=1, label="issue 15's bar (y = 1.2 x)")
    lines = []
    for (name, rows), marker in zip(runs, "os^vDP"):
        pr = pairs(rows, refs)
        ratios = np.array([t / ref for _, ref, t in pr]) if pr else np.array([])
        strict = int(np.isfinite(ratios).sum())
        med = float(np.median(ratios)) if ratios.size else math.nan
        label = f"{name}: strict {strict} of {len(pr)}, median ratio {med:.2f}" if math.isfinite(med) else \
            f"{name}: strict {strict} of {len(pr)}, median ratio n/a"
        lines.append(label)
        x = np.array([ref for _, ref, _ in pr])
        y = np.array([min(t, hi - 0.1) for _, _, t in pr])
        miss = ~np.isfinite(ratios)
        ax.scatter(x[~miss], y[~miss], marker=marker, label=label, alpha=0.8)
        if miss.any():
            ax.scatter(x[miss], y[miss], marker="x", color="red")
    ax.set_xlim(2.0, 7.0)
    ax.set_ylim(2.0, hi)
    ax.set_xlabel("time-optimal reference: strict entry (s)")
    ax.set_ylabel("flown through the C loop: strict entry (s); x at the top: no strict success")
    ax.set_title("Strict entry against the time-optimal reference (benchmark)")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    atomic_write_via(path, lambda tmp: fig.savefig(tmp, dpi=110, bbox_inches="tight"), suffix=".png")
    plt.close(fig)
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ffm.training.against_reference", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", action="append", required=True, metavar="NAME=DIR", help="an eval-set folder (repeat)")
    ap.add_argument("--reference", type=Path, default=REPO / "docs" / "data" / "time_optimal.csv")
    ap.add_argument("--out", type=Path, required=True, help="the PNG")
    a = ap.parse_args(argv)
    from ffm.training.eval_set import EvalError, load_reference
    try:
        refs = load_reference(a.reference)
    except EvalError as e:
        print(f"against_reference: {e}", file=sys.stderr)
        return 2
    for line in figure(a.out, load_runs(a.run), refs):
        print(line)
    print(f"figure: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
