"""The figure of learnability.py's rows (session 20): a torque student's RMS error on held-out scenarios against the
number of plans it was fitted on, log-log, with the precision session 19 measured a student needs. Not product code.

    python docs/data/plans/student-interface/learnability_plot.py learnability-raw.txt [learnability-smooth.txt ...] \\
        --out docs/img/plan-student-learnability.png
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def rows(path: Path) -> list[dict]:
    out = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if line.strip():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError as e:
                raise SystemExit(f"error: {path}:{n}: not a JSON row: {e}") from None
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("files", nargs="+", type=Path, help="learnability.py outputs (one JSON row per fit)")
    ap.add_argument("--label", action="append", default=None, help="a legend label per file (default: its name)")
    ap.add_argument("--out", type=Path, required=True, help="the PNG")
    a = ap.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker  # noqa: F401  (the formatters)
    from ffm.fileio import atomic_write_via
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for i, f in enumerate(a.files):
        r = sorted(rows(f), key=lambda x: x["fitted_plans"])
        if not r:
            raise SystemExit(f"error: {f}: no rows")
        name = a.label[i] if a.label and i < len(a.label) else f.stem
        n = [x["fitted_plans"] for x in r]
        ax.plot(n, [x["rms_heldout"] for x in r], "o-", label=f"{name}: held-out scenarios")
        ax.plot(n, [x["rms_fitted"] for x in r], "x:", color=ax.lines[-1].get_color(), label=f"{name}: fitted plans")
        ax.axhline(r[0]["heldout_label_rms"], color=ax.lines[-1].get_color(), lw=0.8, ls="--",
                   label=f"{name}: predicting zero")
    ax.axhline(0.03, color="k", lw=1.0, label="what a student needs: 3 % white (1 % bias)")
    ax.axhline(0.01, color="k", lw=1.0, ls=":")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ns = [x["fitted_plans"] for f in a.files for x in rows(f)]
    ticks = [t for t in (10, 25, 50, 100, 200, 500, 1000, 2000, 5000) if min(ns) <= t <= 1.1 * max(ns)]
    ax.set_xticks(ticks)
    ax.set_xticklabels([str(t) for t in ticks])
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("plans fitted (training draws)")
    ax.set_ylabel("RMS error of the normalized torque")
    ax.set_title("A torque student of plans, on scenarios it has not seen")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    atomic_write_via(a.out, lambda tmp: fig.savefig(tmp, dpi=110, format="png"), suffix=".png")
    print(f"learnability_plot: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
