#!/usr/bin/env bash
# Soak of the real-time flight loop: episodes back to back for SOAK_SECONDS (default 1800), in a private
# network namespace, sampling the resident memory of the node and the runtime every SOAK_SAMPLE seconds;
# then a short lockstep flight of both under valgrind (leaks and memory errors). Used by `make soak`.
#   SOAK_SECONDS=1800 SOAK_DIR=runs/soak tools/soak.sh
set -euo pipefail
cd "$(dirname "$0")/.."

# make soak-rt (issue 16): SOAK_EPISODES real-time episodes of 400 steps back to back (360 = 144,000 control
# cycles, one hour at 40 Hz) under load (one CPU hog pinned to each core and a 256 MB memory hog) with
# --rt-priority on both programs (runtime 50, node 49). The hogs run at nice 19: SCHED_FIFO preempts every
# CFS task whatever its nice value, so for the flight programs a nice-19 hog is the same load (caches, memory
# bandwidth, kernel paths) as a nice-0 one, while the rest of the machine's work keeps its share. It counts deadline misses and slips of both sides,
# compute p99.9, state -> command latency, RSS at start and end. SOAK_LOAD=0: no hogs; SOAK_LOG=1: record
# flight.lcmlog too (about 0.5 MB per episode; the logger at SCHED_FIFO 45, else its own scheduling is what
# the log's times measure) and add the log's latency (ffm.logtools.latency).
#   SOAK_EPISODES=360 SOAK_DIR=runs/soak-rt tools/soak.sh
if [ -n "${SOAK_EPISODES:-}" ]; then
  BIN=${BIN:-build/bin}
  PY=${PY:-.venv/bin/python}
  SOAK_DIR=${SOAK_DIR:-runs/soak-rt-$(date +%Y%m%d-%H%M%S)}
  SOAK_SAMPLE=${SOAK_SAMPLE:-30}
  mkdir -p "$SOAK_DIR"
  echo "soak-rt: $SOAK_EPISODES real-time episodes ($((SOAK_EPISODES * 400)) control cycles), load ${SOAK_LOAD:-1}, --rt-priority -> $SOAK_DIR" >&2
  tools/netns_run.sh bash -c '
    set -u
    dir=$1; bin=$2; episodes=$3; sample=$4; load=$5; logit=$6; py=$7
    hogs=()
    if [ "$load" = 1 ]; then
      for cpu in $(seq 0 $(( $(nproc) - 1 ))); do setsid nice -n 19 taskset -c "$cpu" sh -c "while :; do :; done" & hogs+=($!); done
      setsid nice -n 19 "$py" -c "import numpy as np
