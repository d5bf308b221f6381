#!/usr/bin/env bash
# Retrains the committed perception weights (runtime/models/perception_default.safetensors)
# from nothing but the SIL harness, with the settings that made them:
#   1. datasets: the route suite of seed 1 (training) and of seed 2 (held out), a frame
#      every 0.2 s (consecutive frames give the fusion stage its latency augmentation);
#   2. the detector on every agent's sweeps (ego, supporter vehicles, RSUs), every 10th frame;
#   3. the fusion layer (the attention's query projection and the feed-forward layer) on the
#      frozen detector, every 6th frame, latency 0-600 ms and pose noise;
#   4. the result and its model card copied into runtime/models/, and the card given the AP of
#      every policy on held-out routes (seed 3) and on the three occlusion scenarios.
# About 60 minutes on 2 cores (datasets ~1.5, the detector ~40, the fusion ~6, the evaluation
# ~11; measured 2026-12-20 except the detector, timed one epoch of twelve). On a slower host
# (AMD EPYC family 23, AVX2 only; 2026-12-21) one detector epoch took 11.7 minutes, so the
# detector alone takes 2.3 hours there. Both stages
# checkpoint every epoch, and running this again continues where it stopped (datasets and
# stages already written are kept).
#   tools/train/retrain_perception.sh [WORK_DIR]      (default build/train)
set -euo pipefail
src=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
s2d=${S2D:-$src/build/release/tools/s2d}
work=${1:-$src/build/train}
py=/usr/bin/python3  # Debian's PyTorch; the python3 on PATH may lack it
# jemalloc, never returning what it frees: under its default decay every step's fresh
# full-resolution maps cost first-touch page faults (half the CPU time in the kernel, a
# fusion step 7x slower here).
jemalloc=/usr/lib/x86_64-linux-gnu/libjemalloc.so.2
[ -f "$jemalloc" ] && py="env LD_PRELOAD=$jemalloc MALLOC_CONF=dirty_decay_ms:-1,muzzy_decay_ms:-1 $py"
train="$py $src/tools/train/train_perception.py"
[ -x "$s2d" ] || { echo "no $s2d: build first (tools/dev.sh build)" >&2; exit 2; }
mkdir -p "$work"

dataset() {  # NAME SEED FRAMES
  [ -f "$work/$1/meta.json" ] || "$s2d" sil dataset --seed "$2" --sense-every 2 --frames "$3" --out "$work/$1"
}
dataset train1 1 2500
dataset val2 2 600

resume() { [ -f "$1/checkpoint.pt" ] && echo --resume || true; }
detector="$work/detector"
if [ ! -f "$detector/perception_default.safetensors" ]; then
  $train --train "$work/train1" --val "$work/val2" --every 10 --out "$detector" --epochs 12 --batch 4 --lr 2e-3 \
    --seed 1 --note "ego detector, every agent's sweeps" $(resume "$detector")
fi
fusion="$work/fusion"
if [ ! -f "$fusion/perception_default.safetensors" ]; then
  $train --stage fusion --init "$detector/perception_default.safetensors" --train "$work/train1" --val "$work/val2" \
    --every 6 --out "$fusion" --epochs 4 --seed 1 \
    --note "fusion (query projection, feed-forward layer) on the frozen detector" $(resume "$fusion")
fi
models="$src/runtime/models"
cp "$fusion/perception_default.safetensors" "$fusion/model_card.json" "$fusion/model_card.md" "$models/"
S2D="$s2d" "$src/tools/train/evaluate_perception.sh" "$work"
echo "runtime/models/ updated (weights, model card with the evaluation)"
