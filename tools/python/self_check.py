"""The check-and-report pair of the project's Python self-checks (tools/train/test_*.py,
tools/bench/test_check_targets.py): one line per check, a summary, and the exit status."""

failures = []


def check(name, ok, detail=""):
    print(f"{'ok  ' if ok else 'FAIL'} {name}{'' if ok else ': ' + detail}")
    if not ok:
        failures.append(name)
    return ok


def report():
    """Prints the summary and returns the exit status: 1 when any check failed."""
    if failures:
        print(f"{len(failures)} check(s) failed: {', '.join(failures)}")
        return 1
    print("all checks passed")
    return 0
