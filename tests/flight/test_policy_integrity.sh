#!/usr/bin/env bash
# Fail fast (issue 13): a policy header whose weights no longer match its CRC-32 must not fly. Copies the
# build's default policy header into a scratch build dir, alters one weight literal, and checks that
#   1. make flight-policy refuses to build a flight runtime from it (exit non-zero, a message), and
#   2. an ffm-flight with it compiled in refuses to start (exit 3, a message, before any LCM is opened),
#      for every controller, and --check says so too;
# and that the unaltered header passes (so the test can fail). Needs FL_BUILD (the make BUILD dir).
set -u
B=${FL_BUILD:?FL_BUILD (the build dir) must be set}
SRC=$(ls "$B"/gen/default_policy.h runtime/policy/default_policy.h 2>/dev/null | head -1)
[ -n "$SRC" ] || { echo "test_policy_integrity: no default policy header found" >&2; exit 1; }
WORK="$B/tests/policy_integrity"
rm -rf "$WORK" && mkdir -p "$WORK"
fail() { echo "test_policy_integrity: FAIL: $*" >&2; exit 1; }

# the first float literal of ffm_policy_w1, one digit changed
line=$(grep -n 'ffm_policy_w1\[' "$SRC" | head -1 | cut -d: -f1)
[ -n "$line" ] || fail "no ffm_policy_w1 in $SRC"
awk -v n=$((line + 1)) 'NR == n && !done { if (sub(/[0-9]\./, "7.")) done = 1 } { print }' "$SRC" > "$WORK/corrupt_policy.h"
cmp -s "$SRC" "$WORK/corrupt_policy.h" && fail "could not alter a weight in $SRC"
cp "$SRC" "$WORK/intact_policy.h"

# 1. the build refuses it; the intact copy builds and passes --check
if make -s BUILD="$B" flight-policy POLICY_HEADER="$WORK/corrupt_policy.h" > "$WORK/make.out" 2>&1; then
    fail "make flight-policy built a runtime from a header with a bad CRC"
fi
grep -q "fails the start-up checks" "$WORK/make.out" || fail "make flight-policy said no reason: $(cat "$WORK/make.out")"
[ ! -e "$B/policy/corrupt_policy/ffm-flight" ] || fail "a runtime with the bad header was left behind"
make -s BUILD="$B" flight-policy POLICY_HEADER="$WORK/intact_policy.h" > "$WORK/make_ok.out" 2>&1 || fail "intact header: $(cat "$WORK/make_ok.out")"
"$B/policy/intact_policy/ffm-flight" --check > /dev/null || fail "the intact header fails --check"

# 2. a runtime linked with it anyway (what the check in make guards against) refuses to start
cp "$B/policy/intact_policy/policy.o" "$WORK/intact.o"
cc -O0 -std=c99 -Iruntime/core -DFFM_POLICY_HEADER="\"$(realpath "$WORK/corrupt_policy.h")\"" -c runtime/core/ffm_policy_compiled.c -o "$WORK/corrupt.o" || fail "cannot compile the altered header"
mk() { make -s BUILD="$B" --no-print-directory -f Makefile -f - print-var <<MK
print-var:
	@echo \$($1)
MK
}
objs=$(mk 'FL_APP_OBJS) $(FL_CORE_OBJS) $(FL_LCM_OBJS')
libs=$(mk 'LCM_LIBS')
flags=$(mk 'CFLAGS) $(LDFLAGS')
[ -n "$objs" ] || fail "cannot list the flight objects"
# shellcheck disable=SC2086
cc $flags $objs "$WORK/corrupt.o" $libs -lm -o "$WORK/ffm-flight-corrupt" 2>"$WORK/link.err" || fail "cannot link: $(cat "$WORK/link.err")"
for ctl in mlp pd-ik resolved-rate; do
    # memq://: nothing would leave the process even if it did start; timeout: a hang is a failure too
    timeout 10 "$WORK/ffm-flight-corrupt" --controller "$ctl" --lcm-url memq:// > "$WORK/run.out" 2>&1
    rc=$?
    [ "$rc" -eq 3 ] || fail "controller $ctl: exit $rc with a bad CRC, expected 3: $(cat "$WORK/run.out")"
    grep -q "integrity check" "$WORK/run.out" || fail "controller $ctl: no message: $(cat "$WORK/run.out")"
    grep -q "SAFE -> SAFE: start" "$WORK/run.out" && fail "controller $ctl: published a start event before refusing"
done
timeout 10 "$WORK/ffm-flight-corrupt" --check > /dev/null 2>&1; rc=$?
[ "$rc" -eq 3 ] || fail "--check: exit $rc with a bad CRC, expected 3"
echo "test_policy_integrity: ok (bad CRC refused by make flight-policy and by ffm-flight for mlp, pd-ik, resolved-rate)"
