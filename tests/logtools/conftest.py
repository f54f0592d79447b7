"""Fixtures for the log inspection tests: real flights (ffm.flight.launcher, lockstep, each in its own
private network namespace) once per session, and crafted logs written with lcm.EventLog."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("FFM_BIN", REPO / "build" / "bin"))

from ffm.logtools import flightlog  # noqa: E402
from ffm.logtools.flightlog import episode_event_t, joint_command_t, robot_state_t, runtime_event_t, runtime_health_t  # noqa: E402,F401

import lcm  # noqa: E402


def env():
    e = dict(os.environ)
    e["MPLBACKEND"] = "Agg"
    return e


def cli(*args, check=None):
    """Run `python -m ffm.logtools ARGS`; returns the CompletedProcess."""
    p = subprocess.run([sys.executable, "-m", "ffm.logtools", *map(str, args)], capture_output=True, text=True,
                       env=env(), cwd=REPO, timeout=120)
    if check is not None:
        assert p.returncode == check, f"exit {p.returncode}\nstdout:\n{p.stdout}\nstderr:\n{p.stderr}"
    return p


def fly(run_dir: Path, noise=0, seed=0) -> Path:
    """One lockstep flight by the flight launcher (python -m ffm.flight.launcher, what `make run` uses)."""
    for exe in ("ffsim-node", "ffm-flight"):
        if not (BIN / exe).exists():
            pytest.fail(f"{BIN / exe} missing: run `make` first (or `make test-logtools`)")
    p = subprocess.run([sys.executable, "-m", "ffm.flight.launcher", "--mode", "lockstep", "--noise", str(noise),
                        "--seed", str(seed), "--run-dir", str(run_dir), "--bin", str(BIN)],
                       cwd=REPO, env=env(), capture_output=True, text=True, timeout=600)
    # 0: captured, 1: the episode failed (the shipped policy may not capture); 2: the flight did not run
    assert p.returncode in (0, 1), f"ffm.flight.launcher exit {p.returncode}:\n{p.stdout}\n{p.stderr}"
    assert (run_dir / "flight.lcmlog").exists() and (run_dir / "summary.json").exists()
    return run_dir


@pytest.fixture(scope="session")
def flight(tmp_path_factory):
    """A make-run flight: (log path, summary.json as a dict)."""
    d = fly(tmp_path_factory.mktemp("flight") / "run")
    return d / "flight.lcmlog", json.loads((d / "summary.json").read_text())


@pytest.fixture(scope="session")
def noisy_flight(tmp_path_factory):
    d = fly(tmp_path_factory.mktemp("noisy") / "run-noise", noise=1, seed=3)
    return d / "flight.lcmlog", json.loads((d / "summary.json").read_text())


# --- crafted logs ------------------------------------------------------------------------------------------

T0 = 1_700_000_000_000_000


def state(seq, episode=0):
    m = robot_state_t()
    m.utime, m.seq, m.episode, m.sim_time = T0 + seq * 25_000, seq, episode, seq * 0.025
    m.base_quat = [1.0, 0.0, 0.0, 0.0]
    m.ee_quat = [1.0, 0.0, 0.0, 0.0]
    m.target_quat = [0.0, 1.0, 0.0, 0.0]
    m.ee_pos = [0.0, 0.0, 2.675 - 0.01 * seq]
    m.target_pos = [0.8, 0.0, 1.6]
    m.obstacle_pos = [1.5, 0.0, 1.0]
    m.joint_vel = [0.1 * seq, 0, 0, 0, 0, 0]
    return m


def command(seq, episode=0, mode=0):
    m = joint_command_t()
    m.utime, m.state_seq, m.episode, m.mode = T0 + seq * 25_000 + 100, seq, episode, mode
    m.torque = [0.1 * seq, -0.1, 0.0, 0.0, 0.0, 0.0]
    return m


def episode_event(kind, steps=0, episode=0):
    m = episode_event_t()
    m.utime, m.episode, m.kind, m.steps, m.sim_time = T0 + steps * 25_000, episode, kind, steps, steps * 0.025
    m.min_distance_m, m.min_orientation_error_deg, m.time_to_capture_s = 0.5, 180.0, -1.0
    m.min_obstacle_clearance_m, m.peak_joint_speed_sq = 0.3, 0.01 * steps * steps
    return m


def health(tick):
    m = runtime_health_t()
    m.utime, m.ticks, m.states_received, m.compute_time_max_us, m.compute_time_p99_us = T0 + tick * 25_000, tick, tick, 80.0, 50.0
    m.tick_period_last_us = 25_000.0
    return m


def write_log(path: Path, steps=20, extra=()):
    """A small, well-formed flight log: START, states 0..steps with a command answering each but the last,
    health every 5 ticks, END. extra: (index, channel, bytes) events inserted before event number index.
    Returns the byte offset at which every event starts, in order."""
    events = [("FFM_EPISODE", episode_event(episode_event_t.START).encode())]
    for k in range(steps + 1):
        events.append(("FFM_STATE", state(k).encode()))
        if k < steps:
            events.append(("FFM_COMMAND", command(k).encode()))
        if k % 5 == 0:
            events.append(("FFM_HEALTH", health(k + 1).encode()))
    events.append(("FFM_EPISODE", episode_event(episode_event_t.END, steps).encode()))
    for idx, ch, data in sorted(extra, reverse=True):
        events.insert(idx, (ch, data))
    w = lcm.EventLog(str(path), "w", overwrite=True)
    offsets = []
    for i, (ch, data) in enumerate(events):
        offsets.append(w.tell())
        w.write_event(T0 + i * 1000, ch, data)
    w.close()
    return offsets, events


@pytest.fixture
def good_log(tmp_path):
    p = tmp_path / "good.lcmlog"
    offsets, events = write_log(p)
    return p, offsets, events
