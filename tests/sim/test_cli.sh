#!/usr/bin/env bash
# Hostile and unlucky inputs to the simulator's command-line tools (issue 13): verdict-gen accepts only
# its known keys and finite numbers (no text of the config reaches the generated header); ffsim-rollout
# checks every write and number, refuses a target that is not a regular file, leaves no partial file,
# and names the field of a bad scenario. Each case must fail non-zero with a message, or pass.
set -euo pipefail
BIN=${BIN:-build/bin}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "test_cli.sh: FAIL: $*" >&2; exit 1; }
# expect_fail WHAT PATTERN CMD...: CMD must exit non-zero with PATTERN (grep -E) on stderr
expect_fail() {
  local what=$1 pattern=$2; shift 2
  if "$@" >"$tmp/out" 2>"$tmp/err"; then fail "$what: exited 0"; fi
  grep -Eq -- "$pattern" "$tmp/err" || { cat "$tmp/err" >&2; fail "$what: message does not match '$pattern'"; }
}

# --- verdict-gen
good=sim_ode/verdict.conf
"$BIN/verdict-gen" "$good" "$tmp/v.h"
grep -q '^#define FFSIM_VERDICT_STRICT_HOLD_S 1 ' "$tmp/v.h" || fail "verdict-gen: header"
bad() {  # bad NAME PATTERN: $tmp/NAME.conf must be refused, and no header written
  expect_fail "verdict-gen $1" "$2" "$BIN/verdict-gen" "$tmp/$1.conf" "$tmp/$1.h"
  [ ! -e "$tmp/$1.h" ] && [ ! -e "$tmp/$1.h.partial" ] || fail "verdict-gen $1: wrote a header"
}
sed 's/^strict_hold_s .*/strict_hold_s = 1.0 \\/' "$good" >"$tmp/splice.conf"; printf '#include "/etc/passwd"\n' >>"$tmp/splice.conf"
bad splice "strict_hold_s needs one number"
sed 's/^strict_d_m .*/strict_d_m = 0.05); system("id"/' "$good" >"$tmp/code.conf"; bad code "strict_d_m needs one number"
sed 's/^strict_d_m .*/strict_d_m = nan/' "$good" >"$tmp/nan.conf"; bad nan "strict_d_m needs one"
sed 's/^strict_d_m .*/strict_d_m = 1e999/' "$good" >"$tmp/inf.conf"; bad inf "strict_d_m needs one finite number"
sed 's/^capture_d0_m .*/capture_d0_m = -0.2/' "$good" >"$tmp/neg.conf"; bad neg "capture_d0_m must be in"
sed 's/^strict_hold_s .*/strict_hold_s = 1 2/' "$good" >"$tmp/two.conf"; bad two "strict_hold_s needs one number"
grep -v '^strict_theta_deg' "$good" >"$tmp/missing.conf"; bad missing "strict_theta_deg is missing"
{ cat "$good"; echo "strict_d_m = 0.04"; } >"$tmp/twice.conf"; bad twice "strict_d_m is given twice"
{ cat "$good"; echo "FFSIM_X = 1"; } >"$tmp/unknown.conf"; bad unknown "unknown key 'FFSIM_X'"
mkdir "$tmp/dir.conf"; bad dir "not a readable regular file"

# --- ffsim-rollout: every write checked
R="$BIN/ffsim-rollout"
{ echo u1,u2,u3,u4,u5,u6; for i in $(seq 40); do echo 1,0,0,0,0,0; done; } >"$tmp/u.csv"
"$R" --torques "$tmp/u.csv" --out "$tmp/ok.csv"
[ "$(wc -l <"$tmp/ok.csv")" = 42 ] && [ ! -e "$tmp/ok.csv.partial" ] || fail "rollout --out: 42 lines, no partial"
"$R" --torques "$tmp/u.csv" | cmp -s - "$tmp/ok.csv" || fail "rollout: stdout differs from --out"
expect_fail "rollout > /dev/full" "cannot write the trajectory to stdout: No space left" sh -c '"$0" --torques "$1" >/dev/full' "$R" "$tmp/u.csv"
mknod "$tmp/null" c 1 3
expect_fail "rollout --out device" "not a regular file: refusing" "$R" --torques "$tmp/u.csv" --out "$tmp/null"
[ -c "$tmp/null" ] && [ ! -e "$tmp/null.partial" ] || fail "rollout --out device: the device was replaced or a partial left"
mkdir "$tmp/adir"
expect_fail "rollout --out directory" "not a regular file" "$R" --torques "$tmp/u.csv" --out "$tmp/adir"
ln -s "$tmp/ok.csv" "$tmp/link.csv"
expect_fail "rollout --out symlink" "not a regular file" "$R" --torques "$tmp/u.csv" --out "$tmp/link.csv"
mknod "$tmp/p.csv.partial" c 1 3
expect_fail "rollout --out, partial is a device" "p.csv.partial exists and is not a regular file" "$R" --torques "$tmp/u.csv" --out "$tmp/p.csv"
# a write that fails half way (file size limit: EFBIG): non-zero, no partial, the old file intact
echo old >"$tmp/big.csv"
expect_fail "rollout --out, write fails" "cannot write .*big.csv \\(write\\): File too large" \
  bash -c 'trap "" XFSZ; ulimit -f 4; exec "$0" --torques "$1" --out "$2"' "$R" "$tmp/u.csv" "$tmp/big.csv"
