"""PNG figures of a flight log, like the paper's (Al Ali and Zhu 2024, section 5), and of two flights
against each other. Matplotlib with the Agg backend (no display needed).

    pose_error.png   d and theta against time with the capture thresholds d0, theta0 (paper Fig. 6A/8A/11A)
    torques.png      commanded joint torques, effort limits, safe-mode intervals shaded (Fig. 6B/8B/11B)
    joint_speed.png  sum(qdot^2) along the path (Fig. 9)
    base_drift.png   base attitude change and position drift from the episode start (free floating)
    runtime.png      runtime compute time and tick period (command to command), cycle slips
    snapshots.png    3D snapshots of the arm along its path with the target and the obstacle (Fig. 5)
    compare.png, compare_torques.png   the same curves of two flights on one figure

d and theta are computed from the logged states: EE against the target as the simulator published it. With
noise on, that target is the measured one (noisy); the metrics of the END event use the truth."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

from ffm.fileio import atomic_write_via, ensure_dir  # noqa: E402
from ffm.logtools import flightlog, summary  # noqa: E402

D0_M, THETA0_DEG = 0.2, 30.0              # capture region (paper; ffsim's default config)
EFFORT_LIMITS = np.array([6, 6, 6, 3, 3, 3], dtype=float)
BASE_EDGE_M = 0.75
SPHERE_R_M = 0.1
DPI = 90
COLORS = ["tab:blue", "tab:orange"]
JOINT_COLORS = plt.get_cmap("tab10").colors

try:  # the capture thresholds from the simulator's own defaults, where the binding is importable
    from ffm import sim as _ffsim
    _cfg = _ffsim.default_config()
    D0_M, THETA0_DEG = float(_cfg.capture_d0), float(_cfg.capture_theta0_deg)
except Exception:  # noqa: BLE001 - the figures do not need the simulator, only the snapshots do
    _ffsim = None


# --- quaternions (w, x, y, z) ---------------------------------------------------------------------------

def qmul(a, b):
    aw, ax, ay, az = np.moveaxis(np.asarray(a, float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, float), -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], -1)


def qconj(q):
    q = np.asarray(q, float)
    return q * np.array([1, -1, -1, -1])


def qangle_deg(a, b):
    """Angle of the rotation between unit quaternions a and b, degrees (as summary.quat_angle_deg)."""
    dot = np.abs(np.sum(np.asarray(a, float) * np.asarray(b, float), -1))
    return np.degrees(2 * np.arccos(np.clip(dot, 0.0, 1.0)))


def rotvec_deg(q):
    """Rotation vector (axis * angle) of unit quaternions, degrees, shortest rotation."""
    q = np.asarray(q, float)
    q = np.where(q[..., :1] < 0, -q, q)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    ang = 2 * np.arctan2(s, q[..., :1])
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(s > 1e-12, q[..., 1:] / s * ang, 2 * q[..., 1:])
    return np.degrees(v)


def qmat(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


# --- the series the figures show -------------------------------------------------------------------------

@dataclass
class Flight:
    label: str
    t: np.ndarray              # sim time of the states, s
    d: np.ndarray              # m
    theta: np.ndarray          # deg
    qd2: np.ndarray            # sum(qdot^2), rad^2/s^2
    att: np.ndarray            # (N, 3) base rotation vector from the start, deg
    att_angle: np.ndarray      # deg
    drift: np.ndarray          # (N, 3) base position minus the start, m
    states: list
    t_cmd: np.ndarray          # sim time of the state each command answers, s
    torque: np.ndarray         # (M, 6) Nm
    cmd_mode: np.ndarray
    t_cmd_wall: np.ndarray     # s from the episode start, logger clock
    cmd_interval_ms: np.ndarray
    t_health: np.ndarray       # s, logger clock
    compute_max_us: np.ndarray
    compute_p99_us: np.ndarray
    tick_last_us: np.ndarray
    slips: np.ndarray
    safe: list                 # (start, end) sim time intervals of safe mode
    metrics: dict
    noise: bool


def load(log: flightlog.FlightLog, label: str | None = None, episode: int | None = None) -> Flight:
    ep = flightlog.select_episode(log, episode)
    t0 = flightlog.t0_us(log, ep)
    st = flightlog.episode_records(log, "FFM_STATE", ep)
    if not st:
        raise flightlog.LogError(f"{log.path}: no robot states in the log to plot")
    t = flightlog.array(st, "sim_time")
    ee, tg = flightlog.array(st, "ee_pos"), flightlog.array(st, "target_pos")
    eq, tq = flightlog.array(st, "ee_quat"), flightlog.array(st, "target_quat")
    bq, bp = flightlog.array(st, "base_quat"), flightlog.array(st, "base_pos")
    rel = qmul(qconj(bq[0]), bq)
    cmd = flightlog.table(log, "FFM_COMMAND", ep, t0)
    torque = np.stack([cmd[f"torque_{k}"] for k in range(6)], 1) if cmd["t_s"].size else np.zeros((0, 6))
    utime = cmd["utime"].astype(np.int64) if cmd["t_s"].size else np.zeros(0, np.int64)
    hl = flightlog.table(log, "FFM_HEALTH", None, t0)
    m = summary.metrics(log, episode)
    # safe-mode intervals on the sim time axis, from the commands' mode (one per answered state)
    safe, start = [], None
    order = np.argsort(cmd["t_sim_s"]) if cmd["t_s"].size else []
    ts_sorted = cmd["t_sim_s"][order] if len(order) else np.zeros(0)
    mode_sorted = cmd["mode"][order] if len(order) else np.zeros(0)
    for tt, md in zip(ts_sorted, mode_sorted):
        if not np.isfinite(tt):
            continue
        if md == flightlog.joint_command_t.MODE_SAFE and start is None:
            start = tt
        elif md != flightlog.joint_command_t.MODE_SAFE and start is not None:
            safe.append((start, tt))
            start = None
    if start is not None:
        safe.append((start, float(t[-1]) + 0.025))
    return Flight(
        label=label or log.path.parent.name or log.path.name,
        t=t, d=np.linalg.norm(tg - ee, axis=1), theta=qangle_deg(tq, eq),
        qd2=np.sum(flightlog.array(st, "joint_vel") ** 2, axis=1),
        att=rotvec_deg(rel), att_angle=qangle_deg(bq[0], bq), drift=bp - bp[0], states=[r.msg for r in st],
        t_cmd=cmd["t_sim_s"], torque=torque, cmd_mode=cmd["mode"] if cmd["t_s"].size else np.zeros(0),
        t_cmd_wall=cmd["t_s"][1:], cmd_interval_ms=np.diff(utime) / 1e3,
        t_health=hl["t_s"], compute_max_us=hl["compute_time_max_us"], compute_p99_us=hl["compute_time_p99_us"],
        tick_last_us=hl["tick_period_last_us"], slips=hl["cycle_slips"], safe=safe, metrics=m,
        noise=bool(m.get("noise", False)))


# --- figures ---------------------------------------------------------------------------------------------

def _save(fig, path: Path) -> Path:
    """Through ffm.fileio: whole or not at all; a target that is not a regular file is refused."""
    def write(tmp):
        fig.savefig(tmp, dpi=DPI, format="png")
        try:   # 256-colour palette: a third of the bytes, no visible change for line plots
            from PIL import Image
            with Image.open(tmp) as im:
                pal = im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT,
                                                 dither=Image.Dither.NONE)
            pal.save(tmp, format="PNG", optimize=True)
        except OSError:
            raise
        except Exception:  # noqa: BLE001 - Pillow missing or old: keep matplotlib's own PNG
            pass
    try:
        atomic_write_via(path, write, suffix=".png")
    finally:
        plt.close(fig)
    return path


def _save_panels(fig, axes, title: str, path: Path) -> Path:
    """Side-by-side panels: each gridded, with its legend and a small title; the figure titled and saved."""
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.title.set_fontsize(10)
    fig.suptitle(title, fontsize=11)
    return _save(fig, path)


def _shade_safe(ax, safe, label=True):
    for i, (a, b) in enumerate(safe):
        ax.axvspan(a, b, color="0.85", zorder=0, label="runtime safe mode" if (label and i == 0) else None)


def _pose_axes(axd, axt, f: Flight, color=None, style="-", thresholds=True, name=None):
    lab = name or ("measured target" if f.noise else None)
    axd.plot(f.t, f.d, style, color=color or "tab:blue", lw=1.4, label=lab)
    axt.plot(f.t, f.theta, style, color=color or "tab:blue", lw=1.4, label=lab)
    if thresholds:
        axd.axhline(D0_M, color="tab:red", ls="--", lw=1, label=f"capture threshold d0 = {D0_M:g} m")
        axt.axhline(THETA0_DEG, color="tab:red", ls="--", lw=1, label=f"capture threshold theta0 = {THETA0_DEG:g} deg")
    axd.set(xlabel="time (s)", ylabel="distance error d (m)", ylim=(0, None))
    axt.set(xlabel="time (s)", ylabel="orientation error theta (deg)", ylim=(0, None))


def _tcap_line(ax, f: Flight, color="tab:green"):
    tc = f.metrics.get("time_to_capture_s")
    if tc is not None:
        ax.axvline(tc, color=color, ls=":", lw=1.2, label=f"capture at {tc:.2f} s")


def fig_pose_error(f: Flight, path: Path) -> Path:
    fig, (axd, axt) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    _pose_axes(axd, axt, f)
    for ax in (axd, axt):
        _tcap_line(ax, f)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    m = f.metrics
    axd.set_title(f"EE-target distance: min {m.get('min_distance_m', float('nan')):.3f} m (truth)", fontsize=10)
    axt.set_title(f"EE-target orientation: min {m.get('min_orientation_error_deg', float('nan')):.2f} deg (truth)",
                  fontsize=10)
    fig.suptitle(f"Pose error, {f.label}" + (" (noisy measurements)" if f.noise else ""), fontsize=11)
    return _save(fig, path)


def _torque_axes(axes, f: Flight, color=None, name=None, limits=True):
    for j, ax in enumerate(axes.flat):
        if f.torque.shape[0]:
            ax.step(f.t_cmd, f.torque[:, j], where="post", color=color or JOINT_COLORS[j], lw=1.1, label=name)
        if limits:
            for s in (1, -1):
                ax.axhline(s * EFFORT_LIMITS[j], color="0.4", ls="--", lw=0.8,
                           label=f"limit +-{EFFORT_LIMITS[j]:g} Nm" if s == 1 else None)
        ax.set(title=f"joint {j + 1}", xlabel="time (s)", ylabel="torque (Nm)",
               ylim=(-1.15 * EFFORT_LIMITS[j], 1.15 * EFFORT_LIMITS[j]))
        ax.grid(alpha=0.3)


def fig_torques(f: Flight, path: Path) -> Path:
    fig, axes = plt.subplots(2, 3, figsize=(11, 5.5), constrained_layout=True, sharex=True)
    for ax in axes.flat:
        _shade_safe(ax, f.safe)
    _torque_axes(axes, f)
    axes.flat[0].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"Commanded joint torques (agent actions), {f.label}"
                 + (f"; safe mode (zero torque) shaded" if f.safe else ""), fontsize=11)
    return _save(fig, path)


def fig_joint_speed(f: Flight, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 3.6), constrained_layout=True)
    ax.plot(f.t, f.qd2, color="tab:purple", lw=1.4)
    k = int(np.argmax(f.qd2))
    ax.plot(f.t[k], f.qd2[k], "o", color="tab:red", label=f"peak {f.qd2[k]:.1f} rad^2/s^2 at {f.t[k]:.2f} s")
    ax.set(xlabel="time (s)", ylabel="sum(qdot^2) (rad^2/s^2)", ylim=(0, None),
           title=f"Square sum of the joint speeds, {f.label}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def fig_base_drift(f: Flight, path: Path) -> Path:
    fig, (aa, ap) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    for k, ax_name in enumerate("xyz"):
        aa.plot(f.t, f.att[:, k], lw=1.1, label=f"about {ax_name}")
        ap.plot(f.t, 1e3 * f.drift[:, k], lw=1.1, label=ax_name)
    aa.plot(f.t, f.att_angle, "k", lw=1.4, label="total angle")
    ap.plot(f.t, 1e3 * np.linalg.norm(f.drift, axis=1), "k", lw=1.4, label="|drift|")
    aa.set(xlabel="time (s)", ylabel="base attitude change (deg)",
           title="Base attitude from the start (rotation vector, inertial)")
    ap.set(xlabel="time (s)", ylabel="base position drift (mm)", title="Base position from the start (inertial)")
    return _save_panels(fig, (aa, ap), f"Free-floating base, {f.label}", path)


def fig_runtime(f: Flight, path: Path) -> Path:
    fig, (ac, at) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    ac.plot(f.t_health, f.compute_max_us, "o-", ms=3, lw=1.2, label="max since start")
    ac.plot(f.t_health, f.compute_p99_us, "s-", ms=3, lw=1.2, label="p99 since start (histogram)")
    ac.set(xlabel="time from the episode start (s, wall clock)", ylabel="compute time per tick (us)",
           title="Runtime compute time (health telemetry)", ylim=(0, None))
    if f.cmd_interval_ms.size:
        at.plot(f.t_cmd_wall, f.cmd_interval_ms, ".", ms=2.5, color="tab:blue", label="command to command")
    at.plot(f.t_health, f.tick_last_us / 1e3, "s", ms=4, color="tab:orange", label="last tick period (health)")
    at.axhline(25.0, color="tab:red", ls="--", lw=1, label="nominal 25 ms (40 Hz real time)")
    slips = int(f.slips[-1]) if f.slips.size else 0
    at.set(xlabel="time from the episode start (s, wall clock)", ylabel="tick period (ms)",
           title=f"Tick period; cycle slips: {slips}")
    return _save_panels(fig, (ac, at), f"Flight runtime, {f.label}", path)


# --- 3D snapshots ----------------------------------------------------------------------------------------

def arm_segments(states, sim=None):
    """Per state: list of (p0, p1, radius) of links 1..6 in the inertial frame, from ffsim's capsules."""
    if _ffsim is None:
        raise RuntimeError("the ffm.sim binding is not importable (run make; it needs build/lib/libffsim.so): no 3D snapshots")
    own = sim is None
    sim = sim or _ffsim.Simulator(max_substep=1e-3)
    out = []
    try:
        for s in states:
            q = (np.asarray(s.joint_pos, float) + np.pi) % (2 * np.pi) - np.pi   # the reset wants +-2 pi
            sim.reset(_ffsim.default_scenario(initial_joint_pos=q))
            R, p = qmat(s.base_quat), np.asarray(s.base_pos, float)
            segs = []
            for i in range(1, 7):
                c = sim.capsule(i)
                segs.append((R @ np.array(c.p0) + p, R @ np.array(c.p1) + p, c.radius))
            out.append(segs)
    finally:
        if own:
            sim.close()
    return out


