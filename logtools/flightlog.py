"""Decoding an ffm flight log with the generated LCM Python types (the LCM log framing is parsed here).

The message types come from lcmtypes/ (generated into build/gen/lcm/python by `make`); the channel names
are the flight loop's. A log that is truncated, has a corrupt record or unknown channels is read as far
as it can be, with warnings that say where (byte offsets into the file):
- a record whose payload does not decode (bad fingerprint, short payload) is skipped;
- a record whose header is damaged is skipped up to the next record's sync word;
- a record cut off by the end of the file (the logger was killed) ends the read;
- a channel that is not the flight loop's is counted in `unknown_channels` and skipped.
A file that is missing, empty or holds no LCM event at all raises LogError.
"""
from __future__ import annotations

import os
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ffm.lcmtypes import (episode_event_t, joint_command_t, robot_state_t, runtime_event_t,  # noqa: E402
                          runtime_health_t)

CHANNELS = {
    "FFM_STATE": robot_state_t,
    "FFM_COMMAND": joint_command_t,
    "FFM_HEALTH": runtime_health_t,
    "FFM_EPISODE": episode_event_t,
    "FFM_RUNTIME_EVENT": runtime_event_t,
}
# Channels that LCM itself or its tools publish: not the flight loop's, but not worth a warning either.
LCM_INTERNAL = {"LCM_SELF_TEST"}

# Text carried as a fixed NUL-padded int8 array on the wire (see runtime_event_t.lcm): decoded to str.
TEXT_FIELDS = {"FFM_RUNTIME_EVENT": ("text",)}


def as_text(v) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, (bytes, bytearray)):
        raw = bytes(v)
    else:
        raw = bytes(int(b) & 0xFF for b in v)
    return raw.split(b"\0")[0].decode("ascii", "replace")


SYNC = 0xEDA1DA01
SYNC_BYTES = struct.pack(">I", SYNC)
HEADER = struct.Struct(">Iqqii")      # sync, event number, timestamp (us), channel length, data length


@dataclass
class Record:
    channel: str
    timestamp_us: int      # logger receive time
    msg: object
    offset: int = -1       # byte offset of the record in the file


@dataclass
class FlightLog:
    path: Path
    records: dict = field(default_factory=lambda: {c: [] for c in CHANNELS})
    unknown_channels: dict = field(default_factory=dict)   # channel -> count
    warnings: list = field(default_factory=list)
    bytes_read: int = 0
    file_size: int = 0
    events: int = 0                                        # LCM events read, every channel
    skipped: int = 0                                       # records skipped as corrupt
    first_timestamp_us: int | None = None
    last_timestamp_us: int | None = None

    def messages(self, channel):
        return [r.msg for r in self.records[channel]]

    def timestamps(self, channel) -> np.ndarray:
        return np.array([r.timestamp_us for r in self.records[channel]], dtype=np.int64)


class LogError(Exception):
    """The log cannot be read at all (missing, empty, not an LCM log)."""


def _next_sync(f, start: int, size: int) -> int | None:
    """Byte offset of the next LCM sync word at or after `start`, or None."""
    f.seek(start)
    tail = b""
    pos = start
    while pos < size:
        chunk = f.read(1 << 20)
        if not chunk:
            break
        buf = tail + chunk
        i = buf.find(SYNC_BYTES)
        if i >= 0:
            return pos - len(tail) + i
        tail = buf[-3:]
        pos += len(chunk)
    return None


# LCM's own bounds (lcm.h LCM_MAX_CHANNEL_NAME_LENGTH; lcm_udpm's largest message, 256 MiB): a record header
# that claims more is damaged, and nothing is allocated for it. A length is also never more than the bytes
# left in the file.
LCM_MAX_CHANNEL_NAME_LENGTH = 63
LCM_MAX_MESSAGE_SIZE = 1 << 28


