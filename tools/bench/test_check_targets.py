#!/usr/bin/env python3
"""Self-check of check_targets.py: records that meet every target pass, and one figure past
its bound or one record missing fails the check.

    python3 tools/bench/test_check_targets.py      # exit status 0 when every check passes
"""

import json
import os
import subprocess
import sys
import tempfile

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, here)
sys.path.insert(0, os.path.join(here, "..", "python"))
import check_targets as ct  # noqa: E402
from self_check import check, report  # noqa: E402


def record(name, shape, peer, field, value):
    r = {"name": name, "shape": shape or "99786 points -> 192x576x64", "threads": 1, "ms": 1.0}
    if peer:
        r["peer"] = peer
    r[field] = value
    return r


def passing():
    # Each target's bound, nudged to its passing side.
    out = []
    for name, shape, peer, field, comparison, bound, _ in ct.TARGETS:
        value = bound * 1.01 if comparison in (">=", ">") else bound * 0.99
        out.append(record(name, shape, peer, field, value))
    return out


def run(records):
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(records, f)
    try:
        p = subprocess.run([sys.executable, os.path.join(here, "check_targets.py"), f.name], capture_output=True, text=True)
    finally:
        os.unlink(f.name)
    return p.returncode, p.stdout


rc, out = run(passing())
check("every target met passes", rc == 0 and f"{len(ct.TARGETS)} of {len(ct.TARGETS)} targets hold" in out, out)

slow = passing()
for r in slow:
    if r["name"] == "attention_5agents_1heads" and r.get("peer") == "torch":
        r["speedup_vs_peer"] = 9.99
rc, out = run(slow)
check("an attention ratio of 9.99 fails", rc == 1 and "MISSED" in out and "10x batched matmul" in out, out)

no_peers = [r for r in passing() if "peer" not in r]
rc, out = run(no_peers)
check("a run without peers fails as missing", rc == 1 and "MISSING" in out, out)

rc, _ = run({"not": "a list"})
check("a file that is not a list of records is refused", rc == 2)

sys.exit(report())
