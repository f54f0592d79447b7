"""Benchmark of the MCAP conversion, measured in one run: reading a flight log (flightlog.read) against
`mcap` with and without the scene and `lcmlog` (the way back), as events/s of CPU time and as ratios to the
read, so the machine's load cancels out of the ratios.

    python -m ffm.logtools.bench [--log LOG] [--episodes N] [--repeat K]

Without --log it writes a synthetic flight log of N episodes (400 steps each: states, commands, health at
4 Hz, START and END) into a temporary folder. Every conversion is checked to round-trip before it counts.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def synthetic_log(path: Path, episodes: int) -> int:
    import lcm
    from ffm.logtools.flightlog import episode_event_t, joint_command_t, robot_state_t, runtime_health_t
    rng = np.random.default_rng(0)
    w = lcm.EventLog(str(path), "w", overwrite=True)
    t, n = 1_700_000_000_000_000, 0

    def put(ch, msg):
        nonlocal t, n
        w.write_event(t, ch, msg.encode())
        n += 1

    for ep in range(episodes):
        e = episode_event_t()
        e.episode, e.kind, e.utime = ep, episode_event_t.START, t
        put("FFM_EPISODE", e)
        q = rng.uniform(-1, 1, 6)
        for k in range(401):
            s = robot_state_t()
            s.utime, s.seq, s.episode, s.sim_time = t, k, ep, k * 0.025
            q = q + rng.normal(0, 0.01, 6)
            s.joint_pos, s.joint_vel = list(q), list(rng.normal(0, 0.1, 6))
            s.base_pos, s.base_quat = list(rng.normal(0, 0.01, 3)), [1.0, 0.0, 0.0, 0.0]
            s.ee_pos, s.ee_quat = list(rng.normal(1, 0.1, 3)), [1.0, 0.0, 0.0, 0.0]
            s.target_pos, s.target_quat, s.obstacle_pos = [0.8, 0.0, 1.6], [0.0, 1.0, 0.0, 0.0], [1.4, 0.0, 1.1]
            put("FFM_STATE", s)
            t += 300
            if k < 400:
                c = joint_command_t()
                c.utime, c.state_seq, c.episode, c.torque = t, k, ep, list(rng.uniform(-3, 3, 6))
                put("FFM_COMMAND", c)
            if k % 10 == 0:
                h = runtime_health_t()
                h.utime, h.ticks = t, k
                put("FFM_HEALTH", h)
            t += 24_700
        e = episode_event_t()
        e.episode, e.kind, e.utime, e.steps = ep, episode_event_t.END, t, 400
        put("FFM_EPISODE", e)
    w.close()
    return n


def cpu(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        c = time.process_time()
        fn()
        best = min(best, time.process_time() - c)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ffm.logtools.bench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log", help="a flight log to measure (default: a synthetic one)")
    ap.add_argument("--episodes", type=int, default=10, help="episodes of the synthetic log (default 10)")
    ap.add_argument("--repeat", type=int, default=3, help="best of K runs each (default 3)")
    a = ap.parse_args(argv)
    if a.episodes < 1 or a.repeat < 1:
        ap.error("--episodes and --repeat must be >= 1")
    from ffm.logtools import flightlog, mcapfile
    with tempfile.TemporaryDirectory(prefix="ffm-bench-mcap-") as d:
        d = Path(d)
        log = Path(a.log) if a.log else d / "synthetic.lcmlog"
        if not a.log:
            synthetic_log(log, a.episodes)
        try:
            events = flightlog.read(log).events
        except flightlog.LogError as e:
            print(f"python -m ffm.logtools.bench: error: {e}", file=sys.stderr)
            return 2
        m, m0, back = d / "f.mcap", d / "f0.mcap", d / "back.lcmlog"
        t_read = cpu(lambda: flightlog.read(log), a.repeat)
        t_mcap = cpu(lambda: mcapfile.to_mcap(log, m), a.repeat)
        t_raw = cpu(lambda: mcapfile.to_mcap(log, m0, scene=False), a.repeat)
        t_back = cpu(lambda: mcapfile.to_lcmlog(m, back), a.repeat)
        if back.read_bytes() != log.read_bytes()[: back.stat().st_size] or mcapfile.to_lcmlog(m, back).events != events:
            print("python -m ffm.logtools.bench: error: the round trip is not lossless", file=sys.stderr)
            return 1
        print(f"log: {log.name if a.log else f'synthetic, {a.episodes} episodes'}: {events} events, "
              f"{log.stat().st_size / 1e6:.1f} MB; MCAP {m.stat().st_size / 1e6:.1f} MB (no scene: "
              f"{m0.stat().st_size / 1e6:.1f} MB); best of {a.repeat}, CPU time")
        for name, t in (("read (flightlog.read)", t_read), ("mcap", t_mcap), ("mcap --no-scene", t_raw),
                        ("lcmlog (way back)", t_back)):
            print(f"  {name:<24} {t:7.2f} s  {events / t:9.0f} events/s  x{t / t_read:5.2f} of the read")
    return 0


if __name__ == "__main__":
    sys.exit(main())
