# Shared by the command-line test scripts (sourced, not run): a scratch directory removed on
# exit, a failure count, and the checks. A script ends by reporting $failures and exiting non-zero if any.
#   expect CODE LINES CMD...   CMD exits with CODE; LINES = number of stderr lines, or - for any
#   contains FILE PATTERN      FILE (out or err of the last expect, or any file in $work) matches
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failures=0

fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

expect() {
  local code="$1" lines="$2"
  shift 2
  "$@" >"$work/out" 2>"$work/err"
  local got=$?
  [ "$got" -eq "$code" ] || fail "$* -> exit $got, expected $code: $(tail -3 "$work/err")"
  if [ "$lines" != "-" ]; then
    local n
    n=$(wc -l <"$work/err")
    [ "$n" -eq "$lines" ] || fail "$* -> $n stderr lines, expected $lines: $(cat "$work/err")"
  fi
}

contains() { grep -q -- "$2" "$work/$1" || fail "expected '$2' in $1: $(head -5 "$work/$1")"; }
