#!/usr/bin/env bash
# Behaviour of the two executables at their command line: --help and --version work, every
# usage mistake is one line on stderr and exit code 2, bad configuration is exit code 1 with
# the key named, and a short lockstep run produces statistics with zero heap allocations
# after warm-up.
#   cli_test.sh BIN_DIR SOURCE_DIR
set -u
bin="$1"
src="$2"
source "$(dirname "${BASH_SOURCE[0]}")/../support/cli_checks.sh"

for exe in "$bin/s2d" "$bin/s2d-runtime"; do
  expect 0 0 "$exe" --help
  contains out "usage:"
  expect 0 0 "$exe" --version
  contains out "0.1.0"
done

expect 2 1 "$bin/s2d-runtime" --bogus
contains err "unknown option '--bogus'"
expect 2 1 "$bin/s2d-runtime" --config x.yaml --cycles abc
contains err "--cycles: 'abc' is not a non-negative integer"
expect 2 1 "$bin/s2d-runtime" --config x.yaml --clock fast
contains err "--clock: 'fast' is not one of steady|sim"
expect 2 1 "$bin/s2d-runtime" --config
contains err "--config needs a value"
expect 2 1 "$bin/s2d-runtime"
contains err "--config FILE is required"
expect 2 1 "$bin/s2d-runtime" stray
expect 2 1 "$bin/s2d"
expect 2 1 "$bin/s2d" frobnicate
contains err "unknown command 'frobnicate'"
expect 2 1 "$bin/s2d" config
expect 2 1 "$bin/s2d" config frob
expect 2 1 "$bin/s2d" config check
contains err "missing argument FILE"
expect 2 1 "$bin/s2d" bench cycle --cycles 0 --config x.yaml
contains err "outside \[1,"
expect 0 0 "$bin/s2d" config check --help
expect 2 1 "$bin/s2d" bench perception --profile huge --no-peer
contains err "perception profile 'huge' is not known"
expect 2 1 "$bin/s2d" bench perception --profile
contains err "--profile needs a value"
expect 0 0 "$bin/s2d" bench perception --help
# Help texts keep one column: a name too long for it, or a help of two lines, leaves no line
# of the options at the left margin (--policy of eval perception has both).
expect 0 0 "$bin/s2d" eval perception --help
awk '/^options:/ { in_options = 1; next } in_options && !/^  / { bad = 1 } END { exit bad }' "$work/out" ||
  fail "eval perception --help: an options line starts at the margin: $(grep -v '^  ' "$work/out" | tail -3)"
contains out "^                              (every cell, attention"

expect 0 0 "$bin/s2d" config check "$src/runtime/config/runtime.yaml"
contains out "valid"
printf 'cycle:\n  period_ms: -3\n' >"$work/bad.yaml"
expect 1 1 "$bin/s2d" config check "$work/bad.yaml"
contains err "bad.yaml:2:14: cycle.period_ms: must be in"
expect 1 1 "$bin/s2d-runtime" --config "$work/bad.yaml"
expect 1 1 "$bin/s2d-runtime" --config "$work/missing.yaml"
contains err "cannot open configuration file"
expect 1 1 "$bin/s2d-runtime" --config "$src/runtime/config/runtime.yaml" --no-realtime
contains err "no LiDAR scans given"

# A short lockstep run over synthetic scans (KITTI format written here).
/usr/bin/python3 - "$work/scans" <<'PY'
import math, os, struct, sys
os.makedirs(sys.argv[1])
for k in range(3):
    with open(os.path.join(sys.argv[1], f"{k:06d}.bin"), "wb") as f:
        for i in range(4000):
            a = 2 * math.pi * i / 4000
            f.write(struct.pack("<4f", 20 * math.cos(a), 20 * math.sin(a), -1.7, 0.5))
PY
expect 0 - "$bin/s2d-runtime" --config "$src/runtime/config/runtime.yaml" --scans "$work/scans" --clock sim \
  --cycles 200 --no-realtime --quiet --stats-json "$work/stats.json"
contains out "heap allocations on the cycle thread after warm-up: 0"
/usr/bin/python3 - "$work/stats.json" <<'PY' || fail "statistics JSON does not hold what the run printed"
import json, sys
s = json.load(open(sys.argv[1]))
assert s["measured_cycles"] == 200, s["measured_cycles"]
assert s["heap_allocations_after_warmup"] == 0, s["heap_allocations_after_warmup"]
sense = s["stages"][0]
assert sense["name"] == "sense" and sense["runs"] == 200, sense
assert sense["counters"]["sweeps_accepted"] == 210, sense["counters"]
assert sense["counters"]["points_accepted"] == 210 * 4000, sense["counters"]
assert s["cycle"]["compute"]["count"] == 200
PY

expect 0 - "$bin/s2d" bench cycle --config "$src/runtime/config/runtime.yaml" --scans "$work/scans" --cycles 100
contains out "throughput:"

if [ "$failures" -ne 0 ]; then
  echo "$failures check(s) failed"
  exit 1
fi
echo "all command-line checks passed"
