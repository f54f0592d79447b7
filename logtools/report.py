"""What is in a flight log, beyond the run's metrics: channels, counts, rates, duration, sequence gaps and
drops, safe-mode intervals, cycle slips. `report()` returns a JSON-ready dict, `text()` a readable table.

Times are seconds from the episode start on the logger's clock (the receive time lcm-logger writes into
every record), so every channel is on one time axis. Sim times are the simulator's own (FFM_STATE)."""
from __future__ import annotations

import numpy as np

from ffm.logtools import flightlog, summary
from ffm.logtools.flightlog import joint_command_t, runtime_event_t

NOMINAL_PERIOD_S = 0.025     # the control step (SPEC section 9: 40 Hz)
MODE_NAME = {joint_command_t.MODE_NOMINAL: "NOMINAL", joint_command_t.MODE_SAFE: "SAFE"}
REASONS = [(runtime_event_t.REASON_STALE, "stale"), (runtime_event_t.REASON_INVALID, "invalid state"),
           (runtime_event_t.REASON_CORE_FAULT, "core fault"), (runtime_event_t.REASON_RECOVERED, "recovered"),
           (runtime_event_t.REASON_START, "start")]


def reason_text(bits: int) -> str:
    names = [n for b, n in REASONS if bits & b]
    return "+".join(names) if names else f"0x{bits:x}"


def _rnd(x, k=6):
    return None if x is None else round(float(x), k)


def channel_stats(log: flightlog.FlightLog, t0: int) -> list[dict]:
    out = []
    for ch in flightlog.CHANNELS:
        ts = log.timestamps(ch)
        row = {"channel": ch, "type": flightlog.CHANNELS[ch].__name__, "count": int(ts.size)}
        if ts.size:
            row["first_s"] = _rnd((ts[0] - t0) / 1e6)
            row["last_s"] = _rnd((ts[-1] - t0) / 1e6)
            span = (ts[-1] - ts[0]) / 1e6
            row["rate_hz"] = _rnd((ts.size - 1) / span, 3) if ts.size > 1 and span > 0 else None
        out.append(row)
    for ch, n in sorted(log.unknown_channels.items()):
        out.append({"channel": ch, "type": None, "count": n, "unknown": True, "skipped": True})
    return out


def state_sequence(log: flightlog.FlightLog) -> dict:
    """Gaps, duplicates and reorders of FFM_STATE.seq (which starts at 0 each episode), per episode."""
    per = {}
    for r in log.records["FFM_STATE"]:
        per.setdefault(r.msg.episode, []).append(r)
    eps = {e.episode: e for e in flightlog.episodes(log)}
    out = []
    for episode, recs in per.items():
        seq = np.array([r.msg.seq for r in recs], dtype=np.int64)
        gaps, missing, dup, back, restarts = [], 0, 0, 0, 0
        for i in range(1, seq.size):
            d = seq[i] - seq[i - 1]
            if d > 1:
                gaps.append({"after_seq": int(seq[i - 1]), "missing": int(d - 1),
                             "sim_time_s": _rnd(recs[i - 1].msg.sim_time)})
                missing += int(d - 1)
            elif d == 0:
                dup += 1
            elif d < 0:
                if seq[i] == 0:
                    restarts += 1       # a new simulator node, same episode number
                else:
                    back += 1
        row = {"episode": int(episode), "states": int(seq.size), "first_seq": int(seq[0]), "last_seq": int(seq[-1]),
               "gaps": len(gaps), "missing": missing, "duplicates": dup, "out_of_order": back,
               "node_restarts": restarts, "gap_list": gaps[:20]}
        ep = eps.get(episode)
        if ep is not None and ep.end is not None and restarts == 0:
            # the node publishes seq 0 (the reset state) to seq == steps
            row["expected"] = int(ep.end.steps) + 1
            row["missing_at_end"] = max(0, int(ep.end.steps) - int(seq.max()))
        out.append(row)
    return {"episodes": out, "gaps": sum(r["gaps"] for r in out), "missing": sum(r["missing"] for r in out),
            "duplicates": sum(r["duplicates"] for r in out)}


def command_drops(log: flightlog.FlightLog) -> dict:
    """States without a command answering them, and commands answering the same state twice."""
    answered = {}
    for r in log.records["FFM_COMMAND"]:
        k = (r.msg.episode, r.msg.state_seq)
        answered[k] = answered.get(k, 0) + 1
    states = {(r.msg.episode, r.msg.seq) for r in log.records["FFM_STATE"]}
    unanswered = sorted(states - set(answered))
    # the very last state of an episode (seq == steps) is published after the final step: nothing acts on it
    finals = {(e.episode, e.end.steps) for e in flightlog.episodes(log) if e.end is not None}
    unanswered_mid = [k for k in unanswered if k not in finals]
    return {"commands": len(log.records["FFM_COMMAND"]), "states_unanswered": len(unanswered_mid),
            "unanswered_seqs": [int(s) for _, s in unanswered_mid[:20]],
            "repeated_answers": int(sum(n - 1 for n in answered.values() if n > 1)),
            "answers_to_unlogged_states": len(set(answered) - states),
            "safe_commands": int(sum(1 for m in log.messages("FFM_COMMAND") if m.mode == joint_command_t.MODE_SAFE))}


