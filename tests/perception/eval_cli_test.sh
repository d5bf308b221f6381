#!/usr/bin/env bash
# s2d eval perception at the command line with the committed weights: usage mistakes are one
# line and exit code 2; every policy gives the issue's JSON keys with values in range; what
# each policy sends is what it should (nothing, everything, a budget-capped share); the same
# seed gives byte-identical JSON; a fixed latency delays supporters by that many frames, and
# one beyond the messages' lifespan leaves the ego on its own; the
# detection dump reads back; the trained ego detector finds the vehicles it sees well; and
# the trained attention fusion finds what only supporters see; box refinement is on unless
# --no-refine says otherwise.
#   eval_cli_test.sh BIN_DIR SOURCE_DIR
set -u
s2d="$1/s2d"
src="$2"
py=/usr/bin/python3
source "$(dirname "${BASH_SOURCE[0]}")/../support/cli_checks.sh"

expect 2 1 "$s2d" eval perception --policy telepathy
expect 2 1 "$s2d" eval perception --pose-noise 0.2
contains err "--pose-noise"
expect 2 1 "$s2d" eval perception --latency-ms soon
contains err "--latency-ms"
expect 2 1 "$s2d" eval perception --scenario nowhere
contains err "unknown scenario"
expect 2 1 "$s2d" eval perception --json /nonexistent/dir/x.json
contains err "cannot write"
expect 1 - "$s2d" eval perception --frames 2 --weights "$work/missing.safetensors"
contains err "missing.safetensors"

for policy in none max where2comm full; do
  expect 0 - "$s2d" eval perception --policy "$policy" --frames 12 --seed 3 --scenario bicycle_overtaking --json "$work/$policy.json"
done
expect 0 - "$s2d" eval perception --policy where2comm --frames 12 --seed 3 --scenario bicycle_overtaking --json "$work/where2comm_again.json" \
  --dump-detections "$work/dump.txt"
cmp -s "$work/where2comm.json" "$work/where2comm_again.json" || fail "two where2comm runs with seed 3 differ"
expect 0 - "$s2d" eval perception --policy full --frames 6 --seed 3 --scenario bicycle_overtaking --latency-ms 300 --json "$work/late.json"
# Older than the feature messages' 700 ms lifespan: validation refuses them all, and what is
# left is the ego's own perception, frame for frame.
expect 0 - "$s2d" eval perception --policy full --frames 6 --seed 3 --scenario bicycle_overtaking --latency-ms 800 --json "$work/stale.json"
expect 0 - "$s2d" eval perception --policy none --frames 6 --seed 3 --scenario bicycle_overtaking --json "$work/none6.json"
expect 0 - "$s2d" eval perception --policy full --frames 12 --seed 3 --scenario bicycle_overtaking --latency-ms 0 \
  --json "$work/ideal.json"
expect 0 - "$s2d" eval perception --policy full --frames 12 --seed 3 --scenario bicycle_overtaking --latency-ms 0 \
  --no-refine --json "$work/ideal_fused_boxes.json"

"$py" - "$work" <<'PY' || fail "eval JSON"
import json, math, os, sys
work = sys.argv[1]
r = {p: json.load(open(os.path.join(work, p + ".json"))) for p in ("none", "max", "where2comm", "full", "late")}
for name, j in r.items():
    for key in ("policy", "composite_ap", "ap", "bytes_per_frame", "log2_bytes", "cells_share", "frames"):
        assert key in j, (name, key)
    for cls in ("vehicle", "bicycle", "pedestrian"):
        for iou in ("0.3", "0.5", "0.7"):
            v = j["ap"][cls][iou]
            assert v is None or 0.0 <= v <= 1.0, (name, cls, iou, v)
    assert j["composite_ap"] is None or 0.0 <= j["composite_ap"] <= 1.0
    assert 0.0 <= j["cells_share"] <= 1.0
