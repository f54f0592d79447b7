"""Figures: the training curve (paper Fig. 4) and an evaluation episode (paper Fig. 6)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ffm.fileio import atomic_write_via  # noqa: E402


def _save(fig, path):
    """Through ffm.fileio: a reader (or a crash, or a full disk) never sees half a PNG; WriteError names it."""
    try:
        atomic_write_via(Path(path), lambda tmp: fig.savefig(tmp, dpi=110, format="png"), suffix=".png")
    finally:
        plt.close(fig)


def moving_average(x, window):
    x = np.asarray(x, float)
    if len(x) == 0:
        return x
    c = np.cumsum(np.insert(x, 0, 0.0))
    out = np.empty(len(x))
    for i in range(len(x)):
        lo = max(0, i + 1 - window)
        out[i] = (c[i + 1] - c[lo]) / (i + 1 - lo)
    return out


def training_curve(rows: list[dict], path, d0=0.2, window=50, eval_rows: list[dict] | None = None, title=""):
    """Episode return (blue) and its moving average (red), as Fig. 4; below it min d per episode."""
    ep = np.array([int(r["episode"]) for r in rows])
    ret = np.array([float(r["return"]) for r in rows])
    mind = np.array([float(r["min_d"]) for r in rows])
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    ax1.plot(ep, ret, color="tab:blue", lw=0.6, label="episode return")
    ax1.plot(ep, moving_average(ret, window), color="tab:red", lw=1.5, label=f"moving average ({window})")
    if eval_rows:
        ax1.plot([int(r["episode"]) for r in eval_rows], [float(r["return"]) for r in eval_rows], "k.",
                 ms=4, label="greedy evaluation (flight substep)")
    ax1.set_ylabel("episode reward")
    ax1.legend(loc="lower right", fontsize=8)
    ax1.grid(alpha=0.3)
    ax1.set_title(title or "training")
    ax2.semilogy(ep, np.maximum(mind, 1e-3), color="tab:blue", lw=0.6, label="min d per episode")
    ax2.axhline(d0, color="tab:red", ls="--", lw=1, label=f"d0 = {d0} m")
    ax2.set_xlabel("episode")
    ax2.set_ylabel("min d (m)")
    ax2.legend(loc="upper right", fontsize=8)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    _save(fig, path)


def episode_figure(trace: dict, path, d0=0.2, theta0_deg=30.0, bounds=(6, 6, 6, 3, 3, 3), title=""):
    """Fig. 6: (A) d and theta vs time with the capture thresholds, (B) the six joint torques;
    plus sum(qdot^2) (Fig. 9) and the obstacle clearance."""
    t = np.asarray(trace["t"])
    fig, ax = plt.subplots(2, 3, figsize=(13, 6.5))
    ax[0, 0].plot(t, trace["d"], color="tab:blue", label="d")
    ax[0, 0].axhline(d0, color="tab:red", ls="--", label=f"d0 = {d0} m")
    ax[0, 0].set(xlabel="time (s)", ylabel="d (m)", title="(A) position error")
    ax[0, 1].plot(t, trace["theta_deg"], color="tab:blue", label="theta")
    ax[0, 1].axhline(theta0_deg, color="tab:red", ls="--", label=f"theta0 = {theta0_deg} deg")
    ax[0, 1].set(xlabel="time (s)", ylabel="theta (deg)", title="(A) orientation error")
    tq = np.asarray(trace["torque"])
    for j in range(tq.shape[1]):
        ax[1, 0 if j < 3 else 1].plot(t, tq[:, j], lw=0.9, label=f"u{j + 1}")
    for k, (lo, hi) in enumerate(((0, 3), (3, 6))):
        ax[1, k].set(xlabel="time (s)", ylabel="torque (Nm)", title=f"(B) joint torques {lo + 1}-{hi}",
                     ylim=(-bounds[lo] * 1.1, bounds[lo] * 1.1))
    ax[0, 2].plot(t, trace["qdot_sq"], color="tab:purple", label="sum qdot^2")
    ax[0, 2].set(xlabel="time (s)", ylabel="sum qdot^2 (rad^2/s^2)", title="joint speed (Fig. 9)")
    ax[1, 2].plot(t, trace["obstacle_clearance"], label="obstacle (geometric)")
    ax[1, 2].plot(t, trace["self_clearance"], label="self (geometric)")
    ax[1, 2].axhline(0, color="k", lw=0.8)
    ax[1, 2].set(xlabel="time (s)", ylabel="clearance (m)", title="clearances")
    for a in ax.ravel():
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)


def validation_curve(rows: list[dict], path, title=""):
    """Strict success and capture (% of the validation set) and collision episodes against env steps."""
    fig, ax = plt.subplots(figsize=(8, 4.2))
    x = [int(r["global_step"]) for r in rows]
    n = max(1, int(rows[0]["n"])) if rows else 1
    ax.plot(x, [100 * float(r["strict_success"]) for r in rows], "o-", label="strict success (0.05 m, 5 deg, held 1 s)")
    ax.plot(x, [100 * float(r["capture"]) for r in rows], "s--", label="capture (paper region, held)")
    ax.plot(x, [100 * int(r["collision_episodes"]) / n for r in rows], "x:", label="collision episodes")
    ax.set_xlabel("environment steps")
    ax.set_ylabel(f"% of the {n} validation scenarios")
    ax.set_ylim(-3, 103)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title or "greedy actor on the validation set")
    fig.tight_layout()
    _save(fig, path)
