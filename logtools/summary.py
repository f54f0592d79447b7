"""The run's metrics from a flight log, with the definitions summary.json uses.

    python -m ffm.logtools.summary LOG [--json OUT] [--policy-hash 0x...]

The episode's result is the simulator node's own (its END event, computed from the truth every step);
the runtime's counters are the last health message; the rest is recomputed from the states."""
from __future__ import annotations

import argparse
import math
import re
import sys

import numpy as np

from ffm.fileio import WriteError, atomic_write_json
from ffm.logtools import flightlog, latency


def quat_angle_deg(a, b):
    return math.degrees(2 * math.acos(min(1.0, abs(float(np.dot(a, b))))))


# The END event's result fields summary.json carries; every one must be there and finite, or it is no result.
END_FIELDS = ("min_distance_m", "min_orientation_error_deg", "time_to_capture_s", "capture_hold_fraction",
              "min_obstacle_clearance_m", "self_collisions", "peak_joint_speed_sq", "command_timeouts")
# The simulator's own verdict (lcmtypes/episode_event_t.lcm), when the node sends it: read, never recomputed.
VERDICT_FIELDS = ("collision", "obstacle_collisions", "paper_captured", "paper_held", "paper_success",
                  "paper_longest_hold_s", "strict_time_to_capture_s", "strict_longest_hold_s", "strict_success",
                  "verdict", "stopped", "final_distance_m", "final_orientation_error_deg",
                  "capture_d0_m", "capture_theta0_deg", "strict_d_m", "strict_theta_deg", "strict_hold_s")
VERDICT_NAMES = {0: "NO_CAPTURE", 1: "LEFT_REGION", 2: "COLLISION", 3: "CAPTURED", 4: "DOCKED"}


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def metrics(log: flightlog.FlightLog, episode: int | None = None) -> dict:
    ends = [m for m in log.messages("FFM_EPISODE") if m.kind == 1]
    if episode is not None:
        ends = [m for m in ends if m.episode == episode]
    health = log.messages("FFM_HEALTH")
    events = log.messages("FFM_RUNTIME_EVENT")
    out = {}
    if ends:
        e = ends[-1]
        # The node sends exactly one END per episode: a second one (forged or replayed) makes the result
        # unknowable, never "take the last".
        same = [m for m in ends if m.episode == e.episode]
        if len(same) > 1:
            out["conflicting_end_events"] = len(same)
        raw = {k: getattr(e, k, None) for k in END_FIELDS}
        # Non-finite numbers are not a result (and not JSON): they are kept as null and named.
        bad = sorted(k for k, v in raw.items() if not _finite(v))
        out.update({
            "episode": e.episode, "seed": e.seed, "noise": bool(e.noise_on), "steps": e.steps,
            **{k: (v if _finite(v) else None) for k, v in raw.items()},
        })
        if _finite(raw["time_to_capture_s"]) and raw["time_to_capture_s"] < 0:
            out["time_to_capture_s"] = None
        if all(hasattr(e, k) for k in VERDICT_FIELDS):
            for k in VERDICT_FIELDS:
                v = getattr(e, k)
                if not _finite(v):
                    bad.append(k)
                    v = None
                out[k] = v
            out["verdict_name"] = VERDICT_NAMES.get(out["verdict"], f"unknown verdict {out['verdict']}")
        if bad:
            out["invalid_metrics"] = bad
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
    # state -> command latency measured independently of both programs, from lcm-logger's receive times
    out["latency_from_log"] = latency.state_to_command(log, episode)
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
    if "paper_success" in m:   # the simulator's verdict: both capture rules, side by side
        def rule(ok, hold):
            return f"{'yes' if ok else 'no'} (longest hold {fmt(hold, ' s', 2)})"
        rows.append((f"paper capture ({fmt(m.get('capture_d0_m'), ' m', 2)}, {fmt(m.get('capture_theta0_deg'), ' deg', 0)}, stayed in)",
                     rule(m["paper_success"], m.get("paper_longest_hold_s"))))
        rows.append((f"strict docking ({fmt(m.get('strict_d_m'), ' m', 2)}, {fmt(m.get('strict_theta_deg'), ' deg', 0)}, "
                     f"held {fmt(m.get('strict_hold_s'), ' s', 1)})", rule(m.get("strict_success"), m.get("strict_longest_hold_s"))))
        rows.append(("verdict", str(m.get("verdict_name"))))
    lat = m.get("latency_from_log")
    if lat and lat.get("answered"):
        rows.append(("state -> command (log)", f"p50 {lat['p50_ms']:.3f} / p99 {lat['p99_ms']:.3f} / "
                     f"p99.9 {lat['p999_ms']:.3f} / max {lat['max_ms']:.3f} ms"))
    w = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{w}}  {v}" for k, v in rows)


