#!/usr/bin/env bash
# One flight of the paper's scenario over LCM, in a private network namespace: lcm-logger, the simulator
# node and the flight runtime, then the result table. Used by `make run`.
#   MODE=realtime|lockstep NOISE=0|1 NOISE_FRAME=ee|inertial SEED=N CONTROLLER=mlp|pd-ik|resolved-rate
#   POLICY=path/to/header.h|checkpoint.pt (mlp only) RUN_DIR=dir tools/flight_run.sh
# Leaves flight.lcmlog, summary.json and the processes' output in RUN_DIR; exits 1 when the episode fails
# (collision or no capture), 2 when the flight could not run. Who flew is in the log: the runtime's start
# event ("start, controller NAME", summary.json's first mode transition) and health's policy_hash.
set -euo pipefail
cd "$(dirname "$0")/.."
MODE=${MODE:-realtime}
NOISE=${NOISE:-0}
NOISE_FRAME=${NOISE_FRAME:-ee}
SEED=${SEED:-0}
POLICY=${POLICY:-}
CONTROLLER=${CONTROLLER:-mlp}
case "$CONTROLLER" in
  mlp) RUN_DIR=${RUN_DIR:-runs/flight-$(date +%Y%m%d-%H%M%S)-$MODE} ;;
  pd-ik|resolved-rate) RUN_DIR=${RUN_DIR:-runs/flight-$(date +%Y%m%d-%H%M%S)-$MODE-$CONTROLLER}
    [ -z "$POLICY" ] || { echo "flight_run: POLICY applies to CONTROLLER=mlp only, not '$CONTROLLER'" >&2; exit 2; } ;;
  *) echo "flight_run: CONTROLLER must be mlp, pd-ik or resolved-rate, got '$CONTROLLER'" >&2; exit 2;;
esac
BIN=${BIN:-build/bin}
PY=${PY:-.venv/bin/python}
URL="udpm://239.255.76.67:7667?ttl=0"

case "$MODE" in realtime|lockstep) ;; *) echo "flight_run: MODE must be realtime or lockstep, got '$MODE'" >&2; exit 2;; esac
case "$NOISE" in 0|1) ;; *) echo "flight_run: NOISE must be 0 or 1, got '$NOISE'" >&2; exit 2;; esac
case "$NOISE_FRAME" in ee|inertial) ;; *) echo "flight_run: NOISE_FRAME must be ee or inertial, got '$NOISE_FRAME'" >&2; exit 2;; esac
mkdir -p "$RUN_DIR"
[ -e "$RUN_DIR/flight.lcmlog" ] && { echo "flight_run: $RUN_DIR/flight.lcmlog exists; choose another RUN_DIR" >&2; exit 2; }

FLIGHT=$BIN/ffm-flight
if [ -n "$POLICY" ]; then
  [ -f "$POLICY" ] || { echo "flight_run: POLICY=$POLICY: no such file" >&2; exit 2; }
  header=$POLICY
  case "$POLICY" in
    *.pt) header=$RUN_DIR/policy.h
          "$PY" -m ffm.export.ffm_export "$POLICY" -o "$header" >&2 ;;
    *.h) ;;
    *) echo "flight_run: POLICY must be an exported header (.h) or a checkpoint (.pt), got '$POLICY'" >&2; exit 2;;
  esac
  FLIGHT=$(make -s flight-policy POLICY_HEADER="$header" | tail -1)
fi

echo "flight: $MODE, noise $NOISE, seed $SEED, controller $CONTROLLER, runtime $FLIGHT -> $RUN_DIR" >&2
tools/netns_run.sh bash -c '
  set -u
  url=$1; dir=$2; bin=$3; flight=$4; mode=$5; noise=$6; seed=$7; controller=$8; noise_frame=$9
  lcm-logger --lcm-url="$url" -f "$dir/flight.lcmlog" >"$dir/logger.out" 2>&1 & logger=$!
  sleep 0.3   # the logger subscribes before the runtime publishes its start event (it names the controller)
  "$flight" --controller "$controller" --mode "$mode" --episodes 1 --lcm-url "$url" 2>"$dir/runtime.out" & runtime=$!
  sleep 0.5   # the logger and the runtime subscribe before the first state
  "$bin/ffsim-node" --mode "$mode" --episodes 1 --noise "$noise" --noise-frame "$noise_frame" --seed "$seed" --lcm-url "$url" 2>"$dir/node.out"
  node_rc=$?
  for _ in $(seq 50); do kill -0 $runtime 2>/dev/null || break; sleep 0.1; done
  kill -TERM $runtime 2>/dev/null; wait $runtime
  # TERM, not INT: a process started with SIGINT ignored or blocked (a Ray worker, nohup) passes that on
  sleep 0.3; kill -TERM $logger; wait $logger
  exit $node_rc' flight "$URL" "$RUN_DIR" "$BIN" "$FLIGHT" "$MODE" "$NOISE" "$SEED" "$CONTROLLER" "$NOISE_FRAME" || { echo "flight_run: the flight did not complete; see $RUN_DIR/*.out" >&2; exit 2; }

tail -n 14 "$RUN_DIR/runtime.out" >&2
echo >&2
"$PY" -m ffm.logtools.summary "$RUN_DIR/flight.lcmlog" --json "$RUN_DIR/summary.json"
