"""LCM fault injector for the flight loop: relays robot states (IN_STATE -> FFM_STATE) and joint commands
(IN_COMMAND -> FFM_COMMAND) between a simulator node and a flight runtime that were started on the side
channels, dropping, duplicating or reordering a chosen fraction of each, or freezing the states for a
while. Every injected fault is counted, and the counts are written as JSON on exit (SIGINT/SIGTERM), so
a test can hold the runtime's and the node's counters to them.

    python -m ffm.flight.fault_proxy --drop-states 0.05 --report faults.json [--seed 1] ...

Run it inside the flight's private network namespace (tools/netns_run.sh); ttl=0 is enforced.
"""
import argparse
import json
import random
import signal
import sys
import time

import lcm

URL = "udpm://239.255.76.67:7667?ttl=0"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--in-state", default="SIM_STATE", help="channel the node publishes states on (default SIM_STATE)")
    ap.add_argument("--in-command", default="RT_COMMAND", help="channel the runtime publishes commands on (default RT_COMMAND)")
    for what in ("states", "commands"):
        ap.add_argument(f"--drop-{what}", type=float, default=0.0, help=f"fraction of {what} dropped")
        ap.add_argument(f"--dup-{what}", type=float, default=0.0, help=f"fraction of {what} sent twice")
        ap.add_argument(f"--reorder-{what}", type=float, default=0.0, help=f"fraction of {what} held back and sent after the next one")
    ap.add_argument("--freeze-states-at", type=float, default=-1, help="seconds after the first state: stop relaying states ...")
    ap.add_argument("--freeze-seconds", type=float, default=0.0, help="... for this long (they are dropped, counted as frozen)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--report", required=True, help="write the injected-fault counts here (JSON) on exit")
    ap.add_argument("--lcm-url", default=URL)
    args = ap.parse_args()
    from ffm import lcmurl
    try:
        lcmurl.check(args.lcm_url)       # parsed, as the C side does (ffm_lcm_url.h): ttl=05 is not ttl=0
    except lcmurl.BadURL as e:
        sys.exit(f"lcm_fault_proxy: --lcm-url {args.lcm_url!r}: {e}")
    rng = random.Random(args.seed)
    lc = lcm.LCM(args.lcm_url)
    counts = {f"{k}_{w}": 0 for k in ("relayed", "dropped", "duplicated", "reordered") for w in ("states", "commands")}
    counts["frozen_states"] = 0
    held = {"states": None, "commands": None}
    t_first = [None]

    def relay(what, out_channel, data):
        counts[f"relayed_{what}"] += 1
        if what == "states":
            now = time.monotonic()
            if t_first[0] is None:
                t_first[0] = now
            if args.freeze_states_at >= 0 and args.freeze_states_at <= now - t_first[0] < args.freeze_states_at + args.freeze_seconds:
                counts["frozen_states"] += 1
                return
        r = rng.random()
        p_drop, p_dup, p_reo = (getattr(args, f"{k}_{what}") for k in ("drop", "dup", "reorder"))
        if r < p_drop:
            counts[f"dropped_{what}"] += 1
            return
        if held[what] is None and r < p_drop + p_reo:
            held[what] = data               # sent after the next one
            counts[f"reordered_{what}"] += 1
            return
        lc.publish(out_channel, data)
        if held[what] is not None:
            lc.publish(out_channel, held[what])
            held[what] = None
        if r >= 1.0 - p_dup:
            lc.publish(out_channel, data)
            counts[f"duplicated_{what}"] += 1

    def guarded(what, out_channel):
        def handler(channel, data):
            try:
                relay(what, out_channel, data)
            except Exception:  # noqa: BLE001 - an exception would surface as an opaque lcm error
                import traceback
                traceback.print_exc()
                raise
        return handler

    lc.subscribe(args.in_state, guarded("states", "FFM_STATE"))
    lc.subscribe(args.in_command, guarded("commands", "FFM_COMMAND"))
    # SIGINT/SIGTERM stay pending (blocked) and are polled: no handler can interrupt the LCM wait
    stop_signals = {signal.SIGINT, signal.SIGTERM}
    signal.pthread_sigmask(signal.SIG_BLOCK, stop_signals)
    while not (signal.sigpending() & stop_signals):
        lc.handle_timeout(50)
    with open(args.report, "w") as f:
        json.dump(counts, f, indent=1)


if __name__ == "__main__":
    main()