def _cube_edges(center, R, edge):
    h = edge / 2
    corners = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])
    pts = corners @ R.T + center
    edges = [(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1]
    return [(pts[i], pts[j]) for i, j in edges]


def _sphere(ax, c, r, color, n=12, alpha=0.35, lw=0.6):
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n // 2 + 1))
    ax.plot_wireframe(c[0] + r * np.cos(u) * np.sin(v), c[1] + r * np.sin(u) * np.sin(v), c[2] + r * np.cos(v),
                      color=color, lw=lw, alpha=alpha)


def _draw_scene(ax, s, segs, ee_path, color="tab:blue", ghost=False):
    a = 0.35 if ghost else 1.0
    for p0, p1, r in segs:
        ax.plot(*zip(p0, p1), color=color, lw=max(2.0, 60 * r), alpha=a, solid_capstyle="round")
    for p0, p1 in _cube_edges(np.asarray(s.base_pos), qmat(s.base_quat), BASE_EDGE_M):
        ax.plot(*zip(p0, p1), color="0.3", lw=1.0, alpha=a)
    if ee_path is not None and len(ee_path) > 1:
        ax.plot(*ee_path.T, color="tab:green", lw=1.0, label="EE path")


def fig_snapshots(f: Flight, path: Path, n: int = 6) -> Path:
    idx = np.unique(np.linspace(0, len(f.states) - 1, n).round().astype(int))
    states = [f.states[i] for i in idx]
    segs = arm_segments(states)
    ee = np.array([s.ee_pos for s in f.states])
    tg, ob = np.array(f.states[-1].target_pos), np.array(f.states[-1].obstacle_pos)
    pts = np.concatenate([np.array([p for sg in segs for p0, p1, _ in sg for p in (p0, p1)]), ee, [tg, ob],
                          np.array([[s.base_pos[0] + sx * 0.4, s.base_pos[1] + sx * 0.4, s.base_pos[2] - 0.4]
                                    for s in states for sx in (-1, 1)])])
    lo, hi = pts.min(0) - 0.15, pts.max(0) + 0.15
    cols = 3
    rows = int(np.ceil(len(idx) / cols))
    fig = plt.figure(figsize=(3.4 * cols, 4.1 * rows))
    for k, (i, s, sg) in enumerate(zip(idx, states, segs)):
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        _draw_scene(ax, s, sg, ee[: i + 1])
        _sphere(ax, tg, SPHERE_R_M, "tab:red", alpha=0.7)
        _sphere(ax, tg, D0_M, "tab:red", n=10, alpha=0.15, lw=0.5)
        _sphere(ax, ob, SPHERE_R_M, "k", alpha=0.7)
        ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]))
        ax.set_box_aspect(hi - lo, zoom=1.15)
        for axis, name in ((ax.xaxis, "x"), (ax.yaxis, "y"), (ax.zaxis, "z")):
            axis.pane.fill = False
            axis.pane.set_edgecolor("0.8")
            axis._axinfo["grid"]["color"] = (0.9, 0.9, 0.9, 1)
            axis.set_major_locator(matplotlib.ticker.MultipleLocator(0.5))
        ax.set_xlabel("x (m)", fontsize=7, labelpad=-8)
        ax.set_ylabel("y (m)", fontsize=7, labelpad=-8)
        ax.set_zlabel("z (m)", fontsize=7, labelpad=-8)
        ax.tick_params(labelsize=6, pad=-3)
        ax.view_init(elev=15, azim=-72)
        d = np.linalg.norm(np.subtract(s.target_pos, s.ee_pos))
        ax.set_title(f"t = {s.sim_time:.2f} s, d = {d:.2f} m", fontsize=9, y=0.97)
    fig.suptitle(f"Arm along its path, {f.label}\nbase (0.75 m cube), links (blue), EE path (green), target (red; "
                 f"faint: capture region d0 = {D0_M:g} m), obstacle (black)", fontsize=9)
    fig.subplots_adjust(left=0.0, right=0.98, bottom=0.045, top=0.9, wspace=0.0, hspace=0.12)
    return _save(fig, path)