def success(m: dict) -> tuple[bool, str]:
    """The episode's result. With the simulator's verdict in the END event, that verdict (one rule, computed
    once, from the truth, in sim_ode/episode_metrics); for older logs the rule below. Either way, a missing or
    non-finite metric, or a second END event for the episode, is a failure with its reason."""
    if m.get("episode_incomplete"):
        return False, "the episode did not end (no END event in the log)"
    if m.get("conflicting_end_events"):
        return False, (f"conflicting END events: {m['conflicting_end_events']} for episode {m.get('episode')} "
                       f"(the node sends one; another publisher wrote the rest)")
    if m.get("invalid_metrics"):
        return False, f"the END event's metrics are missing or not finite: {', '.join(m['invalid_metrics'])}"
    if "verdict" in m:
        name = m.get("verdict_name", m["verdict"])
        if m.get("stopped"):
            return False, f"the simulator was stopped before the episode's end (verdict {name})"
        if m["paper_success"] and m["verdict"] not in (3, 4):
            return False, f"the END event contradicts itself: paper_success but verdict {name}"
        if not m["paper_success"]:
            return False, f"the simulator's verdict: {name}"
        return True, f"the simulator's verdict: {name}" + (", strict capture held" if m.get("strict_success") else "")
    if m["self_collisions"] > 0:
        return False, f"self-collision on {m['self_collisions']} steps"
    if m["min_obstacle_clearance_m"] <= 0:
        return False, "hit the obstacle"
    if m["time_to_capture_s"] is None:
        return False, "never entered the capture region"
    return True, "captured"


EXIT_SUCCESS, EXIT_EPISODE_FAILED, EXIT_TOOL_FAILED, EXIT_STRICT_WARNINGS = 0, 1, 2, 3
EXIT_HELP = """exit status: 0 the episode succeeded (or, for export/plot/compare, the job was done); 1 the episode
failed (collision, no capture, left the region, did not end, missing or non-finite metrics, conflicting END
events); 2 the tool itself failed (unreadable log, bad arguments, a write that failed); 3 with --strict, the
log had warnings."""


def main(argv=None):
    """What `python -m ffm.logtools.summary` does: the metrics table, summary.json, exit 1 when the episode failed."""
    ap = argparse.ArgumentParser(description=__doc__, epilog=EXIT_HELP,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("log")
    ap.add_argument("--json", help="write the metrics as JSON here (written atomically)")
    args = ap.parse_args(argv)
    log = flightlog.read_or_report(args.log, "logtools.summary")
    if log is None:
        return 2
    for w in log.warnings:
        print(f"warning: {w}", file=sys.stderr)
    m = metrics(log)
    print(table(m))
    if args.json:
        try:
            write_json(args.json, m)
        except WriteError as e:
            print(f"logtools.summary: {e}", file=sys.stderr)
            return EXIT_TOOL_FAILED
    ok, why = success(m)
    print(f"\nresult: {'SUCCESS' if ok else 'FAILURE'}: {why}")
    return EXIT_SUCCESS if ok else EXIT_EPISODE_FAILED


def write_json(path, obj):
    """Through ffm.fileio: whole or not at all, a device or a full disk is a WriteError naming the file."""
    atomic_write_json(path, obj)


if __name__ == "__main__":
    sys.exit(main())
