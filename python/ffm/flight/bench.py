"""Flight-loop timing benchmark (issue 16), inside a private network namespace (run it through
tools/netns_run.sh; `make bench-flight` does). The same real-time flight (--ticks control steps) four
times: without and with --rt-priority (SCHED_FIFO + mlockall, runtime 50, node 49, lcm-logger 45), on the machine as it is
("idle": nothing of ours beside the flight) and under load (one CPU hog pinned to each core plus a memory
hog that keeps rewriting 256 MB). Each run reports the state -> command latency three ways: from
lcm-logger's receive timestamps (ffm.logtools.latency: independent of both programs), the runtime's own
(state received -> command published) and the node's (state published -> answer received); compute per
tick, tick jitter, deadline misses and slips of both sides. Then the table, the ratios (without / with
--rt-priority) and the wall time of one lockstep episode. Every number is measured in this run; the load
average at the start of each run is printed, since other work on the machine is not ours to stop.

    tools/netns_run.sh .venv/bin/python -m ffm.flight.bench [--ticks 1200] [--only idle|loaded]
"""
import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ffm import REPO
from ffm.logtools import flightlog, latency

BIN = Path(os.environ.get("FFM_BIN", REPO / "build" / "bin"))
URL = "udpm://239.255.76.67:7667?ttl=0"
HOG = "while True: pass"
MEM_HOG = ("import numpy as np\n"
           "a = np.zeros(256 * 2**20 // 8)\n"
           "while True:\n"
           "    a += 1.0\n")


def start_load():
    """One CPU hog pinned to each core, and a memory hog; each in its own process group."""
    procs = []
    for cpu in sorted(os.sched_getaffinity(0)):
        p = subprocess.Popen([sys.executable, "-c", HOG], start_new_session=True)
        os.sched_setaffinity(p.pid, {cpu})
        procs.append(p)
    procs.append(subprocess.Popen([sys.executable, "-c", MEM_HOG], start_new_session=True))
    time.sleep(1.0)
    return procs


def stop(procs):
    for p in procs:
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        p.wait()


