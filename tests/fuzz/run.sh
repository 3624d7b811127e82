#!/usr/bin/env bash
# `make fuzz`: runs each libFuzzer target (BUILD/fuzz/fuzz_TARGET) for SECONDS,
# one after the other, on BUILD/corpus/TARGET (kept between runs, so each run
# goes on from the last) with tests/fuzz/corpus/TARGET as seeds. A finding
# is written to BUILD/crashes/TARGET/ and fails the run: reproduce it with
# `BUILD/fuzz/fuzz_TARGET FILE`, fix it and keep FILE in tests/fuzz/corpus/TARGET
# (named crash-WHAT). FUZZ_MERGE=1 merges what a run found that adds coverage
# into tests/fuzz/corpus (libFuzzer's -merge=1); by default the committed
# corpus stays the small seed set. Prints executions and seconds per target.
# Usage: tests/fuzz/run.sh BUILD SECONDS TARGET...
set -u
build=$1 seconds=$2
shift 2
found=0
printf '%-12s %12s %8s %10s  %s\n' target executions seconds exec/s result
for t in "$@"; do
  work="$build/corpus/$t" crashes="$build/crashes/$t" log="$build/fuzz-$t.log"
  mkdir -p "$work" "$crashes"
  start=$(date +%s)
  # -timeout: a single input running this long is a hang (a finding);
  # -rss_limit_mb: the same for memory. libFuzzer's leak check is on.
  "$build/fuzz/fuzz_$t" -max_total_time="$seconds" -timeout=25 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$crashes/" "$work" "tests/fuzz/corpus/$t" >"$log" 2>&1
  rc=$?
  took=$(($(date +%s) - start))
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
  runs=${runs:-0}
  result="ok (corpus $(ls "$work" | wc -l) inputs)"
  if [ "$rc" -ne 0 ]; then
    found=1
    result="FOUND (exit $rc): $(grep -m1 -E '^==[0-9]+==ERROR|^SUMMARY|deadly signal|timeout|out-of-memory' "$log" | cut -c1-100); $(ls "$crashes" | tr '\n' ' ')see $log"
  fi
  if [ "${FUZZ_MERGE:-0}" = 1 ]; then
    "$build/fuzz/fuzz_$t" -merge=1 "tests/fuzz/corpus/$t" "$work" >>"$log" 2>&1 || true
  fi
  printf '%-12s %12s %8s %10s  %s\n' "$t" "$runs" "$took" "$((runs / (took > 0 ? took : 1)))" "$result"
done
exit "$found"