a = np.zeros(256 * 2**20 // 8)
while True:
    a += 1.0" & hogs+=($!)
    fi
    cleanup() { for h in "${hogs[@]}"; do kill -KILL -- -"$h" 2>/dev/null || kill -KILL "$h" 2>/dev/null; done; }
    trap cleanup EXIT
    logger=
    if [ "$logit" = 1 ]; then chrt -f 45 lcm-logger --lcm-url="udpm://239.255.76.67:7667?ttl=0" -f "$dir/flight.lcmlog" >/dev/null 2>&1 & logger=$!; fi
    "$bin/ffm-flight" --mode realtime --episodes "$episodes" --rt-priority 50 2>"$dir/runtime.out" & rt=$!
    sleep 1
    "$bin/ffsim-node" --mode realtime --episodes "$episodes" --rt-priority 49 --quiet --result-json "$dir/episodes.json" 2>"$dir/node.out" & node=$!
    echo "t_s,node_rss_kb,runtime_rss_kb,load1" > "$dir/rss.csv"
    t0=$(date +%s)
    while kill -0 $node 2>/dev/null; do
      echo "$(( $(date +%s) - t0 )),$(awk "/VmRSS/{print \$2}" /proc/$node/status 2>/dev/null),$(awk "/VmRSS/{print \$2}" /proc/$rt/status 2>/dev/null),$(cut -d" " -f1 /proc/loadavg)" >> "$dir/rss.csv"
      sleep "$sample"
    done
    wait $node; node_rc=$?
    for _ in $(seq 50); do kill -0 $rt 2>/dev/null || break; sleep 0.1; done
    kill -TERM $rt 2>/dev/null; wait $rt
    if [ -n "$logger" ]; then sleep 0.3; kill -INT $logger; wait $logger; fi
    exit $node_rc' soak-rt "$SOAK_DIR" "$BIN" "$SOAK_EPISODES" "$SOAK_SAMPLE" "${SOAK_LOAD:-1}" "${SOAK_LOG:-0}" "$PY"
  "$PY" - "$SOAK_DIR" <<'PYEOF' | tee "$SOAK_DIR/result.txt"
import csv, json, re, sys
from pathlib import Path
d = Path(sys.argv[1])
eps = json.loads((d / "episodes.json").read_text())
rows = [r for r in csv.DictReader(open(d / "rss.csv")) if r["node_rss_kb"] and r["runtime_rss_kb"]]
rt = (d / "runtime.out").read_text()
def grab(label):
    m = re.search(r"^  " + re.escape(label) + r"\s+(.*)$", rt, re.M)
    return m.group(1) if m else "?"
steps = sum(e["steps"] for e in eps)
print(f"soak-rt: {len(eps)} episodes, {steps} control cycles, verdicts " +
      ", ".join(f"{v} {sum(1 for e in eps if e['verdict_name'] == v)}" for v in sorted({e['verdict_name'] for e in eps})))
print(f"node: {sum(e['deadline_misses'] for e in eps)} deadline misses (budget {eps[0]['compute_budget_us'] / 1000:g} ms), "
      f"{sum(e['cycle_slips'] for e in eps)} slips, {sum(e['command_timeouts'] for e in eps)} command timeouts; "
      f"worst episode: state->command p99.9 {max(e['state_to_command_p999_us'] for e in eps):.0f} us, max {max(e['state_to_command_max_us'] for e in eps):.0f} us; "
      f"step compute p99.9 {max(e['step_compute_p999_us'] for e in eps):.0f} us; release jitter max {max(e['release_jitter_max_us'] for e in eps):.0f} us")
print(f"runtime: ticks {grab('ticks')}; cycle slips {grab('cycle slips')}; deadline misses {grab('deadline misses')}")
print(f"runtime: compute {grab('compute time')}; {grab('compute percentiles')}; state -> command {grab('state -> command')}")
print(f"runtime: stale ticks {grab('stale ticks')}; safe mode {grab('safe mode')}")
if rows:
    print(f"RSS kB (node, runtime): start {rows[0]['node_rss_kb']}, {rows[0]['runtime_rss_kb']} (t {rows[0]['t_s']} s); "
          f"end {rows[-1]['node_rss_kb']}, {rows[-1]['runtime_rss_kb']} (t {rows[-1]['t_s']} s)")
    loads = sorted(float(r["load1"]) for r in rows if r.get("load1"))
    if loads:
        print(f"load average (1 min) over the run: min {loads[0]:.2f}, median {loads[len(loads) // 2]:.2f}, max {loads[-1]:.2f}")
if (d / "flight.lcmlog").exists():
    from ffm.logtools import flightlog, latency
    print(latency.line(latency.state_to_command(flightlog.read(d / "flight.lcmlog"))))
PYEOF
  exit 0
fi
SOAK_SECONDS=${SOAK_SECONDS:-1800}
SOAK_SAMPLE=${SOAK_SAMPLE:-30}
SOAK_DIR=${SOAK_DIR:-runs/soak-$(date +%Y%m%d-%H%M%S)}
BIN=${BIN:-build/bin}
mkdir -p "$SOAK_DIR"
echo "soak: ${SOAK_SECONDS} s of real-time episodes -> $SOAK_DIR" >&2
tools/netns_run.sh bash -c '
  set -u
  dir=$1; bin=$2; seconds=$3; sample=$4
  "$bin/ffm-flight" --mode realtime 2>"$dir/runtime.out" & rt=$!
  sleep 0.5
  "$bin/ffsim-node" --mode realtime --episodes 0 --quiet 2>"$dir/node.out" & node=$!
  echo "t_s,node_rss_kb,runtime_rss_kb" > "$dir/rss.csv"
  t0=$(date +%s)
  while :; do
    now=$(( $(date +%s) - t0 ))
    echo "$now,$(awk "/VmRSS/{print \$2}" /proc/$node/status),$(awk "/VmRSS/{print \$2}" /proc/$rt/status)" >> "$dir/rss.csv"
    [ "$now" -ge "$seconds" ] && break
    sleep "$sample"
  done
  kill -TERM $node; wait $node
  kill -TERM $rt; wait $rt' soak "$SOAK_DIR" "$BIN" "$SOAK_SECONDS" "$SOAK_SAMPLE"

episodes=$(grep -c "done:" "$SOAK_DIR/node.out" || true)
first=$(sed -n 2p "$SOAK_DIR/rss.csv"); last=$(tail -1 "$SOAK_DIR/rss.csv")
echo "soak: $episodes episodes; RSS (t, node kB, runtime kB) first $first, last $last" | tee "$SOAK_DIR/result.txt"
grep -E "cycle slips|safe mode|stale ticks|ticks  " "$SOAK_DIR/runtime.out" | tee -a "$SOAK_DIR/result.txt"
tail -1 "$SOAK_DIR/node.out" | tee -a "$SOAK_DIR/result.txt"

echo "soak: one lockstep episode of node and runtime under valgrind" >&2
tools/netns_run.sh bash -c '
  dir=$1; bin=$2
  VG="valgrind --leak-check=full --errors-for-leak-kinds=definite --error-exitcode=9 --suppressions=tools/valgrind-lcm.supp"
  $VG --log-file="$dir/valgrind-runtime.txt" "$bin/ffm-flight" --episodes 1 --quiet & rt=$!
  sleep 2
  $VG --log-file="$dir/valgrind-node.txt" "$bin/ffsim-node" --episodes 1 --substep 1e-3 --steps 120 --quiet
  node_rc=$?; wait $rt; rt_rc=$?
  echo "valgrind: node exit $node_rc, runtime exit $rt_rc (9 = a definite leak or a memory error)"
  [ $node_rc -eq 0 ] && [ $rt_rc -eq 0 ]' valgrind "$SOAK_DIR" "$BIN" | tee -a "$SOAK_DIR/result.txt"
grep -h "definitely lost\|ERROR SUMMARY" "$SOAK_DIR"/valgrind-*.txt | tee -a "$SOAK_DIR/result.txt"