def one_flight(tmp: Path, name: str, ticks: int, rt: bool, budget_ms: float) -> dict:
    log_path = tmp / f"{name}.lcmlog"
    result = tmp / f"{name}.json"
    load = os.getloadavg()[0]
    # with --rt-priority the logger runs at SCHED_FIFO 45 too: its receive times are what the log measures
    logger = subprocess.Popen([*(["chrt", "-f", "45"] if rt else []), "lcm-logger", f"--lcm-url={URL}", "-f", str(log_path)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rt_args = ["--rt-priority", "50"] if rt else []
    runtime = subprocess.Popen([BIN / "ffm-flight", "--mode", "realtime", "--episodes", "1", "--quiet",
                                "--compute-budget-ms", str(budget_ms), *rt_args], stderr=subprocess.PIPE, text=True)
    time.sleep(0.5)
    node = subprocess.run([BIN / "ffsim-node", "--mode", "realtime", "--steps", str(ticks), "--quiet",
                           "--compute-budget-ms", str(budget_ms), "--result-json", result,
                           *(["--rt-priority", "49"] if rt else [])], capture_output=True, text=True)
    try:
        runtime.wait(20)
    except subprocess.TimeoutExpired:
        runtime.send_signal(signal.SIGTERM)
        runtime.wait(10)
    time.sleep(0.3)
    logger.send_signal(signal.SIGINT)
    logger.wait(10)
    warnings = [w for w in (node.stderr + runtime.stderr.read()).splitlines() if "warning" in w]
    log = flightlog.read(log_path)
    h = log.messages("FFM_HEALTH")[-1]
    end = json.loads(result.read_text())[0]
    return {"name": name, "load1": load, "warnings": warnings,
            "log": latency.state_to_command(log),
            "runtime": {k: getattr(h, k) for k in h.__slots__ if k != "utime"},
            "node": end}


def ms(us):
    return us / 1000.0


def table(rows):
    out = ["", "state -> command latency, ms (log: lcm-logger receive times; runtime: state received -> command published;",
           "node: state published -> answer received), deadline misses (node, budget), slips, compute p99.9 (runtime core; node step)", "",
           f"{'run':<10}{'load1':>6} | {'log p50':>8}{'p99':>8}{'p99.9':>8}{'max':>8} | {'rt p99':>8}{'p99.9':>8}{'max':>8} | "
           f"{'node p99':>8}{'p99.9':>8}{'max':>8} | {'miss':>5}{'unans':>6}{'slips r/n':>10} | {'cmp p99.9 us':>12}{'step p99.9':>11}"]
    for r in rows:
        lg, rt, nd = r["log"], r["runtime"], r["node"]
        out.append(f"{r['name']:<10}{r['load1']:6.1f} | {lg['p50_ms']:8.3f}{lg['p99_ms']:8.3f}{lg['p999_ms']:8.3f}{lg['max_ms']:8.2f} | "
                   f"{ms(rt['state_to_command_p99_us']):8.3f}{ms(rt['state_to_command_p999_us']):8.3f}{ms(rt['state_to_command_max_us']):8.2f} | "
                   f"{ms(nd['state_to_command_p99_us']):8.3f}{ms(nd['state_to_command_p999_us']):8.3f}{ms(nd['state_to_command_max_us']):8.2f} | "
                   f"{nd['deadline_misses']:5d}{lg['missing']:6d}{rt['cycle_slips']:>5d}/{nd['cycle_slips']:<4d} | "
                   f"{rt['compute_time_p999_us']:12.0f}{nd['step_compute_p999_us']:11.0f}")
    by = {r["name"]: r for r in rows}
    out.append("idle: no hogs of ours (load1 is the machine's 1-minute load average at the run's start: other work "
               "on it is not ours to stop); loaded: + one CPU hog per core and a 256 MB memory hog")
    for cond in ("idle", "loaded"):
        a, b = by.get(f"{cond}"), by.get(f"{cond}+rt")
        if not a or not b:
            continue
        def ratio(key):
            x, y = a["log"][key], b["log"][key]
            return f"{x / y:.1f}x" if y else "n/a"
        out.append(f"ratio {cond}: without / with --rt-priority, log latency p50 {ratio('p50_ms')}, p99 {ratio('p99_ms')}, "
                   f"p99.9 {ratio('p999_ms')}, max {ratio('max_ms')}")
    for r in rows:
        for w in r["warnings"]:
            out.append(f"{r['name']}: {w}")
    return "\n".join(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ticks", type=int, default=1200, help="real-time control steps per run (default 1200 = 30 s)")
    ap.add_argument("--budget-ms", type=float, default=5.0, help="the node's and runtime's compute budget (default 5)")
    ap.add_argument("--only", choices=("idle", "loaded"), help="one load condition only")
    ap.add_argument("--json", help="write every run's numbers here")
    args = ap.parse_args()
    if os.environ.get("FFM_IN_NETNS") != "1":
        sys.exit("bench_flight: run inside tools/netns_run.sh (LCM must not leave the host)")
    tmp = Path(tempfile.mkdtemp(prefix="ffm-bench-"))
    rows = []
    for cond in ("idle", "loaded"):
        if args.only and cond != args.only:
            continue
        load = start_load() if cond == "loaded" else []
        try:
            for rt in (False, True):
                name = cond + ("+rt" if rt else "")
                print(f"bench-flight: {name}: {args.ticks} ticks at 40 Hz ({args.ticks / 40:.0f} s) ...", file=sys.stderr, flush=True)
                rows.append(one_flight(tmp, name, args.ticks, rt, args.budget_ms))
        finally:
            stop(load)
    print(table(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1, default=str))

    runtime = subprocess.Popen([BIN / "ffm-flight", "--mode", "lockstep", "--episodes", "1", "--quiet"])
    time.sleep(0.3)
    t0 = time.perf_counter()
    subprocess.run([BIN / "ffsim-node", "--mode", "lockstep", "--quiet"], check=True, capture_output=True)
    wall = time.perf_counter() - t0
    runtime.wait(10)
    print(f"\nlockstep episode (400 steps, flight-default substep): {wall:.2f} s wall, {10.0 / wall:.1f}x real time")


if __name__ == "__main__":
    main()
