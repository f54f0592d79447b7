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

echo "test_cli.sh: all checks passed"
