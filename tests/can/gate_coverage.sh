#!/usr/bin/env bash
# Runs the safety gate's tests from an executable built with --coverage and requires 100 %
# line coverage of drivers/src/can/safety_gate.cpp, measured by gcovr.
#   gate_coverage.sh EXECUTABLE OBJECT_DIR SOURCE_DIR
set -euo pipefail
exe="$1"
objdir="$2"
src="$3"
if ! command -v gcovr >/dev/null; then
  echo "FAIL: gcovr not found (Debian package gcovr; tools/setup.sh installs it)" >&2
  exit 1
fi
# Counts from an earlier run would add up: start from zero.
find "$objdir" -name '*.gcda' -delete
"$exe" --gtest_brief=1
gate="$src/drivers/src/can/safety_gate.cpp"
gcovr --root "$src" --filter "$(printf '%s' "$gate" | sed 's/[.[\*^$()+?{|]/\\&/g')" \
  --fail-under-line 100 --print-summary "$objdir"