@dataclass
class RawEvent:
    """One whole LCM record, exactly as the file holds it."""
    num: int               # event number (lcm-logger counts from 0)
    timestamp_us: int      # logger receive time
    channel: str
    data: bytes            # the payload bytes, undecoded
    offset: int            # byte offset of the record in the file


def open_log(path: str | os.PathLike) -> FlightLog:
    """An empty FlightLog for path, or LogError when the file is missing, not a file or empty."""
    path = Path(path)
    if not path.exists():
        raise LogError(f"{path}: no such file")
    if not path.is_file():
        raise LogError(f"{path}: not a file")
    size = path.stat().st_size
    if size == 0:
        raise LogError(f"{path}: empty file, not an LCM log")
    return FlightLog(path=path, file_size=size)


def raw_events(log: FlightLog, progress=None):
    """Yield every whole record of log.path (from open_log) as a RawEvent, in file order; the framing
    problems become log.warnings (and log.skipped); log.events, the first/last timestamps and bytes_read
    are kept. Call finish(log) after the last one. progress(bytes_done, bytes_total) is called now and then.

    The framing (sync, event number, timestamp, channel length, data length, channel, data) is parsed here,
    every length bounded before anything is read for it; lcm's own reader is not used (a record length of
    0x7fffffff crashes it)."""
    path, size = log.path, log.file_size
    try:
        f = open(path, "rb")
    except OSError as e:
        raise LogError(f"{path}: cannot open: {e.strerror or e}") from None
    end = 0                   # byte just after the last whole record
    next_report = 1 << 20

    def skip_to_next(reason: str) -> bool:
        """Resync after a damaged record at `end`: True with `end` moved on, False when nothing follows."""
        nonlocal end
        nxt = _next_sync(f, end + 1, size)
        if nxt is None:
            return False
        log.skipped += 1
        log.warnings.append(f"{path}: damaged record header at byte {end}{reason}: skipped {nxt - end} bytes "
                            f"to the next record at byte {nxt}")
        end = nxt
        return True

    with f:
        while end < size:
            if end + HEADER.size > size:
                log.warnings.append(f"{path}: truncated: {size - end} bytes at byte {end} are not a whole "
                                    f"record; results cover the first {end} of {size} bytes")
                break
            f.seek(end)
            sync, num, ts, clen, dlen = HEADER.unpack(f.read(HEADER.size))
            left = size - end - HEADER.size
            if sync != SYNC:
                if skip_to_next(""):
                    continue
                log.warnings.append(f"{path}: truncated: {size - end} bytes at byte {end} are not a whole "
                                    f"record; results cover the first {end} of {size} bytes")
                break
            if not 0 < clen <= LCM_MAX_CHANNEL_NAME_LENGTH or not 0 <= dlen <= LCM_MAX_MESSAGE_SIZE:
                why = (f" (channel length {clen}, data length {dlen}: beyond LCM's limits of "
                       f"{LCM_MAX_CHANNEL_NAME_LENGTH} and {LCM_MAX_MESSAGE_SIZE} bytes)")
                if skip_to_next(why):
                    continue
                log.warnings.append(f"{path}: damaged record header at byte {end}{why}, nothing after it; "
                                    f"results cover the first {end} of {size} bytes")
                log.skipped += 1
                break
            if clen + dlen > left:
                if skip_to_next(f" (its lengths run {clen + dlen - left} bytes past the end of the file)"):
                    continue
                log.warnings.append(f"{path}: truncated: the record at byte {end} is cut off ({size - end} of "
                                    f"{HEADER.size + clen + dlen} bytes present); results cover the first "
                                    f"{end} of {size} bytes")
                break
            try:
                channel = f.read(clen).decode("ascii")
            except UnicodeDecodeError:
                if skip_to_next(" (the channel name is not ASCII)"):
                    continue
                log.skipped += 1
                log.warnings.append(f"{path}: damaged record at byte {end} (the channel name is not ASCII), "
                                    f"nothing after it; results cover the first {end} of {size} bytes")
                break
            data = f.read(dlen)
            start, end = end, end + HEADER.size + clen + dlen
            log.events += 1
            if log.first_timestamp_us is None:
                log.first_timestamp_us = ts
            log.last_timestamp_us = ts
            log.bytes_read = end
            if progress is not None and end >= next_report:
                progress(end, size)
                next_report = end + (1 << 20)
            yield RawEvent(num, ts, channel, data, start)
    log.bytes_read = end if end <= size else size
    if progress is not None:
        progress(log.bytes_read, size)