def safe_mode_intervals(log: flightlog.FlightLog, t0: int) -> list[dict]:
    """Safe-mode intervals from the runtime's mode transitions (FFM_RUNTIME_EVENT): each runs from an entry
    into SAFE to the next exit to NOMINAL (end None: still safe when the log ends)."""
    sim_t = {r.msg.seq: r.msg.sim_time for r in log.records["FFM_STATE"]}
    out, cur = [], None
    for r in log.records["FFM_RUNTIME_EVENT"]:
        e = r.msg
        t = (r.timestamp_us - t0) / 1e6
        if e.to_mode == joint_command_t.MODE_SAFE and cur is None:
            cur = {"start_tick": int(e.tick), "start_s": _rnd(t), "reason": reason_text(e.reason),
                   "fault_flags": f"0x{e.fault_flags & 0xffffffff:04x}", "state_seq": int(e.state_seq),
                   "start_sim_time_s": _rnd(sim_t.get(e.state_seq)), "text": e.text}
        elif e.to_mode == joint_command_t.MODE_NOMINAL and cur is not None:
            cur.update(end_tick=int(e.tick), end_s=_rnd(t), ticks=int(e.tick - cur["start_tick"]),
                       end_sim_time_s=_rnd(sim_t.get(e.state_seq)), duration_s=_rnd(t - cur["start_s"]))
            out.append(cur)
            cur = None
    if cur is not None:
        health = log.records["FFM_HEALTH"]
        last_tick = health[-1].msg.ticks if health else None
        cur.update(end_tick=None, end_s=None, end_sim_time_s=None, duration_s=None,
                   ticks=None if last_tick is None else int(last_tick - cur["start_tick"]), open=True)
        out.append(cur)
    return out


def cycle_slips(log: flightlog.FlightLog, t0: int) -> dict:
    """Cycle slips (ticks past their deadline) from the health counters, with when they grew, and the tick
    period as the commands' publish times show it."""
    hs = log.records["FFM_HEALTH"]
    grew, prev = [], 0
    for r in hs:
        if r.msg.cycle_slips > prev:
            grew.append({"t_s": _rnd((r.timestamp_us - t0) / 1e6), "slips": int(r.msg.cycle_slips - prev)})
        prev = max(prev, r.msg.cycle_slips)
    out = {"cycle_slips": int(hs[-1].msg.cycle_slips) if hs else None, "increments": grew[:50]}
    if hs:
        h = hs[-1].msg
        out.update(tick_jitter_p50_us=h.tick_jitter_p50_us, tick_jitter_p99_us=h.tick_jitter_p99_us,
                   tick_jitter_max_us=h.tick_jitter_max_us, tick_period_last_us=h.tick_period_last_us)
    cu = np.array([m.utime for m in log.messages("FFM_COMMAND")], dtype=np.int64)
    if cu.size > 2:
        dt = np.diff(cu) / 1e3
        out["command_interval_ms"] = {"median": _rnd(np.median(dt), 3), "p99": _rnd(np.percentile(dt, 99), 3),
                                      "max": _rnd(dt.max(), 3), "min": _rnd(dt.min(), 3)}
    return out


def report(log: flightlog.FlightLog, episode: int | None = None) -> dict:
    ep = flightlog.select_episode(log, episode)
    t0 = flightlog.t0_us(log, ep)
    dur = ((log.last_timestamp_us or 0) - (log.first_timestamp_us or 0)) / 1e6
    eps = [{"episode": e.episode, "start_s": _rnd(None if e.start_us is None else (e.start_us - t0) / 1e6),
            "end_s": _rnd(None if e.end_us is None else (e.end_us - t0) / 1e6),
            "steps": None if e.end is None else int(e.end.steps),
            "sim_time_s": None if e.end is None else e.end.sim_time,
            "complete": e.start_us is not None and e.end is not None} for e in flightlog.episodes(log)]
    hs = log.messages("FFM_HEALTH")
    return {
        "file": str(log.path), "file_bytes": log.file_size, "bytes_read": log.bytes_read,
        "events": log.events, "records_skipped": log.skipped,
        "duration_s": _rnd(dur), "time_zero": "episode start (logger clock)" if ep and ep.start_us else "first state",
        "episode_shown": None if ep is None else ep.episode,
        "channels": channel_stats(log, t0),
        "unknown_channels": dict(log.unknown_channels),
        "episodes": eps,
        "state_sequence": state_sequence(log),
        "commands": command_drops(log),
        "runtime_states_received": int(hs[-1].states_received) if hs else None,
        "safe_mode_intervals": safe_mode_intervals(log, t0),
        "cycle_slips": cycle_slips(log, t0),
        "metrics": summary.metrics(log, None if episode is None else episode),
        "warnings": list(log.warnings),
    }


