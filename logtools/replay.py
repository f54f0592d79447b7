"""One self-contained HTML replay of a flight: the arm, base, obstacle and target in 3D (three.js, orbit
camera), a time slider with play/pause and speed, the end-effector trail, and d, theta and the torques under
it with a cursor on the slider; safe-mode intervals shaded and the capture moment marked.

The page is logtools/replay/template.html with the viewer bundle (logtools/replay/src/replay.js and three.js,
pinned in logtools/replay/package-lock.json, bundled by `make replay-js` into $(BUILD)/replay/replay.js; found
through $FFM_REPLAY_JS, else build/replay/replay.js) and the flight's data inlined: it opens offline and fetches
nothing. The link poses of every shown frame come from the URDF (robot.py): the page holds no robot model.
Display only is decimated: at most MAX_FRAMES frames of the 3D (a stride over the states) and MAX_POINTS points
per curve (the min and max of each bucket, so no peak is lost); the log and its exports are untouched.
"""
from __future__ import annotations

import html
import json
import math
import os
import re
from pathlib import Path

import numpy as np

from ffm import REPO
from ffm.fileio import atomic_write_text
from ffm.logtools import flightlog, robot

HERE = Path(__file__).resolve().parent / "replay"
TEMPLATE = HERE / "template.html"
MAX_FRAMES = 4000
MAX_POINTS = 3000


class ReplayError(flightlog.LogError):
    """The replay cannot be written (no states, no viewer bundle)."""


def bundle_path() -> Path:
    return Path(os.environ.get("FFM_REPLAY_JS") or REPO / "build" / "replay" / "replay.js")


def _r(a, k=5):
    """Rounded list; a non-finite value becomes None (JSON null)."""
    a = np.round(np.asarray(a, float), k).ravel()
    return [None if not math.isfinite(x) else float(x) for x in a]


def minmax_decimate(t, y, n=MAX_POINTS):
    """At most ~n points of (t, y) for drawing: each bucket keeps its first, min and max samples, in order."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    if t.size <= n:
        return np.arange(t.size)
    edges = np.linspace(0, t.size, n // 3 + 1).astype(int)
    keep = []
    for a, b in zip(edges[:-1], edges[1:]):
        if b <= a:
            continue
        seg = y[a:b]
        fin = np.isfinite(seg)
        idx = {a}
        if fin.any():
            idx |= {a + int(np.nanargmin(np.where(fin, seg, np.nan))), a + int(np.nanargmax(np.where(fin, seg, np.nan)))}
        keep.extend(sorted(idx))
    keep.append(t.size - 1)
    return np.unique(np.array(keep))


def data(log: flightlog.FlightLog, episode: int | None = None, label: str | None = None,
         max_frames: int = MAX_FRAMES) -> dict:
    from ffm.logtools import plot
    f = plot.load(log, label, episode)          # the series the figures show (LogError: no states)
    rob = robot.load()
    n = len(f.states)
    stride = max(1, math.ceil(n / max_frames))
    idx = list(range(0, n, stride))
    if idx[-1] != n - 1:
        idx.append(n - 1)
    pose, ee, tgt, obs = [], [], [], []
    for i in idx:
        s = f.states[i]
        fr = robot.forward(rob, s.base_pos, s.base_quat, s.joint_pos)
        for name in rob.frames:
            p, R = fr[name]
            pose.extend(list(p) + list(robot.matrix_quat(R)))
        ee.extend(s.ee_pos)
        tgt.extend(list(s.target_pos) + list(s.target_quat))
        obs.extend(s.obstacle_pos)
    keep = minmax_decimate(f.t, f.d)
    keep = np.union1d(keep, minmax_decimate(f.t, f.theta))
    finite_cmd = np.isfinite(f.t_cmd)
    tc, tq = f.t_cmd[finite_cmd], f.torque[finite_cmd]
    order = np.argsort(tc, kind="stable")
    tc, tq = tc[order], tq[order]
    kc = np.unique(np.concatenate([minmax_decimate(tc, tq[:, k]) for k in range(6)])) if tc.size else np.zeros(0, int)
    m = f.metrics
    tcap = m.get("time_to_capture_s")
    d0 = m.get("capture_d0_m") or plot.D0_M
    th0 = m.get("capture_theta0_deg") or plot.THETA0_DEG
    try:
        from ffm import sim
        sc = sim.default_scenario()
        r_t, r_o = float(sc.target_radius), float(sc.obstacle_radius)
    except Exception:  # noqa: BLE001 - only the sphere sizes come from the simulator
        r_t = r_o = plot.SPHERE_R_M
    from ffm.logtools import summary
    ok, why = summary.success(m)
    result = ("SUCCESS" if ok else "FAILURE") + (f": {why}" if why else "")
    facts = (f"episode {m.get('episode', '?')}, {n} states, sim {f.t[-1] - f.t[0]:.2f} s, min d {f.d.min():.3f} m, "
             f"min theta {np.nanmin(f.theta):.2f} deg"
             + (f", captured at {tcap:.2f} s" if tcap is not None else ", no capture")
             + (f", {len(f.safe)} safe-mode intervals" if f.safe else "") + (f"; {result}" if result else ""))
    caps = [{"link": c.link, "length": c.length, "radius": c.radius, "center": _r(c.center),
             "quat": _r(robot.matrix_quat(c.rot))} for c in rob.capsules]
    return {
        "meta": {"title": f"ffm replay: {f.label}", "facts": facts, "d0": float(d0), "theta0": float(th0),
                 "target_radius": r_t, "obstacle_radius": r_o, "capture_t": None if tcap is None else float(tcap),
                 "safe": [[float(a), float(b)] for a, b in f.safe], "stride": stride, "states": n},
        "robot": {"frames": rob.frames, "tool": rob.frames[-1], "base_box": _r(rob.base_box), "capsules": caps},
        "frames": {"t": _r(f.t[idx], 4), "pose": _r(pose), "ee": _r(ee), "target": _r(tgt), "obstacle": _r(obs)},
        "curves": {"t": _r(f.t[keep], 4), "d": _r(f.d[keep]), "theta": _r(f.theta[keep], 4),
                   "t_cmd": _r(tc[kc], 4), "torque": [_r(tq[kc, k], 4) for k in range(6)]},
    }


def script_safe_json(obj) -> str:
    """JSON that cannot end its <script> element or open a comment: <, > and & escaped as JSON escapes."""
    s = json.dumps(obj, separators=(",", ":"), allow_nan=False)
    return (s.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
            .replace("\u2028", "\\u2028").replace("\u2029", "\\u2029"))


def render(d: dict, bundle: str) -> str:
    if re.search(r"</script", bundle, re.I):
        bundle = re.sub(r"</(script)", r"<\\/\1", bundle, flags=re.I)
    parts = {"TITLE": html.escape(d["meta"]["title"]), "DATA": script_safe_json(d), "SCRIPT": bundle}
    return re.sub(r"@@(TITLE|DATA|SCRIPT)@@", lambda mm: parts[mm.group(1)], TEMPLATE.read_text(encoding="utf-8"))


def write(log: flightlog.FlightLog, out, episode: int | None = None, label: str | None = None,
          max_frames: int = MAX_FRAMES) -> Path:
    js = bundle_path()
    if not js.is_file():
        raise ReplayError(f"{js}: the replay viewer is not built (run `make replay-js`, or set FFM_REPLAY_JS)")
    page = render(data(log, episode, label, max_frames), js.read_text(encoding="utf-8"))
    return atomic_write_text(out, page)