[ "$(cat "$tmp/big.csv")" = old ] && [ ! -e "$tmp/big.csv.partial" ] || fail "rollout: failed write left a partial or changed the target"

# --- every number strictly
for args in "--reference abc" "--reference 0" "--reference -1" "--reference 1e-3x" "--substep abc" "--substep 1e-2" \
            "--substep 0" "--seed abc" "--seed -1" "--seed 1.5" "--seed 99999999999999999999999"; do
  set -- $args
  expect_fail "rollout $args" "^ffsim-rollout: $1 " "$R" --torques "$tmp/u.csv" "$@"
done
"$R" --torques "$tmp/u.csv" --reference 1e-3 --out "$tmp/ref.csv" || fail "rollout --reference 1e-3"

# --- scenarios: a directory, and bad values, each named
expect_fail "rollout --scenario DIR" "scenario file $tmp/adir is not a regular file" "$R" --torques "$tmp/u.csv" --scenario "$tmp/adir"
expect_fail "node --scenario DIR" "scenario file $tmp/adir is not a regular file" "$BIN/ffsim-node" --scenario "$tmp/adir"
expect_fail "rollout --scenario missing" "cannot read scenario file $tmp/nope" "$R" --torques "$tmp/u.csv" --scenario "$tmp/nope"
scen() {  # scen NAME PATTERN LINE...: the paper scenario with LINE(s) replacing its keys must be refused
  local name=$1 pattern=$2; shift 2
  cp sim_ode/scenarios/paper.scenario "$tmp/$name.scenario"
  for l in "$@"; do
    local k=${l%% *}
    sed -i "/^$k /d" "$tmp/$name.scenario"
    echo "$l" >>"$tmp/$name.scenario"
  done
  expect_fail "scenario $name" "$pattern" "$R" --torques "$tmp/u.csv" --scenario "$tmp/$name.scenario"
  expect_fail "node scenario $name" "$pattern" "$BIN/ffsim-node" --scenario "$tmp/$name.scenario"
}
scen in_base "target_pos: the target sphere .* overlaps the base" "target_pos = 0 0 0"
scen near_base "target_pos: the target sphere .* overlaps the base" "target_pos = 0.4 0 0.3"
scen obstacle_in_base "obstacle_pos: the obstacle sphere .* overlaps the base" "obstacle_pos = 0 0.45 0"
scen in_obstacle "target_pos: the target sphere overlaps the obstacle" "target_pos = 1.5 0 1.05"
scen nan "target_pos z: 'nan' is not a finite number|target_pos: 'nan' is not a finite number" "target_pos = 0.8 0 nan"
scen inf "obstacle_radius: 'inf' is not a finite number" "obstacle_radius = inf"
scen far "obstacle_pos must be within 100 m" "obstacle_pos = 1e6 0 0"
scen drift "target_lin_vel must be at most 1 m/s" "target_lin_vel = 100 0 0"
scen tumble "target_ang_vel must be at most 2 pi rad/s" "target_ang_vel = 0 0 1e9"
scen radius "target_radius must be in \\(0, 10\\) m" "target_radius = 50"
scen quat "target_quat must be" "target_quat = 0 0 0 0"
scen joints "initial_joint_pos\\[2\\] must be finite" "initial_joint_pos = 0 0 1e9 0 0 0"
scen count "target_pos needs 3 numbers" "target_pos = 0.8 0"
printf '# nothing\n' >"$tmp/empty.scenario"
expect_fail "scenario empty" "no 'key = values' line" "$R" --torques "$tmp/u.csv" --scenario "$tmp/empty.scenario"
{ cat sim_ode/scenarios/paper.scenario; echo "target_pos = 0.8 0 1.6"; } >"$tmp/twice.scenario"
expect_fail "scenario key twice" "target_pos is given twice" "$R" --torques "$tmp/u.csv" --scenario "$tmp/twice.scenario"
"$R" --torques "$tmp/u.csv" --scenario sim_ode/scenarios/paper.scenario --out "$tmp/paper.csv" || fail "the paper scenario"
cmp -s "$tmp/paper.csv" "$tmp/ok.csv" || fail "the paper scenario file differs from the built-in default"

echo "test_cli.sh: all checks passed"
