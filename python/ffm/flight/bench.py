"""Flight-loop benchmark, inside a private network namespace (run it through tools/netns_run.sh; `make
bench-flight` does). Real time for N ticks: the runtime's tick-period deviation (p50, p99, max), the
state-to-command latency over LCM (p50, p99), cycle slips on both sides; then the wall time of one
lockstep episode. Everything is measured in this one run.

    tools/netns_run.sh .venv/bin/python -m ffm.flight.bench [--ticks 2000]
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[3]
from ffm.logtools import flightlog  # noqa: E402

BIN = Path(os.environ.get("FFM_BIN", REPO / "build" / "bin"))
URL = "udpm://239.255.76.67:7667?ttl=0"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ticks", type=int, default=2000, help="real-time control steps (default 2000 = 50 s)")
    args = ap.parse_args()
    if os.environ.get("FFM_IN_NETNS") != "1":
        sys.exit("bench_flight: run inside tools/netns_run.sh (LCM must not leave the host)")
    tmp = Path(tempfile.mkdtemp(prefix="ffm-bench-"))
    log_path = tmp / "bench.lcmlog"
    logger = subprocess.Popen(["lcm-logger", f"--lcm-url={URL}", "-f", str(log_path)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    runtime = subprocess.Popen([BIN / "ffm-flight", "--mode", "realtime", "--quiet"])
    time.sleep(0.5)
    print(f"real time: {args.ticks} ticks at 40 Hz ({args.ticks / 40:.0f} s) ...", file=sys.stderr, flush=True)
    node = subprocess.run([BIN / "ffsim-node", "--mode", "realtime", "--steps", str(args.ticks), "--quiet"], capture_output=True, text=True)
    runtime.send_signal(15)
    runtime.wait(10)
    time.sleep(0.3)
    logger.send_signal(2)
    logger.wait(10)
    log = flightlog.read(log_path)
    health = log.messages("FFM_HEALTH")[-1]
    states = {(s.episode, s.seq): s.utime for s in log.messages("FFM_STATE")}
    lat = np.array([c.utime - states[(c.episode, c.state_seq)] for c in log.messages("FFM_COMMAND")
                    if (c.episode, c.state_seq) in states]) / 1000.0
    node_slips = node.stderr.strip().splitlines()[-1] if node.stderr.strip() else ""
    print(f"\nflight loop, real time, {health.ticks} runtime ticks")
    print(f"  tick period deviation   p50 {health.tick_jitter_p50_us:6.0f} us   p99 {health.tick_jitter_p99_us:6.0f} us   max {health.tick_jitter_max_us:6.0f} us   (period 25000 us)")
    print(f"  state -> command (LCM)  p50 {np.percentile(lat, 50):6.3f} ms   p99 {np.percentile(lat, 99):6.3f} ms   over {lat.size} commands")
    print(f"  compute per tick        p99 {health.compute_time_p99_us:6.0f} us   max {health.compute_time_max_us:6.1f} us")
    print(f"  cycle slips             runtime {health.cycle_slips}; node: {node_slips}")

    t0 = time.perf_counter()
    runtime = subprocess.Popen([BIN / "ffm-flight", "--mode", "lockstep", "--episodes", "1", "--quiet"])
    time.sleep(0.3)
    t0 = time.perf_counter()
    subprocess.run([BIN / "ffsim-node", "--mode", "lockstep", "--quiet"], check=True)
    wall = time.perf_counter() - t0
    runtime.wait(10)
    print(f"\nlockstep episode (400 steps, flight-default substep): {wall:.2f} s wall, {10.0 / wall:.1f}x real time")


if __name__ == "__main__":
    main()
