#!/usr/bin/env bash
# Soak of the real-time flight loop: episodes back to back for SOAK_SECONDS (default 1800), in a private
# network namespace, sampling the resident memory of the node and the runtime every SOAK_SAMPLE seconds;
# then a short lockstep flight of both under valgrind (leaks and memory errors). Used by `make soak`.
#   SOAK_SECONDS=1800 SOAK_DIR=runs/soak tools/soak.sh
set -euo pipefail
cd "$(dirname "$0")/.."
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