def _f(v, digits=3, unit=""):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}f}{unit}"
    return f"{v}{unit}"


def text(rep: dict) -> str:
    L = []
    L.append(f"log       {rep['file']}")
    L.append(f"          {rep['file_bytes']} bytes, {rep['bytes_read']} read, {rep['events']} events, "
             f"{rep['records_skipped']} skipped, {rep['duration_s']:.3f} s of logger time")
    L.append(f"time zero {rep['time_zero']}" + (f", episode {rep['episode_shown']}" if rep['episode_shown'] is not None else ""))
    L.append("")
    L.append(f"  {'channel':<20} {'type':<18} {'count':>7} {'rate Hz':>9} {'first s':>9} {'last s':>9}")
    for c in rep["channels"]:
        typ = c["type"] or "(unknown, skipped)"
        L.append(f"  {c['channel']:<20} {typ:<18} {c['count']:>7} {_f(c.get('rate_hz'), 2):>9} "
                 f"{_f(c.get('first_s'), 3):>9} {_f(c.get('last_s'), 3):>9}")
    L.append("")
    for e in rep["episodes"]:
        L.append(f"episode {e['episode']}: {_f(e['start_s'])} s .. {_f(e['end_s'])} s (logger), "
                 f"{_f(e['steps'])} steps, sim {_f(e['sim_time_s'], 2)} s" + ("" if e["complete"] else ", INCOMPLETE"))
    sq = rep["state_sequence"]
    for e in sq["episodes"]:
        extra = f", {e['missing_at_end']} missing at the end" if e.get("missing_at_end") else ""
        L.append(f"states    episode {e['episode']}: seq {e['first_seq']}..{e['last_seq']}, {e['states']} logged"
                 + (f" of {e['expected']}" if "expected" in e else "")
                 + f", {e['gaps']} gaps ({e['missing']} missing), {e['duplicates']} duplicates, "
                 f"{e['out_of_order']} out of order, {e['node_restarts']} node restarts{extra}")
        for g in e["gap_list"][:5]:
            L.append(f"            gap after seq {g['after_seq']} (sim {g['sim_time_s']:.3f} s): {g['missing']} missing")
    c = rep["commands"]
    L.append(f"commands  {c['commands']} logged, {c['states_unanswered']} states unanswered (dropped), "
             f"{c['repeated_answers']} repeated answers, {c['safe_commands']} in safe mode")
    if rep["runtime_states_received"] is not None:
        L.append(f"runtime   received {rep['runtime_states_received']} states (last health)")
    L.append("")
    sm = rep["safe_mode_intervals"]
    L.append(f"safe mode {len(sm)} intervals")
    for s in sm:
        end = "end of log" if s.get("open") else f"tick {s['end_tick']} ({s['end_s']:.3f} s)"
        L.append(f"  tick {s['start_tick']} ({s['start_s']:.3f} s) .. {end}: {_f(s['ticks'])} ticks, "
                 f"{s['reason']}, faults {s['fault_flags']}")
    cs = rep["cycle_slips"]
    L.append(f"cycle slips {_f(cs['cycle_slips'])}" + "".join(f"; +{i['slips']} by {i['t_s']:.2f} s" for i in cs["increments"][:5]))
    if "command_interval_ms" in cs:
        ci = cs["command_interval_ms"]
        L.append(f"tick period (command to command) median {ci['median']:.3f} ms, p99 {ci['p99']:.3f} ms, "
                 f"max {ci['max']:.3f} ms; runtime jitter p50/p99/max {_f(cs.get('tick_jitter_p50_us'), 0)}/"
                 f"{_f(cs.get('tick_jitter_p99_us'), 0)}/{_f(cs.get('tick_jitter_max_us'), 0)} us")
    L.append("")
    L.append("run metrics (as summary.json)")
    L.append(summary.table(rep["metrics"]))
    ok, why = summary.success(rep["metrics"])
    L.append(f"  {'result':<23}  {'SUCCESS' if ok else 'FAILURE'}: {why}")
    if rep["warnings"]:
        L.append("")
        L.append(f"{len(rep['warnings'])} warnings")
        L.extend(f"  {w}" for w in rep["warnings"])
    return "\n".join(L)
