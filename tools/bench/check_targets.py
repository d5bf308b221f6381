#!/usr/bin/env python3
"""Checks the kernel speed targets of issue 6 against the JSON of `s2d bench kernels --peers`.

    s2d bench kernels --peers --json out.json && tools/bench/check_targets.py out.json

Prints one line per target with the measured figure and exits 1 if any target is missed or
its record is absent (a run without --peers has no peer ratios). Only the standard library:
any python3 runs it. The targets are the issue's, single thread, against the warm peers.
"""

import argparse
import json
import operator
import sys

# (case name, shape, peer or None, field, comparison, bound, what the issue asks)
TARGETS = [
    ("conv3x3_64_64", "96x288x64", None, "share_of_peak", ">=", 0.60, "conv 3x3: >= 60 % of the FMA peak"),
    ("conv3x3_64_64", "192x576x64", None, "share_of_peak", ">=", 0.60, "conv 3x3: >= 60 % of the FMA peak"),
    ("flow_warp_64", "192x576x64", None, "share_of_peak", ">=", 0.50, "warp: >= 50 % of the copy bandwidth"),
    ("flow_warp_64", "192x576x64", "torch", "speedup_vs_peer", ">=", 8.0, "warp: >= 8x grid_sample"),
    ("flow_warp_64", "192x576x64", "opencv", "speedup_vs_peer", ">", 1.0, "warp: faster than cv::remap"),
    ("affine_warp_64", "192x576x64", None, "share_of_peak", ">=", 0.50, "pose warp: >= 50 % of the copy bandwidth"),
    ("affine_warp_64", "192x576x64", "torch", "speedup_vs_peer", ">=", 8.0, "pose warp: >= 8x grid_sample"),
    ("pillars_paper", None, None, "ms", "<", 3.0, "pillars, one sweep: under 3 ms"),
    ("pillars_paper", None, "torch", "speedup_vs_peer", ">=", 20.0, "pillars: >= 20x PillarVFE + scatter"),
    ("attention_5agents_1heads", "192x576x64", None, "share_of_peak", ">=", 0.50,
     "attention, no projections: >= 50 % of the copy bandwidth"),
    ("attention_5agents_1heads", "192x576x64", "torch", "speedup_vs_peer", ">=", 10.0,
     "attention, no projections: >= 10x batched matmul + softmax"),
    ("attention_5agents_8heads_proj", "96x288x64", None, "share_of_peak", ">=", 0.40,
     "attention with projections: >= 40 % of the FMA peak"),
    ("attention_5agents_8heads_proj", "96x288x64", "torch", "speedup_vs_peer", ">=", 3.0,
     "attention with projections: >= 3x nn.MultiheadAttention"),
]

# Reported, not required: the stretch goal and the two-thread speed-ups.
REPORTS = [
    ("conv3x3_64_64", "96x288x64", "torch", "speedup_vs_peer", "conv 3x3 against oneDNN (stretch: >= 1)"),
    ("conv3x3_64_64", "192x576x64", "torch", "speedup_vs_peer", "conv 3x3 against oneDNN (stretch: >= 1)"),
]


def find(records, name, shape, peer, threads=1):
    for r in records:
        if r.get("name") != name or r.get("threads") != threads:
            continue
        if shape is not None and r.get("shape") != shape:
            continue
        if peer is not None and r.get("peer") != peer:
            continue
        return r
    return None


HOLDS = {">=": operator.ge, ">": operator.gt, "<": operator.lt}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("json", help="the file written by s2d bench kernels --peers --json PATH")
    args = parser.parse_args()
    try:
        with open(args.json) as f:
            records = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        print(f"check_targets: cannot read {args.json}: {e}", file=sys.stderr)
        return 2
    if not isinstance(records, list):
        print(f"check_targets: {args.json} is not a list of bench records", file=sys.stderr)
        return 2

    missed = 0
    for name, shape, peer, field, comparison, bound, what in TARGETS:
        r = find(records, name, shape, peer)
        if r is None or field not in r:
            missed += 1
            print(f"MISSING  {what}: no {name} {shape or ''} record{' with peer ' + peer if peer else ''}")
            continue
        ok = HOLDS[comparison](r[field], bound)
        missed += not ok
        print(f"{'ok' if ok else 'MISSED':8s} {what}: {field} {r[field]:.3f} ({r['ms']:.3f} ms), target {comparison} {bound:g}")
    for name, shape, peer, field, what in REPORTS:
        r = find(records, name, shape, peer)
        if r is not None and field in r:
            print(f"{'report':8s} {what}: {r[field]:.3f} ({name} {shape})")
    for r in records:
        if "speedup_vs_1thread" in r:
            print(f"{'report':8s} {r['threads']} threads, {r['name']} {r['shape']}: {r['speedup_vs_1thread']:.2f}x one thread")
    print(f"{len(TARGETS) - missed} of {len(TARGETS)} targets hold")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
