"""CSV and NPZ per channel: decoded fields as columns (arrays expanded to name_0..name_k), t_s in seconds
from the episode start (logger clock), log_timestamp_us the logger's receive time. FFM_COMMAND also has
t_sim_s, the sim_time of the state it answers. Files are written through ffm.fileio: whole or not at all;
a target that is not a regular file is refused."""
from __future__ import annotations

import csv
import io
import sys
from pathlib import Path

import numpy as np

from ffm.fileio import atomic_write_text, atomic_write_via, ensure_dir
from ffm.logtools import flightlog


def _fmt(v):
    if isinstance(v, (float, np.floating)):
        return repr(float(v))        # shortest round-trip text: the CSV carries the doubles exactly
    return str(v)


def write_csv(path: Path, cols: dict):
    buf = io.StringIO(newline="")
    names = list(cols)
    n = len(cols[names[0]]) if names else 0
    w = csv.writer(buf)
    w.writerow(names)
    arrays = [cols[k] for k in names]
    for i in range(n):
        w.writerow([_fmt(a[i]) for a in arrays])
    atomic_write_text(path, buf.getvalue())


def write_npz(path: Path, cols: dict):
    atomic_write_via(path, lambda tmp: np.savez_compressed(tmp, **cols), suffix=".npz")


def export(log: flightlog.FlightLog, out_dir, episode=None, formats=("csv", "npz"), progress=None,
           channels=None) -> list[Path]:
    """Write <out_dir>/<CHANNEL>.csv and .npz for every flight channel with messages. Returns the paths."""
    out_dir = ensure_dir(out_dir)
    ep = flightlog.select_episode(log, episode) if episode is not None else None
    t0 = flightlog.t0_us(log, ep if ep is not None else flightlog.select_episode(log))
    written = []
    for ch in channels or flightlog.CHANNELS:
        cols = flightlog.table(log, ch, ep, t0)
        n = len(cols["t_s"])
        if n == 0:
            continue
        for fmt in formats:
            p = out_dir / f"{ch}.{fmt}"
            (write_csv if fmt == "csv" else write_npz)(p, cols)
            written.append(p)
            if progress:
                progress(f"{p} ({n} rows, {len(cols)} columns)")
    return written


def progress_printer(enabled: bool):
    if not enabled:
        return None, None

    def reading(done, total):
        print(f"\rreading {done / 1e6:.1f} / {total / 1e6:.1f} MB ({100 * done / max(total, 1):.0f} %)",
              end="\n" if done >= total else "", file=sys.stderr, flush=True)

    def wrote(msg):
        print(f"wrote {msg}", file=sys.stderr, flush=True)
    return reading, wrote
