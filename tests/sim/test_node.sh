#!/usr/bin/env bash
# ffsim-node against a hostile bus (issue 13), inside a private network namespace (tools/netns_run.sh):
# a stand-in runtime answers every state while flooding forged commands (state_seq 2^62 and 10^12 ahead,
# replays, wrong episodes, NaN, out of range) and a forged END. The simulator must apply only the
# runtime's torque, in lockstep every step must be answered (no lock-out: zero command timeouts), the
# node sends one END per episode, counts the rejections by reason, signals readiness on --ready-fd and
# writes its verdict to --result-json. Also: option and --result-json target checks.
set -euo pipefail
BIN=${BIN:-build/bin}
[ "${FFM_IN_NETNS:-}" = 1 ] || { echo "test_node.sh: run me through tools/netns_run.sh" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "test_node.sh: FAIL: $*" >&2; exit 1; }
json_get() { python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); print(d[int(sys.argv[2])][sys.argv[3]])' "$@"; }

fly() {  # fly MODE STEPS LABEL: node + hostile publisher; node stderr in $tmp/LABEL.err
  local mode=$1 steps=$2 label=$3
  mkfifo "$tmp/$label.ready"
  "$BIN/ffsim-node" --mode "$mode" --steps "$steps" --quiet --result-json "$tmp/$label.json" \
      --ready-fd 3 3>"$tmp/$label.ready" 2>"$tmp/$label.err" &
  local node=$!
  read -r -t 20 line <"$tmp/$label.ready" || fail "$label: no readiness line from ffsim-node"
  [ "$line" = ready ] || fail "$label: readiness line '$line'"
  "$BIN/test-node-publisher" --forge --torque 0.25 --timeout-s 60 >"$tmp/$label.pub" || { cat "$tmp/$label.pub" "$tmp/$label.err" >&2; fail "$label: publisher saw a torque it did not command, or not one END"; }
  wait "$node" || fail "$label: ffsim-node exited $?"
  cat "$tmp/$label.pub"
  tail -n 1 "$tmp/$label.err"
}

# lockstep: 40 steps answered despite the flood
fly lockstep 40 lock
grep -q "0 command timeouts" "$tmp/lock.err" || fail "lockstep: command timeouts (a forged command shut out the real ones)"
grep -Eq "from_future [1-9]" "$tmp/lock.err" || fail "lockstep: from_future rejections not counted"
for r in stale wrong_episode non_finite out_of_range; do
  grep -Eq "$r [1-9]" "$tmp/lock.err" || fail "lockstep: $r rejections not counted"
done
[ "$(json_get "$tmp/lock.json" 0 command_timeouts)" = 0 ] || fail "lockstep: result json command_timeouts"
[ "$(json_get "$tmp/lock.json" 0 steps)" = 40 ] || fail "lockstep: result json steps"
[ "$(json_get "$tmp/lock.json" 0 verdict_name)" = NO_CAPTURE ] || fail "lockstep: a forged END changed the verdict"
[ "$(json_get "$tmp/lock.json" 0 commands_rejected_from_future)" -ge 80 ] || fail "lockstep: from_future count in json"
python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); assert len(d) == 1 and d[0]["paper_success"] == 0' "$tmp/lock.json" \
  || fail "lockstep: result json"
[ ! -e "$tmp/lock.json.partial" ] || fail "lockstep: partial result left"

# real time: 40 steps (1 s); the 2^62 command must never be applied
fly realtime 40 rt
grep -Eq "from_future [1-9]" "$tmp/rt.err" || fail "realtime: from_future rejections not counted"

# three episodes against the flight runtime: three records in episode order, one valid array; the records
# live in the file, not in the node's memory (each END rewrites it atomically as the records so far + one)
"$BIN/ffm-flight" --mode lockstep --episodes 3 --quiet 2>"$tmp/multi-rt.err" & rt=$!
"$BIN/ffsim-node" --mode lockstep --episodes 3 --steps 30 --quiet --result-json "$tmp/multi.json" 2>"$tmp/multi.err" \
  || { cat "$tmp/multi.err" >&2; fail "three episodes: ffsim-node exited non-zero"; }
wait "$rt" || fail "three episodes: ffm-flight exited $?"
python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); assert [e["episode"] for e in d] == [0, 1, 2] and all(e["steps"] == 30 for e in d), d' \
  "$tmp/multi.json" || fail "three episodes: result json is not three records in order"
[ ! -e "$tmp/multi.json.partial" ] || fail "three episodes: partial result left"

# --result-json onto a device or a directory is refused before any work; bad options fail
mknod "$tmp/dev" c 1 3
if "$BIN/ffsim-node" --steps 1 --result-json "$tmp/dev" 2>"$tmp/e"; then fail "--result-json onto a device accepted"; fi
grep -q "not a regular file" "$tmp/e" || fail "--result-json device: message"
[ -c "$tmp/dev" ] || fail "--result-json: the device was replaced"
if "$BIN/ffsim-node" --steps 1 --result-json "$tmp" 2>/dev/null; then fail "--result-json onto a directory accepted"; fi
if "$BIN/ffsim-node" --steps 1 --ready-fd 97 2>"$tmp/e"; then fail "--ready-fd of a closed fd accepted"; fi
grep -q "ready-fd" "$tmp/e" || fail "--ready-fd: message"
if "$BIN/ffsim-node" --startup-timeout-s abc 2>/dev/null; then fail "--startup-timeout-s abc accepted"; fi
if "$BIN/ffsim-node" --substep -1 2>/dev/null; then fail "--substep -1 accepted"; fi
for url in 'udpm://239.255.76.67:7667?ttl=05' 'udpm://239.255.76.67:7667?ttl=1' 'udpm://239.255.76.67:7667?ttl=0&ttl=1'; do
  if "$BIN/ffsim-node" --steps 1 --lcm-url "$url" 2>/dev/null; then fail "--lcm-url $url accepted"; fi
done
echo "test_node.sh: all checks passed"
