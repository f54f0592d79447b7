"""Decoding an ffm flight log with the generated LCM Python types and lcm.EventLog.

The message types come from lcmtypes/ (generated into build/gen/lcm/python by `make`); the channel names
are the flight loop's. A log that is truncated, has a corrupt record or unknown channels is read as far
as it can be, with warnings that say where.
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
GEN_PY = Path(os.environ.get("FFM_LCM_PY", REPO / "build" / "gen" / "lcm" / "python"))
if str(GEN_PY) not in sys.path:
    sys.path.insert(0, str(GEN_PY))

import lcm  # noqa: E402

try:
    from ffm import (episode_event_t, joint_command_t, robot_state_t, runtime_event_t,  # noqa: E402
                     runtime_health_t)
except ImportError as e:  # pragma: no cover - a build step missing, said plainly
    raise ImportError(f"generated LCM types not found in {GEN_PY}: run `make` first ({e})")

CHANNELS = {
    "FFM_STATE": robot_state_t,
    "FFM_COMMAND": joint_command_t,
    "FFM_HEALTH": runtime_health_t,
    "FFM_EPISODE": episode_event_t,
    "FFM_RUNTIME_EVENT": runtime_event_t,
}


@dataclass
class Record:
    channel: str
    timestamp_us: int      # logger receive time
    msg: object


@dataclass
class FlightLog:
    path: Path
    records: dict = field(default_factory=lambda: {c: [] for c in CHANNELS})
    unknown_channels: dict = field(default_factory=dict)   # channel -> count
    warnings: list = field(default_factory=list)
    bytes_read: int = 0
    file_size: int = 0

    def messages(self, channel):
        return [r.msg for r in self.records[channel]]


class LogError(Exception):
    """The log cannot be read at all (missing, empty, not an LCM log)."""


def read(path: str | os.PathLike) -> FlightLog:
    path = Path(path)
    if not path.exists():
        raise LogError(f"{path}: no such file")
    size = path.stat().st_size
    if size == 0:
        raise LogError(f"{path}: empty file, not an LCM log")
    log = FlightLog(path=path, file_size=size)
    try:
        ev_log = lcm.EventLog(str(path), "r")
    except Exception as e:  # noqa: BLE001 - lcm raises plain IOError/ValueError
        raise LogError(f"{path}: cannot open as an LCM log: {e}")
    n = 0
    while True:
        try:
            ev = ev_log.read_next_event()
        except Exception as e:  # noqa: BLE001
            log.warnings.append(f"{path}: stopped reading at byte {ev_log.tell()} of {size}: {e}")
            break
        if ev is None:
            break
        n += 1
        cls = CHANNELS.get(ev.channel)
        if cls is None:
            log.unknown_channels[ev.channel] = log.unknown_channels.get(ev.channel, 0) + 1
            continue
        try:
            msg = cls.decode(ev.data)
        except Exception as e:  # noqa: BLE001 - the generated decode raises ValueError on a bad fingerprint
            log.warnings.append(f"{path}: event {ev.eventnum} on {ev.channel} at byte {ev_log.tell()}: "
                                f"corrupt record skipped ({e})")
            continue
        log.records[ev.channel].append(Record(ev.channel, ev.timestamp, msg))
    log.bytes_read = ev_log.tell()
    ev_log.close()
    if n == 0:
        raise LogError(f"{path}: no LCM events (not an LCM log?)")
    if log.bytes_read < size:
        log.warnings.append(f"{path}: truncated: read {log.bytes_read} of {size} bytes; results cover what was read")
    return log
