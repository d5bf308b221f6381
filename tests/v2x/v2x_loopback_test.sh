#!/usr/bin/env bash
# `s2d v2x loopback`: two processes over DDS on loopback, BSM-sized and feature-sized, with
# the JSON keys the issue names, no loss, and the comparison with ddsperf in the same run.
#   v2x_loopback_test.sh BIN_DIR
set -u
s2d="$1/s2d"
source "$(dirname "${BASH_SOURCE[0]}")/../support/cli_checks.sh"

"$s2d" v2x loopback --bytes 300 --count 100 --json - >"$work/bsm.json" || fail "BSM-sized run failed"
"$s2d" v2x loopback --bytes 200000 --count 50 --vs-ddsperf --json - >"$work/feat.json" || fail "feature-sized run failed"
python3 - "$work/bsm.json" "$work/feat.json" <<'PY' || fail "JSON"
import json, sys
b = json.load(open(sys.argv[1]))
f = json.load(open(sys.argv[2]))
for j in (b, f):
    for k in ("p50_us", "p99_us", "loss", "throughput_mbit_s", "bytes"):
        assert k in j, k
    assert j["loss"] == 0, j
    assert 0 < j["p50_us"] <= j["p99_us"], j
assert b["kind"] == "bsm" and b["bytes"] == 300
assert f["kind"] == "features" and 190000 < f["bytes"] <= 200000
assert f["ddsperf_p50_us"] > 0 and abs(f["ratio_p50"] - f["p50_us"] / f["ddsperf_p50_us"]) < 1e-3
print("loopback: bsm p50 %.1f us, features p50 %.1f us, ddsperf %.1f us, ratio %.2f"
      % (b["p50_us"], f["p50_us"], f["ddsperf_p50_us"], f["ratio_p50"]))
PY

for args in "--count 5" "--bytes 10 --count 5" "--bytes 300 --kind features" "--bytes 2000000" "--bytes 300 --bogus"; do
  # shellcheck disable=SC2086
  "$s2d" v2x loopback $args >/dev/null 2>"$work/err"
  code=$?
  [ "$code" -eq 2 ] || fail "loopback $args -> exit $code, expected 2"
  [ "$(wc -l <"$work/err")" -eq 1 ] || fail "loopback $args -> stderr not one line: $(cat "$work/err")"
done

[ "$failures" -eq 0 ] && echo "v2x loopback: all checks passed"
exit $((failures > 0))
