#!/usr/bin/env bash
# Trains perception weights (runtime/models/perception_default.safetensors) from nothing but
# the SIL harness, with the steps that made the committed ones (those trained the first and
# last detector steps longer, continued earlier runs at several steps and score higher than a
# run from nothing: README, "Training and evaluating the perception model"):
#   1. datasets: the route suite of seed 1 (training) and of seed 2 (held out), a frame
#      every 0.2 s (consecutive frames give the fusion stage its latency augmentation);
#   2. the detector on every agent's sweeps (ego, supporter vehicles, RSUs), every 10th frame:
#      9 epochs with one extra block at stride 2, then 3 more grown by the profile's second,
#      then 4 grown by the stride-4 stage (lr 1e-3) and 3 more (lr 5e-4);
#   3. the fusion layer (the attention's query projection and the feed-forward layer) on the
#      frozen detector, every 6th frame, latency 0-600 ms and pose noise, the loss of the
#      boxes hidden from the ego weighed 4 (--hidden-weight; docs/architecture.md, "Fusion
#      trained on the evening's scenes");
#   4. the fused map's own decoder (a copy of the ego's at start), trained with the fusion
#      layer for 4 epochs more, the ego's decoder frozen, the same weight;
#   5. the result and its model card copied into runtime/models/, and the card given the AP of
#      every policy on held-out routes (seed 3) and on the three occlusion scenarios.
# Measured from nothing on the 2 cores of the Zen 5 host (2026-12-25, 650087d): 59.4 minutes
# in all, training 54.8 (datasets 1.1, detector 17.0 + 6.1 + 9.3 + 7.0, fusion 7.0, fused
# decoder 7.1), evaluation 4.6; the fusion stages, re-run at ce4718b with the feature cache
# (train_perception.py --feature-cache-gb, default 12 GiB; 7.4 used), 5.4 + 4.9 minutes: 55.4
# in all, 50.8 training. The evaluation takes 14.0 minutes since it pools about five
# instances of each occlusion scenario (2026-12-25, evening). The detector's first and last steps were 12 and 4 epochs
# before; that recipe took 67.9 minutes (62.2 training) on 2026-12-24 on a host about as fast
# as today's (a detector epoch 2.0 minutes against 1.9), and 49.5 (44.8) that morning, when
# it ran about 1.4x faster. The 60 minutes hold on today's host with 9 to spare, not on a
# much slower one. On a slower host (AMD EPYC family 23, AVX2 only; 2026-12-21, before the
# mirror's faster training forms) a detector epoch took 9.6 minutes with the grown backbone
# and a fusion epoch 4.9, so the recipe of that day took about 3 hours there. Every stage
# checkpoints every epoch, and running this again continues where it stopped (datasets and
# stages already written are kept).
#   tools/train/retrain_perception.sh [WORK_DIR]      (default build/train)
set -euo pipefail
src=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
s2d=${S2D:-$src/build/release/tools/s2d}
work=${1:-$src/build/train}
py=/usr/bin/python3  # Debian's PyTorch; the python3 on PATH may lack it
# Allocators that keep what they free, so that a step's fresh maps do not cost first-touch
# page faults anew (under jemalloc's default decay half the CPU time went to the kernel and
# a fusion step ran 7x slower). The fusion stage: jemalloc told never to return memory. The
# detector stage: glibc kept from returning memory (no trim, mmap only above 32 MB), because
# its many differently sized per-sweep tensors fragment jemalloc without decay: 6 MB more
# each step, 24 GB and the OOM killer in the 6th epoch (2026-12-22); glibc's heap stays at
# 2.2 GB, as fast (80 ms a sample against jemalloc's 83-86, glibc's defaults 98-106).
detector_py="env MALLOC_MMAP_THRESHOLD_=33554432 MALLOC_TRIM_THRESHOLD_=17179869184 MALLOC_TOP_PAD_=268435456 $py"
fusion_py=$py
jemalloc=/usr/lib/x86_64-linux-gnu/libjemalloc.so.2
[ -f "$jemalloc" ] && fusion_py="env LD_PRELOAD=$jemalloc MALLOC_CONF=dirty_decay_ms:-1,muzzy_decay_ms:-1 $py"
train_detector="$detector_py $src/tools/train/train_perception.py"
train_fusion="$fusion_py $src/tools/train/train_perception.py"
[ -x "$s2d" ] || { echo "no $s2d: build first (tools/dev.sh build)" >&2; exit 2; }
mkdir -p "$work"

