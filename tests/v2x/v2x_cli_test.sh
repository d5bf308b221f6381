#!/usr/bin/env bash
# `s2d v2x latency` at the command line: the JSON keys the issue names, the DSRC formula
# against a hand value, C-V2X as fixed network time, and usage mistakes as one line + exit 2.
#   v2x_cli_test.sh BIN_DIR
set -u
s2d="$1/s2d"
source "$(dirname "${BASH_SOURCE[0]}")/../support/cli_checks.sh"

expect_usage() { expect 2 1 "$s2d" "$@"; }

# 125 000 B at 20 MHz over 100 m, -100 dBm: PL 87.417 dB, SNR 35.583 dB, 4.230 ms.
"$s2d" v2x latency --model dsrc --bandwidth-mhz 20 --distance-m 100 --bytes 125000 --noise-dbm -100 --json - \
  >"$work/dsrc.json" || fail "dsrc run failed"
python3 - "$work/dsrc.json" <<'PY' || fail "dsrc JSON"
import json, sys
j = json.load(open(sys.argv[1]))
for k in ("propagation_ms", "network_ms", "transmission_ms", "extraction_ms", "asynchrony_ms",
          "decision_ms", "queueing_ms", "jitter_ms", "overall_ms", "steps", "slot_byte_budget"):
    assert k in j, k
assert abs(j["propagation_ms"] - 4.2298) < 1e-3, j["propagation_ms"]
assert abs(j["path_loss_db"] - 87.4170) < 1e-3
assert j["network_ms"] == 0 and j["transmission_ms"] == j["propagation_ms"]
assert 40 <= j["extraction_ms"] < 50 and -100 <= j["asynchrony_ms"] < 100
s = sum(j[k] for k in ("extraction_ms", "asynchrony_ms", "transmission_ms", "decision_ms", "queueing_ms", "jitter_ms"))
assert abs(s - j["overall_ms"]) < 1e-4
assert j["slot_byte_budget"] == 125000
PY

"$s2d" v2x latency --model cv2x --cv2x-latency-ms 300 --bytes 50000 --mean --json - >"$work/cv2x.json" ||
  fail "cv2x run failed"
python3 - "$work/cv2x.json" <<'PY' || fail "cv2x JSON"
import json, sys
j = json.load(open(sys.argv[1]))
assert j["propagation_ms"] == 0 and j["network_ms"] == 300 and j["transmission_ms"] == 300
assert j["overall_ms"] == 45 + 0 + 300 + 25 + 25 and j["steps"] == 3
PY

# Neighbours share the bandwidth: 4 neighbours at 20 MHz = 5 MHz each, four times as long.
a=$("$s2d" v2x latency --bytes 10000 --noise-dbm -100 --json - | python3 -c 'import json,sys; print(json.load(sys.stdin)["propagation_ms"])')
b=$("$s2d" v2x latency --bytes 10000 --noise-dbm -100 --neighbours 4 --json - | python3 -c 'import json,sys; print(json.load(sys.stdin)["propagation_ms"])')
python3 -c "import sys; assert abs($b / $a - 4) < 1e-4" || fail "sharing: $a vs $b"

# Measured stage times replace the draws and are not emulated again.
"$s2d" v2x latency --bytes 1000 --model cv2x --cv2x-latency-ms 200 --measured-extraction-ms 30 \
  --measured-decision-ms 12 --json - >"$work/meas.json" || fail "measured run failed"
python3 - "$work/meas.json" <<'PY' || fail "measured JSON"
import json, sys
j = json.load(open(sys.argv[1]))
assert j["stage_times"] == "measured" and j["extraction_ms"] == 30 and j["decision_ms"] == 12
assert abs(j["emulated_delay_ms"] - max(0, j["overall_ms"] - 42)) < 1e-4, j
PY

expect_usage v2x latency
expect_usage v2x latency --bytes 100 --measured-extraction-ms 30
expect_usage v2x latency --bytes 100 --model lte
expect_usage v2x latency --bytes 100 --bandwidth-mhz nan
expect_usage v2x latency --bytes 100 --cv2x-latency-ms 700
expect_usage v2x latency --bytes 100 --frobnicate
expect_usage v2x frob

[ "$failures" -eq 0 ] && echo "v2x cli: all checks passed"
exit $((failures > 0))
