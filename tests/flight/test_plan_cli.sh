#!/usr/bin/env bash
# ffm-flight --controller plan --plan FILE: everything wrong with the option or the file is refused before
# anything starts (exit 2, one message naming the file and what is wrong in it, no LCM opened), and a good plan
# passes --check. Needs FL_BUILD (the make BUILD dir) and python3 (to write the plan files, zlib's CRC-32).
set -u
B=${FL_BUILD:?FL_BUILD (the build dir) must be set}
FLIGHT="$B/bin/ffm-flight"
WORK="$B/tests/plan_cli"
rm -rf "$WORK" && mkdir -p "$WORK"
fail() { echo "test_plan_cli: FAIL: $*" >&2; exit 1; }

# A valid 40-step plan from the paper's start (at rest, zero torque: the simulator's replay of it stays there),
# and variants; each written the way training/plan_file.py writes (%.17g, the crc32 of every byte before it).
python3 - "$WORK" <<'PY' || fail "cannot write the plan files"
import sys, zlib
work = sys.argv[1]

def plan(steps=40, tau4=0.0, lines=None):
    out = ["ffm-plan 1", "dt_s %.17g" % 0.025, "steps %d" % steps, "obstacle_radius_m %.17g" % 0.12,
           "start_joint_pos " + " ".join(["0"] * 6), "target_pos 0.80000000000000004 0 1.6000000000000001",
           "target_quat 0.70710678118654757 0 0.70710678118654757 0"]
    for k in range(steps if lines is None else lines):
        out.append("%d " % k + " ".join(["0", "0", "0", "%.17g" % (tau4 if k == 1 else 0.0), "0", "0"] + ["0"] * 12))
    return ("\n".join(out) + "\n").encode()

def signed(body):
    return body + b"crc32 %08x\n" % (zlib.crc32(body) & 0xFFFFFFFF)

def write(name, data):
    with open(f"{work}/{name}", "wb") as f:
        f.write(data)

write("good.plan", signed(plan()))
write("tau.plan", signed(plan(tau4=3.5)))                     # line 9: step 1's tau4 beyond 3 Nm
write("short.plan", signed(plan(steps=40, lines=39)))         # one step line missing
good = signed(plan())
write("corrupt.plan", good.replace(b"dt_s 0.025", b"dt_s 0.035", 1))   # the crc no longer matches
write("truncated.plan", good[: len(good) // 2])
write("big.plan", b"x" * (1048576 + 1))
PY

expect_refused() {   # name, expected message, arguments...
    local name=$1 want=$2; shift 2
    local out rc
    # memq://: nothing would leave the process even if it did start; timeout: a hang is a failure too
    out=$(timeout 10 "$FLIGHT" --lcm-url memq:// "$@" 2>&1); rc=$?
    [ "$rc" -eq 2 ] || fail "$name: exit $rc, expected 2: $out"
    grep -qF -- "$want" <<<"$out" || fail "$name: no message '$want' in: $out"
    [ "$(wc -l <<<"$out")" -eq 1 ] || fail "$name: more than one line (did it start?): $out"
}

expect_refused "no --plan" "ffm-flight: --controller plan needs --plan FILE" --controller plan
expect_refused "no --plan, --check" "needs --plan FILE" --controller plan --check
expect_refused "a missing file" "--plan $WORK/none.plan: cannot open it (No such file or directory)" \
    --controller plan --plan "$WORK/none.plan"
expect_refused "a directory" "--plan $WORK: cannot read it (Is a directory)" --controller plan --plan "$WORK"
expect_refused "a torque beyond its bound" \
    "--plan $WORK/tau.plan: line 9: step 1: tau4 = 3.5 exceeds the effort limit 3 Nm" --controller plan --plan "$WORK/tau.plan"
expect_refused "a step line missing" "--plan $WORK/short.plan: line 47: steps: the header says 40 step lines, the file has 39" \
    --controller plan --plan "$WORK/short.plan"
expect_refused "a corrupt file" "--plan $WORK/corrupt.plan: line 48: crc32: the file's bytes give" \
    --controller plan --plan "$WORK/corrupt.plan"
expect_refused "a truncated file" "does not end in a newline (truncated?)" --controller plan --plan "$WORK/truncated.plan"
expect_refused "a file beyond 1 MiB" "--plan $WORK/big.plan: larger than the 1048576 bytes a plan may have" \
    --controller plan --plan "$WORK/big.plan"
expect_refused "--check reads the plan too" "line 9: step 1: tau4" --controller plan --plan "$WORK/tau.plan" --check
expect_refused "--plan for hold-avoid" "--plan: controller hold-avoid flies no plan" \
    --controller hold-avoid --plan "$WORK/good.plan"
expect_refused "--plan for the default controller" "flies no plan (only --controller plan does)" --plan "$WORK/good.plan"
expect_refused "--obstacle-radius with plan" "controller plan takes the radius from its plan file" \
    --controller plan --plan "$WORK/good.plan" --obstacle-radius 0.1

# the good one passes the start-up checks, and --help lists the controller and the option
out=$("$FLIGHT" --controller plan --plan "$WORK/good.plan" --check 2>&1) || fail "a good plan fails --check: $out"
grep -q "controller plan and the compiled-in policy pass" <<<"$out" || fail "--check said: $out"
help=$("$FLIGHT" --help) || fail "--help failed"
grep -q "^ *plan  *a trajectory planned on the ground" <<<"$help" || fail "--help does not list plan"
grep -q "^  --plan FILE" <<<"$help" || fail "--help does not list --plan"
echo "test_plan_cli: ok (13 refusals before start, each naming the file and what is wrong; a good plan passes --check)"
