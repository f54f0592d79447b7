"""State -> command latency from a flight log, on lcm-logger's clock (issue 16).

Independent of both programs' own measurements (their CLOCK_MONOTONIC histograms in FFM_HEALTH and the END
event): per state (episode, seq), the logger's receive time of the first FFM_STATE record with it and of
the first FFM_COMMAND answering it (same episode, state_seq == seq) received no earlier. The latency is the
difference; both records pass through the same logger socket, so its own delay mostly cancels, and what is
left is the runtime's reaction plus two loopback hops.

    python -m ffm.logtools.latency flight.lcmlog [--json out.json]

`state_to_command(log)` is the function summary.json calls (key "latency_from_log"). The numbers:
  states              states in the log (each (episode, seq) once)
  answered            of them, answered by a command
  missing             not answered (an episode's final state is counted apart: it needs no answer)
  unanswered_final    final states (seq == the END event's steps) with no answer
  older_answers       commands that answered an older state than the newest the logger had already seen
                      of that episode (the runtime acted a state late)
  p50_ms p99_ms p999_ms max_ms   over the answered states (None when none)
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from ffm.logtools import flightlog


def state_to_command(log: flightlog.FlightLog, episode: int | None = None) -> dict:
    first_state: dict[tuple[int, int], int] = {}
    for r in log.records["FFM_STATE"]:
        m = r.msg
        if episode is not None and m.episode != episode:
            continue
        first_state.setdefault((m.episode, m.seq), r.timestamp_us)
    final = {(e.episode, int(e.steps)) for e in log.messages("FFM_EPISODE") if e.kind == 1}
    # the newest seq the logger has seen per episode, in log order, against each command
    events = [(r.timestamp_us, 0, r.msg.episode, r.msg.seq) for r in log.records["FFM_STATE"]]
    events += [(r.timestamp_us, 1, r.msg.episode, r.msg.state_seq) for r in log.records["FFM_COMMAND"]]
    events.sort(key=lambda e: (e[0], e[1]))
    newest: dict[int, int] = {}
    answer: dict[tuple[int, int], int] = {}
    older = 0
    for t, kind, ep, seq in events:
        if episode is not None and ep != episode:
            continue
        if kind == 0:
            newest[ep] = max(newest.get(ep, -1), seq)
            continue
        key = (ep, seq)
        if key in first_state and t >= first_state[key] and key not in answer:
            answer[key] = t
            if seq < newest.get(ep, -1):
                older += 1
    lat_ms = np.array([(answer[k] - first_state[k]) / 1000.0 for k in answer], dtype=float)
    unanswered = [k for k in first_state if k not in answer]
    unanswered_final = sum(1 for k in unanswered if k in final)

    def pct(q):
        return float(np.percentile(lat_ms, q)) if lat_ms.size else None
    return {
        "source": "lcm-logger receive timestamps",
        "states": len(first_state),
        "answered": len(answer),
        "missing": len(unanswered) - unanswered_final,
        "unanswered_final": unanswered_final,
        "older_answers": older,
        "p50_ms": pct(50),
        "p99_ms": pct(99),
        "p999_ms": pct(99.9),
        "max_ms": float(lat_ms.max()) if lat_ms.size else None,
    }


def line(r: dict) -> str:
    if r["answered"] == 0:
        return f"state -> command (log): no answered state of {r['states']}"
    return (f"state -> command (log): p50 {r['p50_ms']:.3f} ms, p99 {r['p99_ms']:.3f} ms, p99.9 {r['p999_ms']:.3f} ms, "
            f"max {r['max_ms']:.3f} ms over {r['answered']} of {r['states']} states; {r['missing']} unanswered, "
            f"{r['older_answers']} answers to an older state")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("log")
    ap.add_argument("--episode", type=int, default=None, help="one episode (default: every episode in the log)")
    ap.add_argument("--json", help="write the numbers as JSON here")
    args = ap.parse_args(argv)
    log = flightlog.read_or_report(args.log, "logtools.latency")
    if log is None:
        return 2
    r = state_to_command(log, args.episode)
    print(line(r))
    if args.json:
        from ffm.fileio import atomic_write_json
        try:
            atomic_write_json(args.json, r)
        except Exception as e:  # noqa: BLE001 - one line, exit 2, as the other subcommands
            print(f"logtools.latency: {e}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