def decode(log: FlightLog, ev: RawEvent):
    """The decoded message of a flight-loop channel's event, or None: an unknown channel (counted in
    log.unknown_channels) or a payload that does not decode (a warning, log.skipped)."""
    cls = CHANNELS.get(ev.channel)
    if cls is None:
        log.unknown_channels[ev.channel] = log.unknown_channels.get(ev.channel, 0) + 1
        return None
    try:
        msg = cls.decode(ev.data)
    except Exception as e:  # noqa: BLE001 - the generated decode raises ValueError on a bad fingerprint
        log.skipped += 1
        log.warnings.append(f"{log.path}: event {ev.num} on {ev.channel} at byte {ev.offset}: "
                            f"corrupt record skipped ({e or type(e).__name__})")
        return None
    for name in TEXT_FIELDS.get(ev.channel, ()):
        setattr(msg, name, as_text(getattr(msg, name)))
    return msg


def finish(log: FlightLog) -> FlightLog:
    """After the last raw event: LogError when there was none, the unknown-channel warning otherwise."""
    if log.events == 0:
        raise LogError(f"{log.path}: no LCM events in {log.file_size} bytes (not an LCM log?)")
    unknown = {c: n for c, n in log.unknown_channels.items() if c not in LCM_INTERNAL}
    if unknown:
        log.warnings.append(f"{log.path}: unknown channels skipped: "
                            + ", ".join(f"{c} ({n} messages)" for c, n in sorted(unknown.items())))
    return log


def read(path: str | os.PathLike, progress=None) -> FlightLog:
    """Read and decode a flight log (raw_events, decode, finish). progress(bytes_done, bytes_total) is
    called now and then."""
    log = open_log(path)
    for ev in raw_events(log, progress):
        msg = decode(log, ev)
        if msg is not None:
            log.records[ev.channel].append(Record(ev.channel, ev.timestamp_us, msg, ev.offset))
    return finish(log)


def read_or_report(path: str | os.PathLike, prog: str) -> FlightLog | None:
    """read(path) for a command's main: None when the log cannot be read, its LogError printed on stderr as
    "prog: message" (the command then exits 2)."""
    try:
        return read(path)
    except LogError as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return None


# --- Episodes and time ------------------------------------------------------------------------------------

@dataclass
class Episode:
    episode: int
    start_us: int | None          # logger time of the START event (None when the log begins mid-episode)
    end_us: int | None            # logger time of the END event (None when the log ends mid-episode)
    end: object | None            # the END event message


def episodes(log: FlightLog) -> list[Episode]:
    """The episodes in the log, in order, from the simulator node's START/END events."""
    out: list[Episode] = []
    for r in log.records["FFM_EPISODE"]:
        m = r.msg
        if m.kind == episode_event_t.START:
            out.append(Episode(m.episode, r.timestamp_us, None, None))
        elif m.kind == episode_event_t.END:
            if out and out[-1].end_us is None and out[-1].episode == m.episode:
                out[-1].end_us, out[-1].end = r.timestamp_us, m
            else:
                out.append(Episode(m.episode, None, r.timestamp_us, m))
    return out


