#!/usr/bin/env bash
# check-bits: builds the fp32 core + the compiled-in policy + tests/runtime/bits_main.c with every compiler,
# optimisation level and target of the matrix, runs each (ARM under qemu-user) over the same recorded
# states and prints one hash of all torque bits per build. Every build of the matrix must print the same
# hash. The pragma- build drops -ffp-contract=off and relies on the core's #pragma STDC FP_CONTRACT OFF
# (clang honours it, GCC does not). The "control" builds drop -ffp-contract=off on purpose, to show which flag keeps the bits: they are
# printed, not required to agree.
#   check_bits.sh OUT_DIR POLICY_HEADER STATES.f64 N [quick]
# quick: gcc -O0 against clang -O3 -march=native only (what `make test` runs), plus one control that must
# differ: the proof that these inputs and this hash see a contracted multiply-add.
set -uo pipefail
out=$1 policy=$2 states=$3 n=$4 mode=${5:-full}
core=runtime/core
src="tests/runtime/bits_main.c $core/ffm_obs.c $core/ffm_mlp.c $core/ffm_mlp_q8.c $core/ffm_crc32.c $core/ffm_policy.c $core/ffm_policy_compiled.c"
# What the integrator keeps (runtime/README.md): strict C99 and no contraction.
base="-std=c99 -pedantic -Wall -Wextra -Werror -ffp-contract=off -D_POSIX_C_SOURCE=200809L -I$core '-DFFM_POLICY_HEADER=\"$(realpath "$policy")\"'"
mkdir -p "$out"

# name | compiler | flags | runner   (flags are added to $base unless the name starts with control-)
matrix_full=(
  "x86_64-gcc-O0|gcc|-O0|"
  "x86_64-gcc-O2|gcc|-O2|"
  "x86_64-gcc-O3|gcc|-O3|"
  "x86_64-gcc-O3-native|gcc|-O3 -march=native|"
  "x86_64-gcc-O2-avx2-fma|gcc|-O2 -mavx2 -mfma|"
  "x86_64-clang-O0|clang|-O0|"
  "x86_64-clang-O2|clang|-O2|"
  "x86_64-clang-O3|clang|-O3|"
  "x86_64-clang-O3-native|clang|-O3 -march=native|"
  "pragma-x86_64-clang-O3-native|clang|-O3 -march=native|"
  "x86_64-clang-O2-avx2-fma|clang|-O2 -mavx2 -mfma|"
  "armhf-gcc-O0|arm-linux-gnueabihf-gcc|-O0 -static|qemu-arm"
  "armhf-gcc-O2|arm-linux-gnueabihf-gcc|-O2 -static|qemu-arm"
  "armhf-gcc-O3|arm-linux-gnueabihf-gcc|-O3 -static|qemu-arm"
  "armhf-gcc-O3-neon-vfpv4|arm-linux-gnueabihf-gcc|-O3 -mfpu=neon-vfpv4 -static|qemu-arm"
  "armhf-clang-O0|clang --target=arm-linux-gnueabihf|-O0 -static|qemu-arm"
  "armhf-clang-O2|clang --target=arm-linux-gnueabihf|-O2 -static|qemu-arm"
  "armhf-clang-O3|clang --target=arm-linux-gnueabihf|-O3 -static|qemu-arm"
  "aarch64-gcc-O0|aarch64-linux-gnu-gcc|-O0 -static|qemu-aarch64"
  "aarch64-gcc-O2|aarch64-linux-gnu-gcc|-O2 -static|qemu-aarch64"
  "aarch64-gcc-O3|aarch64-linux-gnu-gcc|-O3 -static|qemu-aarch64"
  "aarch64-clang-O0|clang --target=aarch64-linux-gnu|-O0 -static|qemu-aarch64"
  "aarch64-clang-O2|clang --target=aarch64-linux-gnu|-O2 -static|qemu-aarch64"
  "aarch64-clang-O3|clang --target=aarch64-linux-gnu|-O3 -static|qemu-aarch64"
  "control-x86_64-clang-O3-native-contract-fast|clang|-O3 -march=native -ffp-contract=fast|"
  "control-x86_64-gcc-gnu99-O3-native|gcc|-std=gnu99 -O3 -march=native|"
  "control-aarch64-gcc-gnu99-O2|aarch64-linux-gnu-gcc|-std=gnu99 -O2 -static|qemu-aarch64"
)
matrix_quick=(
  "x86_64-gcc-O0|gcc|-O0|"
  "x86_64-clang-O3-native|clang|-O3 -march=native|"
  "control-x86_64-clang-O3-native-contract-fast|clang|-O3 -march=native -ffp-contract=fast|"
)
if [ "$mode" = quick ]; then matrix=("${matrix_quick[@]}"); else matrix=("${matrix_full[@]}"); fi

build_one() { # name cc flags runner -> writes $out/$name.hash (or .err)
  local name=$1 cc=$2 flags=$3 runner=$4 fl
  # control-*: without -ffp-contract=off (may differ); pragma-*: without it too, the core's STDC FP_CONTRACT
  # pragma alone must keep clang's bits (it is a matrix member).
  if [[ $name == control-* || $name == pragma-* ]]; then fl="${base/-ffp-contract=off/} $flags"; else fl="$base $flags"; fi
  command -v ${cc%% *} >/dev/null || { echo "SKIP ($cc missing)" > "$out/$name.hash"; return; }
  [ -z "$runner" ] || command -v "$runner" >/dev/null || { echo "SKIP ($runner missing)" > "$out/$name.hash"; return; }
  if ! eval "$cc $fl $src -o $out/$name -lm" 2> "$out/$name.err"; then echo "BUILD FAILED" > "$out/$name.hash"; return; fi
  $runner "$out/$name" "$states" "$n" > "$out/$name.hash" 2>> "$out/$name.err" || echo "RUN FAILED" > "$out/$name.hash"
}
export -f build_one; export out base src states n
printf '%s\n' "${matrix[@]}" | tr '|' '\n' | xargs -d '\n' -n 4 -P "$(nproc)" bash -c 'build_one "$0" "$1" "$2" "$3"'

ref="" fail=0 ndiff_ctl=0 nctl=0
printf '%-46s %s\n' "build" "hash of $n x 6 torques + faults"
for row in "${matrix[@]}"; do
  name=${row%%|*} h=$(cat "$out/$name.hash")
  printf '%-46s %s\n' "$name" "$h"
  case "$h" in SKIP*) continue;; *FAILED*) cat "$out/$name.err"; fail=1; continue;; esac
  h=${h%% *}
  if [[ $name == control-* ]]; then nctl=$((nctl + 1)); [ "$h" = "$ref" ] || ndiff_ctl=$((ndiff_ctl + 1)); continue; fi
  if [ -z "$ref" ]; then ref=$h; elif [ "$h" != "$ref" ]; then fail=1; fi
done
if [ $fail -ne 0 ]; then echo "check-bits: FAIL: the builds above do not all agree"; exit 1; fi
if [ "$mode" = quick ] && [ "$ndiff_ctl" -eq 0 ]; then
  echo "check-bits: FAIL: the contracting control build agrees: these inputs cannot tell a fused multiply-add"; exit 1; fi
echo "check-bits: ok: every build of the matrix gives $ref on $n states ($ndiff_ctl of $nctl control builds without -ffp-contract=off differ, as expected)"
