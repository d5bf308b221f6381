#!/usr/bin/env bash
# Builds the V2X fuzzers with clang-14 (libFuzzer + ASan + UBSan) under BUILD_DIR and runs
# each for a bounded time over the corpus kept in the repository (tests/fuzz/corpus/<kind>).
# New inputs go to a scratch directory, so the kept corpus changes only by hand.
#   run_fuzz.sh SOURCE_DIR BUILD_DIR [SECONDS_PER_TARGET]
set -euo pipefail
src="$1"
build="$2"
seconds="${3:-20}"
cmake -S "$src/tests/fuzz" -B "$build" -G Ninja -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$build" -j 2 >/dev/null
log=$(mktemp)
trap 'rm -f "$log"' EXIT
for kind in bsm features; do
  scratch=$(mktemp -d)
  echo "fuzz_${kind}_cdr: ${seconds} s over tests/fuzz/corpus/$kind"
  if ! ASAN_OPTIONS=detect_leaks=1 "$build/fuzz_${kind}_cdr" -max_total_time="$seconds" -max_len=1048576 \
    -timeout=10 -rss_limit_mb=2048 -artifact_prefix="$build/" -print_final_stats=1 "$scratch" "$src/tests/fuzz/corpus/$kind" >"$log" 2>&1; then
    tail -40 "$log"
    echo "fuzz_${kind}_cdr: FAILED (the reproducer is the crash-* file named above)"
    rm -rf "$scratch"
    exit 1
  fi
  grep -E "stat::(number_of_executed_units|new_units_added)" "$log" || true
  rm -rf "$scratch"
done
