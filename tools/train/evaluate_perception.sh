#!/usr/bin/env bash
# Scores the committed perception weights (runtime/models/perception_default.safetensors)
# and writes the result into their model card, replacing the card's evaluation: every policy
# on held-out routes (seed 3) under the channel model's latency and, for the policies that
# send, with ideal communication (--latency-ms 0); then the three occlusion scenarios. Run
# by retrain_perception.sh after training, and on its own whenever the SIL harness changes
# what the held-out routes hold. The runs go in parallel, one per core: 24.5 minutes on 2
# cores of a slow host (AMD EPYC family 23, AVX2 only, 2026-12-21, with tests running beside
# it); 7 minutes on the 2 cores of the Zen 5 host (2026-12-22) and 4.7 there (2026-12-25)
# when each scenario was scored on 150 frames of one instance, 14.0 with 750 (2026-12-25),
# 13.95 with the box refinement (2026-12-25, night; 16.1 with a build running beside it).
#   tools/train/evaluate_perception.sh [WORK_DIR]      (default build/train; the runs' JSON go there)
set -euo pipefail
src=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
s2d=${S2D:-$src/build/release/tools/s2d}
work=${1:-$src/build/train}
models="$src/runtime/models"
[ -x "$s2d" ] || { echo "no $s2d: build first (tools/dev.sh build)" >&2; exit 2; }
mkdir -p "$work"

names=()
jobs_max=$(nproc)
# Each run in the background writes its exit status beside its JSON, so a failure is seen
# whenever it happens and a JSON left by an earlier call is never taken for this one's.
evaluate() {  # NAME FRAMES ARGS...
  local name=$1 frames=$2
  shift 2
  while [ "$(jobs -rp | wc -l)" -ge "$jobs_max" ]; do wait -n || true; done
  echo "evaluate: $name"
  rm -f "$work/eval_$name.json" "$work/eval_$name.rc"
  ( rc=0
    "$s2d" eval perception --frames "$frames" --seed 3 --weights "$models/perception_default.safetensors" "$@" \
      --json "$work/eval_$name.json" >"$work/eval_$name.log" 2>&1 || rc=$?
    echo "$rc" >"$work/eval_$name.rc" ) &
  names+=("$name")
}
for policy in none max where2comm full; do evaluate "$policy" 300 --policy "$policy"; done
for policy in max where2comm full; do evaluate "${policy}_ideal" 300 --policy "$policy" --latency-ms 0; done
# The occlusion scenarios, each scored over about five of its instances (seeds 3, 4, ... as each
# instance ends) with their frames pooled into one AP: one instance of 150 frames put
# pedestrian_crossing's fusion gain anywhere from -5.3 to +10.6 points over seeds 3-7, because
# a scene holds a few dozen bicycle boxes and the class merge gives bicycles 0.4
# (docs/architecture.md, "The occlusion scenarios over five instances").
scenario_frames=750
for scenario in pedestrian_crossing bicycle_overtaking pedestrian_blind_spot; do
  for policy in none where2comm full; do
    evaluate "${scenario}_$policy" "$scenario_frames" --policy "$policy" --scenario "$scenario"
  done
  for policy in where2comm full; do
    evaluate "${scenario}_${policy}_ideal" "$scenario_frames" --policy "$policy" --scenario "$scenario" --latency-ms 0
  done
done
wait
runs=()
for name in "${names[@]}"; do
  if [ "$(cat "$work/eval_$name.rc" 2>/dev/null)" != 0 ]; then
    echo "evaluate: run $name failed (see $work/eval_$name.log); the card is unchanged" >&2
    exit 1
  fi
  runs+=("$work/eval_$name.json")
done
/usr/bin/python3 "$src/tools/train/card_eval.py" "$models" "${runs[@]}"
echo "runtime/models/model_card.* updated with ${#runs[@]} evaluations"
