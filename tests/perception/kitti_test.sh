#!/usr/bin/env bash
# The trained detector on the real KITTI scans beside the project (../shared/data/real_lidar):
# every scan gives a picture and a JSON entry whose detections lie in the grid with valid
# scores. They carry no labels, so this checks that real sweeps run through, not accuracy.
# Exit 77 (CTest: skipped) where the shared data is not there.
#   kitti_test.sh BIN_DIR SOURCE_DIR
set -u
s2d="$1/s2d"
scans="$2/../shared/data/real_lidar"
py=/usr/bin/python3
[ -d "$scans" ] || { echo "no $scans: skipped"; exit 77; }
source "$(dirname "${BASH_SOURCE[0]}")/../support/cli_checks.sh"

expect 2 1 "$s2d" eval kitti --out "$work/pictures"
contains err "--scans PATH is required"
expect 0 - "$s2d" eval kitti --scans "$scans" --out "$work/pictures" --json "$work/kitti.json"
"$py" - "$work/kitti.json" <<'PY' || fail "kitti JSON"
import json, os, sys
r = json.load(open(sys.argv[1]))
assert len(r["scans"]) >= 2, r["scans"]
for s in r["scans"]:
    assert s["points"] > 10000 and s["pillars"] > 0, s
    assert os.path.getsize(s["picture"]) > 10000, s["picture"]
    for d in s["detections"]:
        assert 0.1 <= d["score"] <= 1.0 and -36 <= d["x"] <= 36 and -12 <= d["y"] <= 12, d
        assert d["class"] in ("vehicle", "bicycle", "pedestrian"), d
PY

[ "$failures" -eq 0 ] && echo "all KITTI checks passed"
exit $((failures > 0))
