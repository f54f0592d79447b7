#!/usr/bin/env bash
# Every write checked (issue 13): the C tools in runtime/ must fail non-zero, with a message, when their
# output cannot be written (/dev/full: every write fails with ENOSPC), and still exit 0 when it can.
set -u
B=${FL_BUILD:?FL_BUILD (the build dir) must be set}
[ -w /dev/full ] || { echo "test_write_errors: no /dev/full here" >&2; exit 1; }
fail() { echo "test_write_errors: FAIL: $*" >&2; exit 1; }
obs=$(printf '0.1%.0s,' $(seq 43)); obs=${obs%,}
expect_fail() {   # name, expected rc, command...
    local name=$1 want=$2; shift 2
    local err rc
    err=$("$@" 2>&1 >/dev/full); rc=$?
    [ "$rc" -eq "$want" ] || fail "$name > /dev/full: exit $rc, expected $want ($err)"
    grep -q "cannot write" <<<"$err" || fail "$name > /dev/full: no message ($err)"
}
expect_fail "ffm-act" 3 sh -c "printf '%s\n' '$obs' | '$B/bin/ffm-act'"
expect_fail "ffm-act (1000 lines)" 3 sh -c "yes '$obs' | head -1000 | '$B/bin/ffm-act'"
expect_fail "ffm-act --info" 3 "$B/bin/ffm-act" --info
expect_fail "ffm-act --help" 3 "$B/bin/ffm-act" --help
expect_fail "ffm-flight --help" 2 "$B/bin/ffm-flight" --help
expect_fail "ffm-flight --check" 2 "$B/bin/ffm-flight" --check
out=$(printf '%s\n' "$obs" | "$B/bin/ffm-act" 2>/dev/null) || fail "ffm-act to a pipe failed"
[ "$(wc -w <<<"$out")" -eq 6 ] || fail "ffm-act printed '$out'"
"$B/bin/ffm-flight" --check >/dev/null || fail "ffm-flight --check failed"
echo "test_write_errors: ok (ffm-act and ffm-flight fail with a message on /dev/full)"
