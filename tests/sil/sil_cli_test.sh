#!/usr/bin/env bash
# The SIL harness at the command line, end to end: the scenarios and the suite are listed,
# usage mistakes are one line and exit code 2, the expert meets the suite's targets (route
# completion >= 95, driving score >= 85) and gives byte-identical JSON for one seed, driving
# through the CAN chain keeps >= 90 % of its driving score, a run
# renders BEV pictures and reports its occlusion, and a dataset is written and read back
# by the numpy-only reader.
#   sil_cli_test.sh BIN_DIR SOURCE_DIR
set -u
s2d="$1/s2d"
src="$2"
py=/usr/bin/python3  # Debian's interpreter (numpy); the one on PATH may lack it
source "$(dirname "${BASH_SOURCE[0]}")/../support/cli_checks.sh"

expect 0 0 "$s2d" sil list
for name in pedestrian_crossing bicycle_overtaking pedestrian_blind_spot dense_intersection high_speed_road route_30; do
  contains out "$name"
done

expect 2 1 "$s2d" sil run --scenario no_such_scenario
contains err "unknown scenario 'no_such_scenario'"
expect 2 1 "$s2d" sil suite
contains err "--json PATH|- is required"
expect 2 1 "$s2d" sil run --scenario pedestrian_crossing --driver human
expect 2 1 "$s2d" sil run --scenario pedestrian_crossing --json /nonexistent/dir/x.json
contains err "cannot write"
expect 2 1 "$s2d" sil dataset --frames 3
contains err "--out DIR is required"

# The expert on the whole suite, twice (the world alone, no LiDAR: the driving does not use it).
expect 0 - "$s2d" sil suite --no-lidar --json "$work/suite1.json"
expect 0 - "$s2d" sil suite --no-lidar --json "$work/suite2.json"
cmp -s "$work/suite1.json" "$work/suite2.json" || fail "two suite runs with seed 1 gave different JSON"
"$py" - "$work/suite1.json" <<'PY' || fail "suite targets"
import json, sys
s = json.load(open(sys.argv[1]))
assert len(s["routes"]) >= 31, len(s["routes"])
assert s["route_completion"] >= 95.0, s["route_completion"]
assert s["driving_score"] >= 85.0, s["driving_score"]
assert 0.0 <= s["infraction_penalty"] <= 1.0
assert "traffic lights" in json.dumps(s), "the output must say traffic control is not modelled"
print(f"suite: RC {s['route_completion']:.2f} DS {s['driving_score']:.2f}")
PY

# The closed loop of the actuation issue: the expert's waypoints through PID, safety gate, CAN
# codec and the emulated bus keep at least 90 % of the expert's own driving score.
expect 0 - "$s2d" sil suite --no-lidar --driver expert-can --json "$work/suite_can.json"
"$py" - "$work/suite1.json" "$work/suite_can.json" <<'PY' || fail "closed loop through CAN"
import json, sys
expert, can = (json.load(open(p)) for p in sys.argv[1:3])
ratio = can["driving_score"] / expert["driving_score"]
a = can["routes"][0]["actuation"]
assert a["frames_applied"] > 0 and a["frames_rejected"] == 0 and a["send_failures"] == 0, a
assert ratio >= 0.9, f"DS {can['driving_score']:.2f} through CAN vs {expert['driving_score']:.2f}: {ratio:.3f}"
print(f"through CAN: DS {can['driving_score']:.2f} = {100 * ratio:.1f} % of the expert's {expert['driving_score']:.2f}")
PY

# One scenario with LiDAR: pictures, occlusion statistics, deterministic JSON.
expect 0 - "$s2d" sil run --scenario pedestrian_blind_spot --seed 2 --render "$work/pictures" --render-every 50 --json "$work/run1.json"
expect 0 - "$s2d" sil run --scenario pedestrian_blind_spot --seed 2 --json "$work/run2.json"
cmp -s "$work/run1.json" "$work/run2.json" || fail "two runs with seed 2 gave different JSON"
ls "$work/pictures"/frame_*.png >/dev/null 2>&1 || fail "no pictures written"
"$py" - "$work/run1.json" <<'PY' || fail "run JSON"
import json, sys
r = json.load(open(sys.argv[1]))
for key in ("driving_score", "route_completion", "infraction_penalty", "occluded_share", "infractions"):
    assert key in json.dumps(r), key
PY

# A small dataset, read back with numpy alone; an existing dataset is never overwritten.
expect 0 - "$s2d" sil dataset --out "$work/ds" --frames 12 --seed 4
contains err "frames/s generated"
expect 2 1 "$s2d" sil dataset --out "$work/ds" --frames 12 --seed 4
contains err "already holds a dataset"
"$py" - "$src/tools/sil" "$work/ds" <<'PY' || fail "dataset read back"
import sys
sys.path.insert(0, sys.argv[1])
from sil_dataset import Dataset
d = Dataset(sys.argv[2])
assert len(d) == 12, len(d)
f = d.frame(11)
agents = f["meta"]["agents"]
assert agents[0]["kind"] == "ego" and len(agents) >= 2, agents
m = f["boxes"].shape[0]
for i in range(len(agents)):
    assert f[f"agent{i}.visibility"].shape == (m,)
    assert f[f"agent{i}.points"].shape[1] == 4
ego_id = agents[0]["id"]
assert ego_id not in set(f["boxes.track_id"].tolist()), "the ego's own body is not a box"
assert f["meta"]["route"] == "route_00", f["meta"]["route"]
assert f["expert.waypoints"].shape == (10, 2)
PY

[ "$failures" -eq 0 ] && echo "all SIL command-line checks passed"
exit $((failures > 0))