dataset() {  # NAME SEED FRAMES
  [ -f "$work/$1/meta.json" ] || "$s2d" sil dataset --seed "$2" --sense-every 2 --frames "$3" --out "$work/$1"
}
dataset train1 1 2500
dataset val2 2 600

resume() { [ -f "$1/checkpoint.pt" ] && echo --resume || true; }
# The detector in two steps, as the committed weights were made (theirs longer): 9 epochs with one extra
# stride-2 block, then grown by the profile's second one (starting as the identity, so the
# grown detector starts where the first left off) and trained on for 3 epochs.
shallow="$work/detector_blocks1"
if [ ! -f "$shallow/perception_default.safetensors" ]; then
  $train_detector --train "$work/train1" --val "$work/val2" --every 10 --out "$shallow" --epochs 9 --batch 4 --lr 2e-3 \
    --seed 1 --down-blocks 1 --deep-blocks 0 --note "ego detector, every agent's sweeps" $(resume "$shallow")
fi
detector="$work/detector"
if [ ! -f "$detector/perception_default.safetensors" ]; then
  $train_detector --init "$shallow/perception_default.safetensors" --train "$work/train1" --val "$work/val2" --every 10 \
    --out "$detector" --epochs 3 --batch 4 --lr 5e-4 --seed 1 --deep-blocks 0 \
    --note "ego detector grown by a second extra stride-2 block (identity at start), trained on" $(resume "$detector")
fi
# The stride-4 stage grown into the detector (its merge starting as [I | 0], so the grown
# detector starts where the last one left off), then trained on at a lower rate.
deep="$work/detector_deep"
if [ ! -f "$deep/perception_default.safetensors" ]; then
  $train_detector --init "$detector/perception_default.safetensors" --train "$work/train1" --val "$work/val2" --every 10 \
    --out "$deep" --epochs 4 --batch 4 --lr 1e-3 --seed 1 \
    --note "ego detector grown by the stride-4 stage, trained on" $(resume "$deep")
fi
deeper="$work/detector_deep2"
if [ ! -f "$deeper/perception_default.safetensors" ]; then
  $train_detector --init "$deep/perception_default.safetensors" --train "$work/train1" --val "$work/val2" --every 10 \
    --out "$deeper" --epochs 3 --batch 4 --lr 5e-4 --seed 2 \
    --note "the stride-4 detector trained on" $(resume "$deeper")
fi
fusion="$work/fusion"
if [ ! -f "$fusion/perception_default.safetensors" ]; then
  $train_fusion --stage fusion --init "$deeper/perception_default.safetensors" --train "$work/train1" --val "$work/val2" \
    --every 6 --out "$fusion" --epochs 4 --seed 1 --hidden-weight 4 \
    --note "fusion (query projection, feed-forward layer) on the frozen detector" $(resume "$fusion")
fi
fused="$work/fused_decoder"
if [ ! -f "$fused/perception_default.safetensors" ]; then
  $train_fusion --stage fusion --fused-decoder --init "$fusion/perception_default.safetensors" --train "$work/train1" \
    --val "$work/val2" --every 6 --out "$fused" --epochs 4 --seed 1 --hidden-weight 4 \
    --note "the fused map's own decoder (from the ego's) trained with the fusion layer" $(resume "$fused")
fi
models="$src/runtime/models"
cp "$fused/perception_default.safetensors" "$fused/model_card.json" "$fused/model_card.md" "$models/"
S2D="$s2d" "$src/tools/train/evaluate_perception.sh" "$work"
echo "runtime/models/ updated (weights, model card with the evaluation)"
