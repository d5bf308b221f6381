#!/usr/bin/env bash
# `s2d can encode | decode | dbc` at the command line: frames printed in candump -L format
# that decode back (by the tool and by canmatrix), out-of-range values refused with exit 2
# and one line on stderr, and bad frames of a log reported one by one with exit 1.
#   can_cli_test.sh BIN_DIR SOURCE_DIR
set -u
s2d="$1/s2d"
src="$2"
source "$(dirname "${BASH_SOURCE[0]}")/../support/cli_checks.sh"

expect 0 0 "$s2d" can encode --steer -0.25 --throttle 0.5 --brake 0 --counter 3
# Bytes computed by hand from the DBC (the codec's unit test checks the same frame).
contains out '^(0000000000.000000) vcan0 120#CB13881300000000$'
contains out '^(0000000000.000000) vcan0 121#'
[ "$(wc -l <"$work/out")" -eq 2 ] || fail "encode prints two frames"
cp "$work/out" "$work/tick.log"

expect 0 0 "$s2d" can decode "$work/tick.log"
contains out 'S2D_LongitudinalCmd counter=3 mode=engaged throttle=0.5000 brake=0.0000'
contains out 'S2D_SteeringCmd counter=3 mode=engaged steer=-0.2500'
contains out '2 frame(s), 0 error(s)'

# Out of range: a clear error, exit 2, no frame on stdout.
for bad in "--steer 1.5" "--steer -1.0001" "--throttle 1.2" "--brake -0.1" "--throttle nan" "--steer inf" "--brake 0.5x"; do
  # shellcheck disable=SC2086
  expect 2 1 "$s2d" can encode $bad
  [ -s "$work/out" ] && fail "can encode $bad printed a frame"
done
expect 2 1 "$s2d" can encode --steer 1.5
contains err "steer must be finite and in \[-1, 1\] (no frame is clamped)"
expect 2 1 "$s2d" can encode --counter 15
contains err "outside \[0, 14\]"
expect 2 1 "$s2d" can encode --mode fast
expect 2 1 "$s2d" can encode --interface "bad name"
expect 2 1 "$s2d" can decode
contains err "missing argument FILE"
expect 1 1 "$s2d" can decode "$work/missing.log"

# A log with a good tick, a corrupted frame, a repeated counter and a malformed line.
"$s2d" can encode --steer 0.1 --counter 4 --time 12.5 >"$work/drive.log"
echo "(0000000012.520000) vcan0 120#0011000000000000" >>"$work/drive.log"
"$s2d" can encode --steer 0.1 --counter 4 --time 12.54 | tail -1 >>"$work/drive.log"
echo "(0000000012.560000) vcan0 555#00" >>"$work/drive.log"
echo "not a candump line" >>"$work/drive.log"
expect 1 0 "$s2d" can decode "$work/drive.log"
contains out '^1: .*S2D_LongitudinalCmd counter=4'
contains out '^3: .*error: checksum mismatch (E2E CRC-8)'
contains out '^4: .*error: counter repeated'
contains out '^5: .*error: id not in the select2drive DBC'
contains out "^6: error: expected '(' and a time stamp"
contains out '5 frame(s), 4 error(s)'

expect 0 0 "$s2d" can dbc
contains out 'drivers/can/select2drive.dbc$'
[ -f "$(cat "$work/out")" ] || fail "s2d can dbc names a file that does not exist"

# The tool's frames, decoded by canmatrix from the DBC the tool names.
printf '{"id": 288, "signals": {"LongCmd_Throttle": 0.5, "LongCmd_Brake": 0, "LongCmd_Counter": 3, "LongCmd_Mode": 1}}\n{"id": 289, "signals": {"SteerCmd_Steer": -0.25, "SteerCmd_Counter": 3}}\n' >"$work/tick.jsonl"
/usr/bin/python3 "$src/tests/can/canmatrix_decode.py" "$("$s2d" can dbc)" "$work/tick.log" "$work/tick.jsonl" >"$work/py" 2>&1 ||
  fail "canmatrix disagrees with s2d can encode: $(cat "$work/py")"

# s2d-runtime --can: every mistake in the arguments or the plan file is one line and exit 2,
# found before any bus is opened; without SocketCAN the kernel is named (exit 1), with it a
# missing interface is a usage error (exit 2). The drive itself runs in the HIL VM.
runtime="$1/s2d-runtime"
cfg="$src/runtime/config/runtime.yaml"
plan="$src/tests/hil/drive.plan"
expect 2 1 "$runtime" --config "$cfg" --can vcan0
contains err "needs --plan-file"
expect 2 1 "$runtime" --config "$cfg" --plan-file "$plan"
expect 2 1 "$runtime" --config "$cfg" --can vcan0 --plan-file "$plan" --scans /tmp
expect 2 1 "$runtime" --config "$cfg" --can vcan0 --plan-file "$plan" --clock sim
expect 2 1 "$runtime" --config "$cfg" --can vcan0 --plan-file "$work/missing.plan"
contains err "cannot open the plan file"
expect 2 1 "$runtime" --config "$cfg" --can vcan0 --plan-file "$work/tick.log"
contains err "tick.log:1: "
grep -v '^#' "$plan" | head -1 | sed 's/^[^ ]*/nan/' >"$work/nan.plan"
expect 2 1 "$runtime" --config "$cfg" --can vcan0 --plan-file "$work/nan.plan"
contains err "nan.plan:1: 'nan' is not a finite number"
grep -v '^#' "$plan" | head -1 | sed 's/^[^ ]*/-1/' >"$work/neg.plan"
expect 2 1 "$runtime" --config "$cfg" --can vcan0 --plan-file "$work/neg.plan"
contains err "speed must not be negative"
grep -v '^#' "$plan" | head -1 | sed 's/ [^ ]*$/ 900/' >"$work/far.plan"
expect 2 1 "$runtime" --config "$cfg" --can vcan0 --plan-file "$work/far.plan"
contains err "waypoint 9 is farther than 200 m"
printf '# nothing\n\n' >"$work/empty.plan"
expect 2 1 "$runtime" --config "$cfg" --can vcan0 --plan-file "$work/empty.plan"
contains err "no plan lines"
expect 2 1 "$runtime" --config "$cfg" --can this_name_is_too_long --plan-file "$plan"
contains err "must have 1 to 15 characters"
"$runtime" --config "$cfg" --can s2dnosuch0 --plan-file "$plan" >"$work/out" 2>"$work/err"
got=$?
if grep -q "no SocketCAN" "$work/err"; then
  [ "$got" -eq 1 ] || fail "--can without AF_CAN -> exit $got, expected 1"
else
  [ "$got" -eq 2 ] || fail "--can s2dnosuch0 -> exit $got, expected 2: $(cat "$work/err")"
  contains err "no network interface named s2dnosuch0"
fi
[ "$(wc -l <"$work/err")" -eq 1 ] || fail "--can s2dnosuch0: expected one line on stderr: $(cat "$work/err")"

if [ "$failures" -ne 0 ]; then
  echo "$failures failure(s)"
  exit 1
fi
echo "can cli: all checks passed"
