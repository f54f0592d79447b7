#!/usr/bin/env bash
# Runs fuzz harnesses on a copy of the seed corpus and reports executions per harness.
#   tests/fuzz/run_fuzz.sh OUT_DIR LIMIT_OPTION HARNESS...   (LIMIT_OPTION: -runs=N or -max_total_time=S)
# Fails on the first finding, printing the end of its log and the reproducer's path.
set -u
out=$1; limit=$2; shift 2
here=$(dirname "$0")
mkdir -p "$out/artifacts"
for h in "$@"; do
  corpus=$here/corpus/${h#decode_}
  work=$out/work/$h
  rm -rf "$work" && mkdir -p "$work" && cp "$corpus"/* "$work"/
  if ! "$out/$h" "$limit" -print_final_stats=1 -artifact_prefix="$out/artifacts/$h-" "$work" > "$out/$h.log" 2>&1; then
    tail -40 "$out/$h.log"
    echo "fuzz: $h FOUND A BUG (reproducer in $out/artifacts/)"
    exit 1
  fi
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$out/$h.log")
  rss=$(sed -n 's/^stat::peak_rss_mb: *//p' "$out/$h.log")
  printf 'fuzz %-26s %10s executions, corpus %4s inputs, peak RSS %s MB, no finding\n' "$h" "$execs" "$(ls "$work" | wc -l)" "$rss"
done
