"""The run's metrics from a flight log, with the definitions summary.json uses.

    python -m ffm.logtools.summary LOG [--json OUT] [--policy-hash 0x...]

The episode's result is the simulator node's own (its END event, computed from the truth every step);
the runtime's counters are the last health message; the rest is recomputed from the states."""
from __future__ import annotations

import argparse
import json
import math
import re
import sys

import numpy as np

from ffm.logtools import flightlog


def quat_angle_deg(a, b):
    return math.degrees(2 * math.acos(min(1.0, abs(float(np.dot(a, b))))))


def metrics(log: flightlog.FlightLog, episode: int | None = None) -> dict:
    ends = [m for m in log.messages("FFM_EPISODE") if m.kind == 1]
    if episode is not None:
        ends = [m for m in ends if m.episode == episode]
    health = log.messages("FFM_HEALTH")
    events = log.messages("FFM_RUNTIME_EVENT")
    out = {}
    if ends:
        e = ends[-1]
        out.update({
            "episode": e.episode, "seed": e.seed, "noise": bool(e.noise_on), "steps": e.steps,
            "min_distance_m": e.min_distance_m,
            "min_orientation_error_deg": e.min_orientation_error_deg,
            "time_to_capture_s": None if e.time_to_capture_s < 0 else e.time_to_capture_s,
            "capture_hold_fraction": e.capture_hold_fraction,
            "min_obstacle_clearance_m": e.min_obstacle_clearance_m,
            "self_collisions": e.self_collisions,
            "peak_joint_speed_sq": e.peak_joint_speed_sq,
            "command_timeouts": e.command_timeouts,
        })
    else:
        out["episode_incomplete"] = True
    if health:
        h = health[-1]
        out.update({
            "ticks": h.ticks, "cycle_slips": h.cycle_slips, "safe_mode_ticks": h.safe_mode_ticks,
            "safe_mode_entries": h.safe_mode_entries, "stale_ticks": h.stale_ticks,
            "rejected_states": h.rejected_states, "core_faults": h.core_faults,
            "compute_time_max_us": h.compute_time_max_us, "compute_time_p99_us": h.compute_time_p99_us,
            "policy_hash": f"0x{h.policy_hash & 0xffffffff:08x}",
        })
    out["mode_transitions"] = [m.text for m in events]
    # Who flew: the runtime names its controller in its start event ("start, controller NAME (...)").
    # Logs from before controllers existed have no name: the field is absent, not guessed.
    for text in out["mode_transitions"]:
        found = re.search(r"start, controller ([A-Za-z0-9_-]+)", text)
        if found:
            out["controller"] = found.group(1)
            break
    out["log_warnings"] = list(log.warnings)
    return out


def table(m: dict) -> str:
    def fmt(v, unit="", digits=3):
        if v is None:
            return "never"
        if isinstance(v, float):
            return f"{v:.{digits}f}{unit}"
        return f"{v}{unit}"
    rows = [
        ("min distance", fmt(m.get("min_distance_m"), " m")),
        ("min orientation error", fmt(m.get("min_orientation_error_deg"), " deg", 2)),
        ("time to capture", fmt(m.get("time_to_capture_s"), " s", 2)),
        ("capture hold fraction", fmt(m.get("capture_hold_fraction"), "", 3)),
        ("min obstacle clearance", fmt(m.get("min_obstacle_clearance_m"), " m")),
        ("self collisions (steps)", fmt(m.get("self_collisions"))),
        ("peak sum(qdot^2)", fmt(m.get("peak_joint_speed_sq"), " rad^2/s^2", 1)),
        ("ticks", fmt(m.get("ticks"))),
        ("cycle slips", fmt(m.get("cycle_slips"))),
        ("safe-mode ticks", fmt(m.get("safe_mode_ticks"))),
        ("command timeouts (sim)", fmt(m.get("command_timeouts"))),
        ("compute time max / p99", f"{fmt(m.get('compute_time_max_us'), '', 1)} / {fmt(m.get('compute_time_p99_us'), ' us', 0)}"),
        ("policy crc32", fmt(m.get("policy_hash"))),
    ]
    if "controller" in m:
        rows.append(("controller", m["controller"]))
    w = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{w}}  {v}" for k, v in rows)


def success(m: dict) -> tuple[bool, str]:
    if m.get("episode_incomplete"):
        return False, "the episode did not end (no END event in the log)"
    if m["self_collisions"] > 0:
        return False, f"self-collision on {m['self_collisions']} steps"
    if m["min_obstacle_clearance_m"] <= 0:
        return False, "hit the obstacle"
    if m["time_to_capture_s"] is None:
        return False, "never entered the capture region"
    return True, "captured"


def main(argv=None):
    """The call tools/flight_run.sh makes: the metrics table, summary.json, exit 1 when the episode failed."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("log")
    ap.add_argument("--json", help="write the metrics as JSON here (written atomically)")
    args = ap.parse_args(argv)
    try:
        log = flightlog.read(args.log)
    except flightlog.LogError as e:
        print(f"logtools.summary: {e}", file=sys.stderr)
        return 2
    for w in log.warnings:
        print(f"warning: {w}", file=sys.stderr)
    m = metrics(log)
    print(table(m))
    if args.json:
        write_json(args.json, m)
    ok, why = success(m)
    print(f"\nresult: {'SUCCESS' if ok else 'FAILURE'}: {why}")
    return 0 if ok else 1


def write_json(path, obj):
    from pathlib import Path
    tmp = Path(str(path) + ".partial")
    tmp.write_text(json.dumps(obj, indent=1) + "\n")
    tmp.replace(path)


if __name__ == "__main__":
    sys.exit(main())