assert r["none"]["frames"] == 12 and r["late"]["frames"] == 6
assert r["none"]["bytes_per_frame"] == 0 and r["none"]["cells_share"] == 0 and r["none"]["log2_bytes"] is None
assert r["full"]["cells_share"] == 1.0 and r["max"]["cells_share"] == 1.0
assert r["max"]["bytes_per_frame"] == r["full"]["bytes_per_frame"] > 0
w = r["where2comm"]
assert 0.0 < w["cells_share"] < 0.25, w["cells_share"]
assert 0 < w["bytes_per_frame"] < r["full"]["bytes_per_frame"]
assert abs(w["log2_bytes"] - math.log2(w["bytes_per_frame"])) < 1e-9
assert r["late"]["mean_delay_frames"] == 3.0, r["late"]["mean_delay_frames"]
assert r["full"]["messages"] > 0 and r["full"]["late_messages"] == 0 and r["full"]["rejected_messages"] == 0
# The committed detector is a detector (random weights score 0 here): a floor well under what
# it measures (vehicle AP@0.5 0.78 on the vehicles the ego sees well, pedestrian AP@0.5 0.58;
# weights of 2026-12-21).
assert r["none"]["ego_visible_20"]["ap"]["vehicle"]["0.5"] >= 0.5, r["none"]["ego_visible_20"]["ap"]["vehicle"]
assert r["none"]["ap"]["pedestrian"]["0.5"] >= 0.4, r["none"]["ap"]["pedestrian"]
# The committed attention fusion uses what supporters see: with ideal communication it finds
# boxes hidden from the ego (the ego alone: none) and lifts the composite AP, floors well under
# what it measures (hidden 0.44, composite 0.35 -> 0.77 on these 12 frames).
ideal = json.load(open(os.path.join(work, "ideal.json")))
assert (r["none"]["occluded"]["composite_ap"] or 0.0) <= 0.05, r["none"]["occluded"]
assert ideal["occluded"]["composite_ap"] >= 0.15, ideal["occluded"]
assert ideal["composite_ap"] >= r["none"]["composite_ap"] + 0.1, (ideal["composite_ap"], r["none"]["composite_ap"])
# The ceiling tally: the ego's detections with every hidden box found score above them alone,
# and a run's own tally is unchanged by it.
ceiling = r["none"]["with_hidden_found"]
assert ceiling["composite_ap"] > r["none"]["composite_ap"], (ceiling["composite_ap"], r["none"]["composite_ap"])
assert all(ceiling["ap"][c]["ground_truths"] == r["none"]["ap"][c]["ground_truths"] for c in ceiling["ap"]), ceiling["ap"]
# Box refinement: on by default, where supporters see the bicycle behind the van better than
# the ego; off with --no-refine, which changes nothing but the boxes.
fused_boxes = json.load(open(os.path.join(work, "ideal_fused_boxes.json")))
assert ideal["config"]["refine_boxes"] is True and ideal["refined_boxes"] > 0, ideal["refined_boxes"]
assert fused_boxes["config"]["refine_boxes"] is False and fused_boxes["refined_boxes"] == 0, fused_boxes["refined_boxes"]
assert fused_boxes["bytes_per_frame"] == ideal["bytes_per_frame"] and fused_boxes["ap"] != ideal["ap"]
stale, none6 = (json.load(open(os.path.join(work, n + ".json"))) for n in ("stale", "none6"))
assert stale["rejected_messages"] > 0 and stale["ap"] == none6["ap"], (stale["rejected_messages"], stale["ap"])
PY

"$py" - "$work/dump.txt" <<'PY' || fail "detection dump"
import sys
frames, roles = set(), {"det": 0, "gt": 0, "ignored": 0}
with open(sys.argv[1]) as f:
    first = f.readline()
    assert first.startswith("#"), first
    for line in f:
        if line.startswith("#"):
            continue
        parts = line.split()
        assert parts[0] == "frame" and len(parts) == 12, line
        frames.add(int(parts[1]))
        roles[parts[2]] += 1
        assert parts[3] in ("vehicle", "bicycle", "pedestrian"), line
        [float(v) for v in parts[4:]]
assert frames == set(range(12)), frames
assert roles["det"] > 0 and roles["gt"] > 0, roles
PY

[ "$failures" -eq 0 ] && echo "all perception evaluation checks passed"
exit $((failures > 0))