def select_episode(log: FlightLog, episode: int | None = None) -> Episode | None:
    """The episode to show: the one asked for, else the last that ended (the one summary.json reports),
    else the last that started."""
    eps = episodes(log)
    if episode is not None:
        eps = [e for e in eps if e.episode == episode]
        if not eps:
            raise LogError(f"{log.path}: no episode {episode} in the log")
    ended = [e for e in eps if e.end is not None]
    if ended:
        return ended[-1]
    return eps[-1] if eps else None


def t0_us(log: FlightLog, ep: Episode | None) -> int:
    """Time zero of the exports and plots: the episode's START on the logger clock, else the first state
    (less its sim_time), else the first event of the log."""
    if ep is not None and ep.start_us is not None:
        return ep.start_us
    st = log.records["FFM_STATE"]
    if st:
        return int(st[0].timestamp_us - st[0].msg.sim_time * 1e6)
    return int(log.first_timestamp_us or 0)


def episode_records(log: FlightLog, channel: str, ep: Episode | None) -> list[Record]:
    """The channel's records that belong to the episode: by the episode field where the message has one,
    and by logger time between START and END (plus a little after END for the last commands) otherwise."""
    recs = log.records[channel]
    if ep is None:
        return list(recs)
    lo = ep.start_us if ep.start_us is not None else -(1 << 62)
    hi = ep.end_us + 500_000 if ep.end_us is not None else (1 << 62)
    out = [r for r in recs if lo - 500_000 <= r.timestamp_us <= hi]
    if channel in ("FFM_STATE", "FFM_COMMAND", "FFM_EPISODE"):
        out = [r for r in out if r.msg.episode == ep.episode]
    return out


# --- Tables: decoded fields as columns --------------------------------------------------------------------

def fields(channel: str) -> list[tuple[str, int | None]]:
    """(field name, array length or None) of a channel's generated LCM type, from a default-constructed
    message; text fields (TEXT_FIELDS) are scalars (one string)."""
    cls = CHANNELS[channel]
    proto = cls()
    out = []
    for name in cls.__slots__:
        v = getattr(proto, name)
        is_array = isinstance(v, (list, tuple)) and name not in TEXT_FIELDS.get(channel, ())
        out.append((name, len(v) if is_array else None))
    return out


def table(log: FlightLog, channel: str, ep: Episode | None = None, t0: int | None = None) -> dict:
    """Columns (name -> numpy array) of one channel: t_s (seconds from the episode start, logger clock),
    log_timestamp_us, then every decoded field, arrays expanded to name_0..name_k. FFM_COMMAND gains
    t_sim_s, the sim_time of the state it answers (NaN when that state is not in the log)."""
    recs = episode_records(log, channel, ep)
    if t0 is None:
        t0 = t0_us(log, ep)
    cols: dict[str, np.ndarray] = {}
    ts = np.array([r.timestamp_us for r in recs], dtype=np.int64)
    cols["t_s"] = (ts - t0) / 1e6
    cols["log_timestamp_us"] = ts
    for name, n in fields(channel):
        vals = [getattr(r.msg, name) for r in recs]
        if n is None:
            if name in TEXT_FIELDS.get(channel, ()) or (vals and isinstance(vals[0], str)):
                cols[name] = np.array(vals, dtype=str)
            else:
                cols[name] = np.array(vals) if vals else np.zeros(0)
        else:
            a = np.array(vals, dtype=float).reshape(len(vals), n)
            for k in range(n):
                cols[f"{name}_{k}"] = a[:, k]
    if channel == "FFM_COMMAND":
        sim_t = {(r.msg.episode, r.msg.seq): r.msg.sim_time for r in episode_records(log, "FFM_STATE", ep)}
        cols["t_sim_s"] = np.array([sim_t.get((r.msg.episode, r.msg.state_seq), np.nan) for r in recs], dtype=float)
    return cols


def array(log_or_records, name: str) -> np.ndarray:
    """One field of a list of records as an array (N,) or (N, k)."""
    return np.array([getattr(r.msg, name) for r in log_or_records], dtype=float)