FIGURES = {"pose_error": fig_pose_error, "torques": fig_torques, "joint_speed": fig_joint_speed,
           "base_drift": fig_base_drift, "runtime": fig_runtime, "snapshots": fig_snapshots}


def plot_all(f: Flight, out_dir, only=None, warn=print) -> list[Path]:
    out_dir = ensure_dir(out_dir)
    written = []
    for name, fn in FIGURES.items():
        if only and name not in only:
            continue
        try:
            written.append(fn(f, out_dir / f"{name}.png"))
        except RuntimeError as e:     # the snapshots without the simulator binding
            warn(f"{name}: skipped: {e}")
    return written


# --- two flights -----------------------------------------------------------------------------------------

def compare(a: Flight, b: Flight, out_dir) -> list[Path]:
    out_dir = ensure_dir(out_dir)
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), constrained_layout=True)
    (axd, axt, axq), (axa, axp, axr) = axes
    for k, (f, style) in enumerate(((a, "-"), (b, "--"))):
        c = COLORS[k]
        _pose_axes(axd, axt, f, color=c, style=style, thresholds=(k == 0), name=f.label)
        axq.plot(f.t, f.qd2, style, color=c, lw=1.3, label=f"{f.label}: peak {f.qd2.max():.1f}")
        axa.plot(f.t, f.att_angle, style, color=c, lw=1.3, label=f.label)
        axp.plot(f.t, 1e3 * np.linalg.norm(f.drift, axis=1), style, color=c, lw=1.3, label=f.label)
        axr.plot(f.t_health, f.compute_p99_us, style, marker="o", ms=3, color=c, lw=1.2, label=f"{f.label}: p99")
        axr.plot(f.t_health, f.compute_max_us, ":", marker="^", ms=3, color=c, lw=1.0, label=f"{f.label}: max")
    axq.set(xlabel="time (s)", ylabel="sum(qdot^2) (rad^2/s^2)", title="Square sum of the joint speeds", ylim=(0, None))
    axa.set(xlabel="time (s)", ylabel="base attitude change (deg)", title="Base attitude from the start")
    axp.set(xlabel="time (s)", ylabel="base position drift (mm)", title="Base position drift")
    axr.set(xlabel="time from the episode start (s, wall clock)", ylabel="compute time per tick (us)",
            title="Runtime compute time", ylim=(0, None))
    axd.set_title("EE-target distance")
    axt.set_title("EE-target orientation")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.title.set_fontsize(10)
    ma, mb = a.metrics, b.metrics

    def line(f, m):
        tc = m.get("time_to_capture_s")
        return (f"{f.label}: min d {m.get('min_distance_m', float('nan')):.3f} m, "
                f"min theta {m.get('min_orientation_error_deg', float('nan')):.2f} deg, "
                f"capture {'never' if tc is None else f'{tc:.2f} s'}")
    fig.suptitle(f"{line(a, ma)}   |   {line(b, mb)}", fontsize=10)
    out = [_save(fig, out_dir / "compare.png")]
    fig, axes = plt.subplots(2, 3, figsize=(11, 5.5), constrained_layout=True, sharex=True)
    _torque_axes(axes, a, color=COLORS[0], name=a.label)
    _torque_axes(axes, b, color=COLORS[1], name=b.label, limits=False)
    axes.flat[0].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"Commanded joint torques: {a.label} against {b.label}", fontsize=11)
    out.append(_save(fig, out_dir / "compare_torques.png"))
    return out
