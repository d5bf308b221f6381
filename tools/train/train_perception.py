#!/usr/bin/python3
"""Trains the perception mirror (s2d_perception.py) on SIL datasets, in two stages.

    train_perception.py [--stage detector] --train DIR [--train DIR ...] [--val DIR] --out OUT
                        [--profile default] [--epochs N] [--batch B] [--lr LR] [--seed S]
                        [--max-frames N] [--every K] [--agents all|ego] [--resume]
                        [--init WEIGHTS.safetensors [--down-blocks N] [--deep-blocks N]]
    train_perception.py --stage fusion --init WEIGHTS.safetensors --train DIR [--val DIR] --out OUT
                        [--epochs N] [--every K] [--max-latency-frames L] [--pose-noise-m S]
                        [--pose-noise-deg R] [--fused-decoder] [--hidden-weight W] [--resume]

Data: `s2d sil dataset` directories (docs/sil_dataset.md), read with tools/sil/sil_dataset.py.
Stage `detector`: one sample per (frame, agent) with --agents all (ego, supporter vehicles,
RSUs: every agent runs the same encoder, and RSU views are what supporters send), or the
ego's alone; the agent's sweep, shifted to the profile's reference sensor height (RSU poles
are ~5.5 m up; the pillar grid's z range is relative to a 1.8 m roof sensor), is the input;
the targets are the boxes that agent's LiDAR hits at least once, in its sensor frame (true
pose), randomly mirrored in y.

Targets and losses (CenterPoint, Yin et al. CVPR 2021, after CenterNet, Zhou et al. 2019):
  heatmap: per class a Gaussian around each box centre's cell, radius from CenterNet's
           gaussian_radius(l, w in cells, min_overlap 0.1), at least 2 cells;
           loss = the penalty-reduced focal loss (alpha 2, beta 4) over the number of objects;
  boxes:   at each centre cell, the 8 channels of its class (dx, dy, z, log l, log w, log h,
           sin 2 yaw, cos 2 yaw; detection.hpp); loss = L1 summed over the 8, over the number
           of objects, weight 0.25 (CenterPoint's). The doubled angle codes the box's axis:
           the SIL's boxes look the same from front and back, and (sin yaw, cos yaw) of a
           crossing car, +-1 either way, was learnt as about (0, 0).
Fixed seeds (torch, numpy, python); a checkpoint after every epoch (OUT/checkpoint.pt: model,
optimiser, epoch, losses, RNG states), which --resume continues; at the end OUT holds
perception_<profile>.safetensors (the runtime's weights; metadata names the profile) and
model_card.json / model_card.md (profile, data seeds and sizes, epochs, losses).

Stage `fusion` (Eq. 9): the encoder and decoder of --init (a detector-stage export, or a
fusion-stage one to train on) stay frozen (eval mode, no gradients to them) and the fusion
layer learns to merge the supporters' features into the ego's. With --fused-decoder the fused
map gets a decoder of its own (`fused_decoder`, started as a copy of the ego's where --init
has none) trained with the fusion layer; the ego's decoder, which the ego alone and every
supporter's confidence map use, stays as it is. Per ego frame t (every K-th): each supporter
(agents 1.. of frame t, the nearest --max-supporters = 5 within 70 m, as the C++ fusion and evaluator take them) sends the sweep and
reported pose of frame t - k, k drawn uniformly in 0..L when frame t - k belongs to the same
route and holds an agent with the same id (else k = 0), its pose perturbed by Gaussian noise;
every agent is encoded, each supporter's confidence is confidence_map(its own heatmap), and
its features and confidence are warped into the ego frame with the ego's reported pose
(s2d_perception.ego_from_supporter_matrix / warp_to_ego, the C++ affine-warp convention); the
fused map goes through the fused decoder (the ego's where the model has none). Targets: the
boxes any agent of frame t sees, in the ego's sensor frame (true pose). With --hidden-weight W
the training loss terms of the boxes hidden from the ego (the harness's occlusion rule: it hits
them with < 5 points, another agent with >= 20) count W times, over each box's Gaussian square
and at its centre cell: they are the few boxes only fusion can find (a tenth of the targets in
the ego grid of the seed-1 suite's frames) and the ones the collaboration is for. Validation
is clean (k = 0, no pose noise, unweighted); once at the start it also gives the no-fusion
baseline (the ego's features alone through the decoder). The export holds the whole model;
its metadata and the model card name both stages.
"""

import argparse
import datetime
import json
import math
import os
import random
import struct
import sys
import time
from typing import NamedTuple

import numpy as np
import torch
from tqdm import tqdm

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "sil"))
import s2d_perception as sp  # noqa: E402
from sil_dataset import Dataset  # noqa: E402

REG_WEIGHT = 0.25
# Both stages' cards say where their AP comes from (the evaluation is added after training).
METRICS_LINE = ("- Metrics: losses here; AP from `s2d eval perception` "
                "(tools/train/card_eval.py writes it, tools/train/evaluate_perception.sh runs it)")


def gaussian_radius(length, width, min_overlap=0.1):
    """CenterNet's radius (in cells) within which a shifted box keeps IoU >= min_overlap."""
    a1, b1 = 1.0, length + width
    c1 = width * length * (1 - min_overlap) / (1 + min_overlap)
    r1 = (b1 + math.sqrt(b1 ** 2 - 4 * a1 * c1)) / 2
    a2, b2 = 4.0, 2 * (length + width)
    c2 = (1 - min_overlap) * width * length
    r2 = (b2 + math.sqrt(b2 ** 2 - 4 * a2 * c2)) / 2
    a3, b3 = 4 * min_overlap, -2 * min_overlap * (length + width)
    c3 = (min_overlap - 1) * width * length
    r3 = (b3 + math.sqrt(b3 ** 2 - 4 * a3 * c3)) / 2
    return min(r1, r2, r3)


def boxes_in_sensor_frame(frame, agent, reference_height, seen=None):
    """The boxes `agent` sees (or those `seen` selects), in its sensor frame brought to the
    reference height: (M, 7) x, y, z, l, w, h, yaw and (M,) class."""
    boxes, classes = frame["boxes"], frame["boxes.class"]
    if seen is None:
        seen = frame[f"agent{agent}.visibility"] >= 1
    px, py, pyaw = frame[f"agent{agent}.pose_true"]
    b = boxes[seen].astype(np.float64)
    c, s = math.cos(pyaw), math.sin(pyaw)
    dx, dy = b[:, 0] - px, b[:, 1] - py
    out = np.stack([c * dx + s * dy, -s * dx + c * dy, b[:, 2] - reference_height, b[:, 3], b[:, 4], b[:, 5],
                    np.arctan2(np.sin(b[:, 6] - pyaw), np.cos(b[:, 6] - pyaw))], 1)
    return out.astype(np.float32), classes[seen].astype(np.int64)


def make_targets(profile, boxes, classes, box_weights=None):
    """Heatmap, regression and centre-mask targets; with `box_weights` (M,) also a map (C, H, W)
    that weighs each box's loss terms, over its Gaussian's square, by its weight (1 elsewhere;
    the larger weight where squares overlap), else None."""
    rows, cols = sp.grid_shape(profile)
    cell = profile["cell"]
    heat = np.zeros((len(sp.CLASSES), rows, cols), np.float32)
    reg = np.zeros((sp.BOX_CHANNELS * len(sp.CLASSES), rows, cols), np.float32)
    mask = np.zeros((len(sp.CLASSES), rows, cols), np.float32)
    weight = None if box_weights is None else np.ones((len(sp.CLASSES), rows, cols), np.float32)
    for i, ((x, y, z, l, w, h, yaw), cls) in enumerate(zip(boxes, classes)):
        fx, fy = (x - profile["x_min"]) / cell, (y - profile["y_min"]) / cell
        col, row = int(math.floor(fx)), int(math.floor(fy))
        if not (0 <= col < cols and 0 <= row < rows):
            continue
        radius = max(2, int(gaussian_radius(l / cell, w / cell)))
        sigma = (2 * radius + 1) / 6
        ys, xs = np.ogrid[-radius:radius + 1, -radius:radius + 1]
        g = np.exp(-(xs * xs + ys * ys) / (2 * sigma * sigma))
        r0, r1 = max(0, row - radius), min(rows, row + radius + 1)
        c0, c1 = max(0, col - radius), min(cols, col + radius + 1)
        patch = g[r0 - row + radius:r1 - row + radius, c0 - col + radius:c1 - col + radius]
        heat[cls, r0:r1, c0:c1] = np.maximum(heat[cls, r0:r1, c0:c1], patch)
        heat[cls, row, col] = 1.0
        reg[8 * cls:8 * cls + 8, row, col] = [fx - col - 0.5, fy - row - 0.5, z, math.log(l), math.log(w),
                                               math.log(h), math.sin(2 * yaw), math.cos(2 * yaw)]
        mask[cls, row, col] = 1.0
        if weight is not None:
            weight[cls, r0:r1, c0:c1] = np.maximum(weight[cls, r0:r1, c0:c1], box_weights[i])
    return heat, reg, mask, weight


def focal_loss(logits, target, class_weights=None, cell_weights=None):
    """CenterNet's penalty-reduced focal loss, normalised by the number of objects; each class
    channel's terms scaled by `class_weights` (C,) and each cell's by `cell_weights` (B, C, H,
    W) where given."""
    p = torch.sigmoid(logits).clamp(1e-4, 1 - 1e-4)
    pos = target.eq(1).float()
    neg = 1.0 - pos
    pos_loss = -(torch.log(p) * (1 - p) ** 2 * pos)
    neg_loss = -(torch.log(1 - p) * p ** 2 * (1 - target) ** 4 * neg)
    terms = pos_loss + neg_loss
    if class_weights is not None:
        terms = terms * class_weights.view(1, -1, 1, 1)
    if cell_weights is not None:
        terms = terms * cell_weights
    return terms.sum() / pos.sum().clamp(min=1.0)


def box_loss(pred, target, mask, cell_weights=None):
    """L1 over the 8 channels of each object's class at its centre cell (times the cell's
    weight where `cell_weights` is given), over the number of objects."""
    m = mask if cell_weights is None else mask * cell_weights
    m = m.repeat_interleave(sp.BOX_CHANNELS, dim=1)
    return (torch.abs(pred - target) * m).sum() / mask.sum().clamp(min=1.0)


def to_reference_height(points, sensor_height, reference_height):
    """Sweeps from sensors at other heights (RSU poles) are shifted so that the ground lies
    where it lies for the reference sensor: the pillar grid's z range is relative to it."""
    out = np.array(points, dtype=np.float32)
    out[:, 2] += np.float32(sensor_height - reference_height)
    return out


class Samples:
    """One sample per (frame, agent): the agent's sweep at the reference height and the boxes
    it sees. Points are kept and pillarised per step (the grouping costs about a tenth of a
    training step), so random flips come for free."""

    def __init__(self, profile, dirs, max_frames, every, agents):
        self.items, self.sources = [], []
        ref = profile["sensor_height"]
        for d in dirs:
            data = Dataset(d)
            n = len(data) if max_frames is None else min(len(data), max_frames * every)
            picked = range(0, n, every)
            self.sources.append({"dir": os.path.abspath(d), "seed": data.meta.get("seed"),
                                 "source": data.meta.get("source"), "frames": len(picked), "every": every,
                                 "agents": agents})
            for i in tqdm(picked, desc=f"load {os.path.basename(os.path.normpath(d))}", leave=False):
                frame = data.frame(i)
                for a, info in enumerate(frame["meta"]["agents"]):
                    if agents == "ego" and a > 0:
                        break
                    points = to_reference_height(frame[f"agent{a}.points"], info["sensor_height"], ref)
                    boxes, classes = boxes_in_sensor_frame(frame, a, ref)
                    self.items.append((points, boxes, classes))

    def __len__(self):
        return len(self.items)

    def tensors(self, profile, i, flip, angle=0.0):
        """Decorated points, their Pillars and the targets of sample i (mirrored in y if flip,
        then turned by `angle` radians about the sensor's z axis)."""
        points, boxes, classes = self.items[i]
        if flip:
            points = points * np.array([1, -1, 1, 1], np.float32)
            boxes = boxes * np.array([1, -1, 1, 1, 1, 1, -1], np.float32)
        if angle:
            points, boxes = turned(points, boxes, angle)
        pillars = sp.group_points(profile, torch.from_numpy(np.ascontiguousarray(points)))
        heat, reg, mask, _ = make_targets(profile, boxes, classes)
        return (sp.decorate(profile, pillars), pillars, torch.from_numpy(heat), torch.from_numpy(reg),
                torch.from_numpy(mask))


def turned(points, boxes, angle):
    """A sweep (N, 4) and its boxes (M, 7) turned by `angle` radians about the sensor's z axis:
    the global-rotation augmentation of SECOND and PointPillars, so that the road users the
    sweeps hold along the ego's axis also train headings across it."""
    points = points.copy()
    points[:, :2] = points[:, :2] @ rotation(angle).T
    return points, turned_boxes(boxes, angle)


def rotation(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]], np.float32)


def turned_boxes(boxes, angle):
    """Boxes (M, 7) turned by `angle` radians about the sensor's z axis, headings wrapped into
    (-pi, pi]; the array given is left as it was."""
    boxes = boxes.copy()
    boxes[:, :2] = boxes[:, :2] @ rotation(angle).T
    boxes[:, 6] = np.arctan2(np.sin(boxes[:, 6] + angle), np.cos(boxes[:, 6] + angle))
    return boxes


def turned_frame(profile, boxes, ego_pose, angle):
    """The fusion stage's rotation augmentation: the ego's frame turned by `angle` radians about
    its sensor. -> the boxes (M, 7) in the turned frame, the turned frame's pose (the one the
    supporters' maps are warped to), and the pixel matrix that warps the ego's own map into it.
    The encoder's maps are cached per sweep, so the points cannot be turned before it as in
    the detector stage; the ego's map is warped as the supporters' are."""
    frame_pose = (ego_pose[0], ego_pose[1], ego_pose[2] - angle)
    return turned_boxes(boxes, angle), frame_pose, sp.ego_from_supporter_matrix(profile, frame_pose, ego_pose)


def detection_loss(heat, reg, items, class_weights=None, cell_weights=None):
    hm = focal_loss(heat, torch.stack([it[2] for it in items]), class_weights, cell_weights)
    bx = box_loss(reg, torch.stack([it[3] for it in items]), torch.stack([it[4] for it in items]), cell_weights)
    return hm + REG_WEIGHT * bx, hm, bx


def run_epoch(model, samples, order, batch, optimiser=None, desc="", augment=False, class_weights=None,
              rotate_rad=0.0):
    training = optimiser is not None
    model.train(training)
    totals = {"loss": 0.0, "heatmap": 0.0, "box": 0.0}
    steps = 0
    bar = tqdm(range(0, len(order), batch), desc=desc, leave=False)
    with torch.set_grad_enabled(training):
        for start in bar:
            items = [samples.tensors(model.profile, i, augment and random.random() < 0.5,
                                     random.uniform(-rotate_rad, rotate_rad) if augment and rotate_rad > 0 else 0.0)
                     for i in order[start:start + batch]]
            f = model.encode_pillars([it[0] for it in items], [it[1] for it in items])
            heat, reg = model.decode(f)
            loss, hm, bx = detection_loss(heat, reg, items, class_weights)
            if training:
                optimiser.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), 35.0)
                optimiser.step()
            for k, v in (("loss", loss), ("heatmap", hm), ("box", bx)):
                totals[k] += float(v)
            steps += 1
            bar.set_postfix(loss=f"{totals['loss'] / steps:.3f}")
    return {k: v / max(steps, 1) for k, v in totals.items()}


# ---------------------------------------------------------------------------------------------
# Stage `fusion`.


def frame_metadata(path):
    """A frame file's metadata (route, agents) from its header alone (no tensor data read)."""
    with open(path, "rb") as f:
        (length,) = struct.unpack("<Q", f.read(8))
        meta = json.loads(f.read(length).decode("utf-8")).get("__metadata__", {})
    return {"frame": int(meta["frame"]), "route": meta.get("route", ""), "agents": json.loads(meta["agents"])}


# kernels/include/s2d/kernels/attention.hpp kMaxAgents = 6: the C++ fusion (and the evaluator,
# sim_harness/src/perception_eval.cpp) takes the ego and the nearest 5 supporters within
# OpenCOOD's communication range of 70 m.
MAX_SUPPORTERS = 5
COMMUNICATION_RANGE_M = 70.0
# The harness's occlusion rule (OcclusionRule in suite.hpp, the evaluator's "occluded" boxes):
# hidden from the ego = it hits the box with fewer than 5 points and another agent with >= 20.
EGO_BLIND_POINTS = 5
OTHER_SEES_POINTS = 20


def in_grid(profile, boxes):
    """(M,) bool: the boxes (M, 7) whose centre lies in the profile's grid (they get targets)."""
    rows, cols = sp.grid_shape(profile)
    fx = (boxes[:, 0] - profile["x_min"]) / profile["cell"]
    fy = (boxes[:, 1] - profile["y_min"]) / profile["cell"]
    return (fx >= 0) & (fx < cols) & (fy >= 0) & (fy < rows)


def hidden_from_ego(frame, seen):
    """(M,) bool over the boxes `seen` selects: those the occlusion rule calls hidden from the ego."""
    agents = frame["meta"]["agents"]
    ego = frame["agent0.visibility"][seen]
    others = np.zeros_like(ego)
    for a in range(1, len(agents)):
        others = np.maximum(others, frame[f"agent{a}.visibility"][seen])
    return (ego < EGO_BLIND_POINTS) & (others >= OTHER_SEES_POINTS)


class FeatureCache:
    """What the frozen detector makes of one agent's sweep of one frame, kept across the
    fusion stage's epochs: its features with, for a supporter, its confidence map (D + 1, H,
    W; the ego's D, H, W), and its reported pose, by (dataset dir, frame, agent). The stage
    trains only what comes after them, so encoding a sweep again gives the same maps; reading
    the frame, grouping its points and the encoder were two thirds of a training step
    (2026-12-25: 5.3 of 8.1 s for 32 frames). Kept in half precision (11 significant bits:
    the fused map of test_feature_cache.py moves by 4.4e-4 of its largest value), up to
    budget_bytes; past it, sweeps are encoded anew each time."""

    def __init__(self, budget_bytes, dtype=torch.float16):
        self.entries, self.bytes, self.budget, self.dtype = {}, 0, budget_bytes, dtype
        self.value_bytes = torch.tensor([], dtype=dtype).element_size()
        self.hits = self.misses = 0

    def get(self, key):
        entry = self.entries.get(key)
        if entry is None:
            self.misses += 1
        else:
            self.hits += 1
        return entry

    def put(self, key, maps, pose):
        size = maps.numel() * self.value_bytes
        if key in self.entries or self.bytes + size > self.budget:
            return
        self.entries[key] = (maps.to(self.dtype), pose)
        self.bytes += size


class Sweep(NamedTuple):
    """One agent's sweep in a fusion sample: its cache key, and either its decorated points and
    Pillars (to encode) or the cached maps."""
    key: tuple
    feats: torch.Tensor = None
    pillars: sp.Pillars = None
    cached: torch.Tensor = None


class FusionSamples:
    """One sample per selected ego frame t: the ego, the supporters of frame t (the nearest
    max_supporters by true distance, as the C++ evaluator picks them) and, per supporter,
    where its sweep of frame t - k lies for k = 0..L (None where frame t - k is of another
    route or lacks the agent's id). Frames are read per step (~10 ms each) unless `cache`
    (a FeatureCache) holds what the detector made of their sweeps."""

    def __init__(self, profile, dirs, max_frames, every, max_latency, max_supporters=MAX_SUPPORTERS,
                 hidden_weight=1.0, cache=None, rotate_rad=0.0):
        self.datasets, self.items, self.sources = [], [], []
        self.dirs = [os.path.abspath(d) for d in dirs]
        self.max_latency = max_latency
        self.hidden_weight = hidden_weight
        self.rotate_rad = rotate_rad
        self.cache = cache
        ref = profile["sensor_height"]
        for di, d in enumerate(dirs):
            data = Dataset(d)
            self.datasets.append(data)
            n = len(data) if max_frames is None else min(len(data), max_frames * every)
            picked = range(0, n, every)
            metas = {}

            def meta(i):
                if i not in metas:
                    metas[i] = frame_metadata(data.files[i])
                return metas[i]

            supporters = available = dropped = grid_boxes = hidden_boxes = 0
            for t in tqdm(picked, desc=f"load {os.path.basename(os.path.normpath(d))}", leave=False):
                frame = data.frame(t)
                agents = frame["meta"]["agents"]
                seen = np.zeros(frame["boxes"].shape[0], bool)
                for a in range(len(agents)):
                    seen |= frame[f"agent{a}.visibility"] >= 1
                boxes, classes = boxes_in_sensor_frame(frame, 0, ref, seen=seen)
                hidden = hidden_from_ego(frame, seen)
                inside = in_grid(profile, boxes)
                grid_boxes += int(inside.sum())
                hidden_boxes += int((hidden & inside).sum())
                ex, ey, _ = frame["agent0.pose_true"]
                def distance(a):
                    return math.hypot(frame[f"agent{a}.pose_true"][0] - ex, frame[f"agent{a}.pose_true"][1] - ey)

                near = sorted((a for a in range(1, len(agents)) if distance(a) <= COMMUNICATION_RANGE_M), key=distance)
                dropped += max(0, len(near) - max_supporters)
                sups = []
                for a in sorted(near[:max_supporters]):
                    info = agents[a]
                    options = [(t, a, info["sensor_height"])]
                    for k in range(1, max_latency + 1):
                        option = None
                        if t - k >= 0 and meta(t - k)["route"] == frame["meta"]["route"]:
                            for j, other in enumerate(meta(t - k)["agents"]):
                                if other["id"] == info["id"]:
                                    option = (t - k, j, other["sensor_height"])
                                    break
                        options.append(option)
                    sups.append(options)
                    supporters += 1
                    available += sum(o is not None for o in options[1:])
                self.items.append({"dataset": di, "frame": t, "ego_height": agents[0]["sensor_height"],
                                   "boxes": boxes, "classes": classes, "hidden": hidden, "supporters": sups})
            self.sources.append({"dir": os.path.abspath(d), "seed": data.meta.get("seed"),
                                 "source": data.meta.get("source"), "frames": len(picked), "every": every,
                                 "supporters": supporters, "max_supporters": max_supporters,
                                 "supporters_dropped_as_farther": dropped,
                                 "boxes_in_ego_grid": grid_boxes, "of_them_hidden_from_ego": hidden_boxes,
                                 "latency_options_available": f"{available} of {supporters * max_latency}"})

    def __len__(self):
        return len(self.items)

    def tensors(self, profile, i, augment, noise_m=0.0, noise_rad=0.0):
        """Sample i: the Sweep of every agent (ego first), the supporters' ego-from-supporter
        pixel matrices (S, 2, 3), targets, the latencies used, the box weights, and the matrix
        that turns the ego's own map (None when unturned). augment: latency k ~ U{0..L} (k = 0
        where t - k is not available), pose noise, and with rotate_rad the frame turned."""
        item = self.items[i]
        data = self.datasets[item["dataset"]]
        ref = profile["sensor_height"]
        frames = {}

        def sweep(j, a, height):
            key = (self.dirs[item["dataset"]], j, a)
            entry = self.cache.get(key) if self.cache is not None else None
            if entry is not None:
                return Sweep(key, cached=entry[0]), entry[1]
            if j not in frames:
                frames[j] = data.frame(j)
            f = frames[j]
            points = to_reference_height(f[f"agent{a}.points"], height, ref)
            grouped = sp.group_points(profile, torch.from_numpy(np.ascontiguousarray(points)))
            return Sweep(key, sp.decorate(profile, grouped), grouped), f[f"agent{a}.pose_reported"]

        ego, ego_pose = sweep(item["frame"], 0, item["ego_height"])
        sweeps, poses, matrices, latencies = [ego], [ego_pose], [], []
        boxes, frame_pose, turn_ego = item["boxes"], ego_pose, None
        if augment and self.rotate_rad > 0:
            boxes, frame_pose, turn_ego = turned_frame(profile, boxes, ego_pose,
                                                       random.uniform(-self.rotate_rad, self.rotate_rad))
        for options in item["supporters"]:
            k = int(np.random.randint(0, self.max_latency + 1)) if augment else 0
            if options[k] is None:
                k = 0
            s, reported = sweep(*options[k])
            pose = np.array(reported, np.float64)
            if augment:
                pose = pose + np.random.normal(0.0, 1.0, 3) * np.array([noise_m, noise_m, noise_rad])
            matrices.append(sp.ego_from_supporter_matrix(profile, frame_pose, pose))
            latencies.append(k)
            sweeps.append(s)
            poses.append(reported)
        box_weights = None
        if self.hidden_weight != 1.0:
            box_weights = np.where(item["hidden"], np.float32(self.hidden_weight), np.float32(1.0))
        heat, reg, mask, weight = make_targets(profile, boxes, item["classes"], box_weights)
        mats = torch.stack(matrices) if matrices else torch.zeros(0, 2, 3)
        return (sweeps, poses, torch.from_numpy(heat), torch.from_numpy(reg), torch.from_numpy(mask), mats, latencies,
                None if weight is None else torch.from_numpy(weight), turn_ego)


def detector_maps(model, items, cache=None):
    """The frozen detector's maps of every Sweep of `items`, in order: the ego's features
    (D, H, W), a supporter's with its confidence map (D + 1, H, W). Only the sweeps not
    cached are encoded (in one batch); `cache` then keeps them."""
    maps = [s.cached.float() if s.cached is not None else None for it in items for s in it[0]]
    is_ego = [k == 0 for it in items for k in range(len(it[0]))]
    todo = [n for n, m in enumerate(maps) if m is None]
    if todo:
        sweeps = [s for it in items for s in it[0]]
        poses = [p for it in items for p in it[1]]
        f = model.encode_pillars([sweeps[n].feats for n in todo], [sweeps[n].pillars for n in todo])
        sup = torch.tensor([not is_ego[n] for n in todo])
        if bool(sup.any()):  # supporters: confidence from their own heatmaps (the ego decoder, as in C++)
            conf = sp.confidence_map(model.decoder(f[sup])[0])
            with_conf = torch.cat([f[sup], conf], 1)
        supporter = 0
        for r, n in enumerate(todo):
            if is_ego[n]:
                maps[n] = f[r]
            else:
                maps[n] = with_conf[supporter]
                supporter += 1
            if cache is not None:
                cache.put(sweeps[n].key, maps[n], poses[n])
    return maps


def fuse(model, items, grad, cache=None):
    """The frozen detector's maps of every agent of `items` (detector_maps), the supporters'
    features and confidences warped into their ego's frame and fused: -> fused (B, D, H, W)
    and the egos' own features."""
    with torch.no_grad():
        model.pfn.eval()
        model.backbone.eval()
        model.decoder.eval()
        maps = detector_maps(model, items, cache)
        counts = [len(it[0]) for it in items]
        firsts = [sum(counts[:b]) for b in range(len(items))]
        ego_feats = torch.stack([maps[n] if it[8] is None else sp.warp_to_ego(maps[n].unsqueeze(0), it[8])[0]
                                 for n, it in zip(firsts, items)])
        sup_maps = [m for n, m in enumerate(maps) if n not in firsts]
        if sup_maps:
            warped = sp.warp_to_ego(torch.stack(sup_maps), torch.cat([it[5] for it in items]))
    _, d, h, w = ego_feats.shape
    fused, offset = [], 0
    with torch.set_grad_enabled(grad):
        for it, a in zip(items, counts):
            own = ego_feats[len(fused)].unsqueeze(0)
            ws = warped[offset:offset + a - 1] if a > 1 else torch.zeros(0, d + 1, h, w)
            offset += a - 1
            feats = torch.cat([own, ws[:, :d]], 0)
            conf = torch.cat([torch.ones(1, 1, h, w), ws[:, d:]], 0)
            fused.append(model.fusion(feats, conf=conf))
    return torch.cat(fused), ego_feats


def run_fusion_epoch(model, samples, order, batch, optimiser=None, desc="", augment=None, baseline=False):
    """One pass; augment = (noise_m, noise_rad) or None (clean: k = 0, no noise). With
    baseline, also the loss of the egos' features alone through the decoder (no fusion)."""
    training = optimiser is not None
    trainable = [p for p in model.parameters() if p.requires_grad]
    keys = ("loss", "heatmap", "box")
    totals = {k: 0.0 for k in keys}
    base = {k: 0.0 for k in keys}
    steps, frames, latency_sum, latency_count = 0, 0, 0, 0
    started = time.time()
    bar = tqdm(range(0, len(order), batch), desc=desc, leave=False)
    for start in bar:
        items = [samples.tensors(model.profile, i, augment is not None, *(augment or (0.0, 0.0)))
                 for i in order[start:start + batch]]
        fused, ego_feats = fuse(model, items, training, samples.cache)
        with torch.set_grad_enabled(training):
            # Batch-norm statistics move only in a decoder that is being trained.
            heads = model.fused_heads()
            heads.train(training and heads is model.fused_decoder)
            heat, reg = heads(fused)
            heads.eval()
            weights = None if items[0][7] is None else torch.stack([it[7] for it in items])
            loss, hm, bx = detection_loss(heat, reg, items, cell_weights=weights)
        if training:
            optimiser.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(trainable, 35.0)
            optimiser.step()
        for k, v in zip(keys, (loss, hm, bx)):
            totals[k] += float(v)
        if baseline:
            with torch.no_grad():
                for k, v in zip(keys, detection_loss(*model.decoder(ego_feats), items)):
                    base[k] += float(v)
        steps += 1
        frames += len(items)
        for it in items:
            latency_sum += sum(it[6])
            latency_count += len(it[6])
        bar.set_postfix(loss=f"{totals['loss'] / steps:.3f}")
    out = {k: v / max(steps, 1) for k, v in totals.items()}
    out["seconds_per_frame"] = round((time.time() - started) / max(frames, 1), 3)
    out["mean_latency_frames"] = round(latency_sum / max(latency_count, 1), 3)
    if baseline:
        out = {"fusion": out, "no_fusion": {k: v / max(steps, 1) for k, v in base.items()}}
    return out


def seed_everything(seed):
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


MODEL = "s2d perception (PointPillars encoder, CenterPoint-style heads, attention fusion)"


def _sources_text(sources):
    return "; ".join(f"{s['dir']} (seed {s['seed']}, {s['frames']} frames, every {s.get('every', 1)})" for s in sources)


def _write_card(out, card, lines):
    with open(os.path.join(out, "model_card.json"), "w", encoding="utf-8") as f:
        json.dump(card, f, indent=2)
    with open(os.path.join(out, "model_card.md"), "w", encoding="utf-8") as f:
        f.write("\n".join(lines))


def _started_from_text(stage):
    """How a detector stage that began from earlier weights began, for the cards' prose."""
    start = stage.get("started_from")
    if not start:
        return ""
    grown = start.get("grown_by") or []
    return (f", starting from a detector trained for {start.get('epochs')} epoch(s) (seed {start.get('seed')}) on "
            + _sources_text((start.get("data") or {}).get("train", []))
            + (f" with {start.get('down_blocks')} extra block(s) at stride 2" if start.get("down_blocks") is not None else "")
            + (f" and {start.get('deep_blocks')} at stride 4" if start.get("deep_blocks") else "")
            + (f", grown by {', '.join(grown)} (starting with the file's outputs)" if grown else "")
            + _started_from_text(start))


def write_model_card(out, args, profile, train, val, history, weights_name, started_from=None):
    """The card of a detector-stage run (stage 1 of 2)."""
    stage = {"stage": "detector", "trained": "encoder + decoder (ego detector)", "epochs": len(history),
             "batch": args.batch, "lr": args.lr, "seed": args.seed, "agents": args.agents,
             "down_blocks": profile["down_blocks"], "deep_blocks": profile["deep_blocks"],
             **({"heatmap_class_weights": dict(zip(sp.CLASSES, args.class_weights))} if args.class_weights else {}),
             "augmentation": "mirrored in y with p 0.5" + (f", turned by U(-{args.rotate_deg:g}, {args.rotate_deg:g}) "
                                                           "degrees about z" if args.rotate_deg else ""),
             "data": {"train": train.sources, "val": val.sources if val else []},
             "last_epoch": history[-1] if history else None}
    if started_from:
        stage["started_from"] = started_from
    card = {
        "model": MODEL,
        "profile": profile,
        "weights": weights_name,
        "trained": {"epochs": len(history), "batch": args.batch, "lr": args.lr, "seed": args.seed,
                    "stage": "ego detector only (encoder + decoder); the fusion layer keeps its initial weights"},
        "stages": [stage],
        "data": {"train": train.sources, "val": val.sources if val else []},
        "losses": history,
        "torch": torch.__version__,
        "written": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "note": args.note,
    }
    last = history[-1] if history else {}
    lines = [f"# Model card: s2d perception, profile `{profile['name']}`", "",
             f"- Weights: `{weights_name}` (safetensors; metadata names the profile)",
             f"- Training: {len(history)} epochs, batch {args.batch}, Adam lr {args.lr}, seed {args.seed};"
             " ego detector only (stage 1 of 2)" + _started_from_text(stage)
             + ("; the fusion layer is carried from the start weights" if started_from else "; the fusion layer is untrained"),
             "- Data: " + _sources_text(train.sources),
             "- Held out: " + (_sources_text(val.sources) if val else "none"),
             f"- Last epoch: {json.dumps(last)}",
             METRICS_LINE,
             f"- Note: {args.note}", ""]
    _write_card(out, card, lines)


def detector_stage_of(init, metadata):
    """What trained --init's encoder and decoder, from its metadata: a detector run's export
    ("train", "epochs", "seed"), or a fusion export (its "detector" entry); the last epoch's
    losses from the model card beside it when that card describes this file."""
    path = os.path.abspath(init)
    stage = {"stage": "detector", "weights": path}
    blocks = sp.signature_blocks(metadata.get("geometry"))
    if blocks is not None:
        stage["down_blocks"] = blocks
        stage["deep_blocks"] = sp.signature_deep_blocks(metadata.get("geometry"))
    if "detector" in metadata:
        stage.update(json.loads(metadata["detector"]))
        stage["weights"] = path
        stage["via"] = "carried from an earlier fusion export; its fusion layer was retrained here"
    elif all(k in metadata for k in ("train", "epochs", "seed")):
        stage.update({"trained": "encoder + decoder (ego detector)", "epochs": int(metadata["epochs"]),
                      "seed": int(metadata["seed"]), "data": {"train": json.loads(metadata["train"])},
                      "note": metadata.get("note", "")})
        if "started_from" in metadata:
            stage["started_from"] = json.loads(metadata["started_from"])
    else:
        stage.update({"trained": "unknown: the init weights carry no detector-run metadata (train, epochs, seed)",
                      "note": metadata.get("note", "")})
        return stage
    card_path = os.path.join(os.path.dirname(path), "model_card.json")
    try:
        with open(card_path, encoding="utf-8") as f:
            card = json.load(f)
        if card.get("weights") == os.path.basename(path) and "last_epoch" not in stage:
            stages = card.get("stages") or []
            if stages and stages[0].get("stage") == "detector" and stages[0].get("last_epoch"):
                stage["last_epoch"] = stages[0]["last_epoch"]
            elif not stages and card.get("losses"):
                stage["last_epoch"] = card["losses"][-1]
    except (OSError, ValueError):
        pass
    return stage


def write_fusion_model_card(out, args, profile, detector, fusion, weights_name):
    """The card of a fusion-stage run: stage 1 (detector, from --init) and stage 2 (fusion)."""
    history, baseline = fusion["losses"], fusion["baseline"]
    decoder = "frozen" + (", the fused map decoded by a decoder of its own trained here" if args.fused_decoder else "")
    if detector["trained"].startswith("unknown"):
        first = "Stage 1 (detector): UNKNOWN - the init weights carry no detector-run metadata"
    else:
        first = (f"Stage 1 (detector): encoder + decoder trained as the ego detector for {detector.get('epochs')} "
                 f"epoch(s) (seed {detector.get('seed')}) on "
                 + _sources_text((detector.get("data") or {}).get("train", []))
                 + _started_from_text(detector)
                 + (f" (its note: {detector['note']})" if detector.get("note") else ""))
    earlier = fusion.get("continues")

    def weighed(run):
        return f", the boxes hidden from the ego weighed {run['hidden_weight']}" if run.get("hidden_weight") else ""

    before = (f", continuing the init's fusion layer ({earlier.get('trained')}, {earlier.get('epochs')} epoch(s), seed "
              f"{earlier.get('seed')}{weighed(earlier)}, from {earlier.get('init')})" if earlier else "")
    second = (f"Stage 2 (fusion): the fusion layer{' and the fused decoder' if args.fused_decoder else ''} trained for {len(history)} epoch(s){before} (Adam lr {fusion['lr']}, batch "
              f"{fusion['batch']}, seed {fusion['seed']}) on {_sources_text(fusion['data']['train'])}; encoder frozen, "
              f"decoder {decoder}; supporters' latency 0..{fusion['augmentation']['max_latency_frames']} frames, "
              f"pose noise {fusion['augmentation']['pose_noise_m']} m / {fusion['augmentation']['pose_noise_deg']} deg"
              f"{weighed(fusion)}")
    card = {
        "model": MODEL,
        "profile": profile,
        "weights": weights_name,
        "trained": first + ". " + second + ".",
        "stages": [detector, fusion],
        "torch": torch.__version__,
        "written": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "note": args.note,
    }
    last = history[-1] if history else {}
    base = baseline.get("val_no_fusion")
    lines = [f"# Model card: s2d perception, profile `{profile['name']}`", "",
             f"- Weights: `{weights_name}` (safetensors; the whole model: encoder, decoder, fusion)",
             f"- {first}",
             f"  (init weights `{fusion['init']}`)",
             f"- {second}",
             f"- Trainable in stage 2: {', '.join(fusion['trainable'])}",
             "- Fusion data: " + _sources_text(fusion["data"]["train"]),
             "- Held out: " + (_sources_text(fusion["data"]["val"]) if fusion["data"]["val"] else "none")
             + " (clean: no latency, no pose noise)",
             "- Val loss, no fusion (ego features alone through the decoder): "
             + (f"{base['loss']:.4f}" if base else "n/a")
             + "; fusion before training: "
             + (f"{baseline['val_fusion_init']['loss']:.4f}" if baseline.get("val_fusion_init") else "n/a")
             + "; fusion after the last epoch: " + (f"{last['val']['loss']:.4f}" if "val" in last else "n/a"),
             f"- Last epoch: {json.dumps(last)}",
             METRICS_LINE,
             f"- Note: {args.note}", ""]
    _write_card(out, card, lines)


def save_checkpoint(path, state):
    torch.save(dict(state, rng={"python": random.getstate(), "numpy": np.random.get_state(),
                                "torch": torch.get_rng_state()}), path + ".tmp")
    os.replace(path + ".tmp", path)


def load_checkpoint(path, profile, stage):
    if not os.path.exists(path):
        raise SystemExit(f"train_perception.py: --resume but no {path}")
    state = torch.load(path)
    if state["profile"] != profile["name"]:
        raise SystemExit(f"{path}: profile {state['profile']!r}, not {profile['name']!r}")
    if state.get("stage", "detector") != stage:
        raise SystemExit(f"{path}: a {state.get('stage', 'detector')}-stage checkpoint, not {stage}")
    random.setstate(state["rng"]["python"])
    np.random.set_state(state["rng"]["numpy"])
    torch.set_rng_state(state["rng"]["torch"])
    return state


def cosine_lr(optimiser, lr, epoch, epochs):
    # Cosine decay by epoch: a function of the epoch alone, so --resume needs no state.
    for group in optimiser.param_groups:
        group["lr"] = lr * 0.5 * (1 + math.cos(math.pi * epoch / epochs))


def train_detector(args, profile):
    if args.down_blocks is not None:
        profile = dict(profile, down_blocks=args.down_blocks)
    if args.deep_blocks is not None:
        profile = dict(profile, deep_blocks=args.deep_blocks)
    model, grown, started_from = sp.PerceptionModel(profile), [], None
    if args.init:
        model, grown = sp.grow_from_safetensors(args.init, profile)
        started_from = detector_stage_of(args.init, sp.s2d_safetensors.load(args.init)[1])
        started_from.pop("via", None)  # about that file's own fusion stage, not this run
        started_from["grown_by"] = grown
        tqdm.write(f"starting from {args.init}" + (f"; grown by {', '.join(grown)} (the file's outputs at start)"
                                                   if grown else ""))
    optimiser = torch.optim.Adam(model.parameters(), lr=args.lr)
    history, first_epoch = [], 0
    checkpoint = os.path.join(args.out, "checkpoint.pt")
    if args.resume:
        state = load_checkpoint(checkpoint, profile, "detector")
        model.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimiser"])
        history, first_epoch = state["history"], state["epoch"]

    train = Samples(profile, args.train, args.max_frames, args.every, args.agents)
    val = Samples(profile, args.val, args.max_frames, args.every, args.agents) if args.val else None
    # Training only: validation losses stay comparable with unweighted runs.
    class_weights = torch.tensor(args.class_weights, dtype=torch.float32) if args.class_weights else None
    epochs = tqdm(range(first_epoch, args.epochs), desc="epochs", initial=first_epoch, total=args.epochs)
    for epoch in epochs:
        cosine_lr(optimiser, args.lr, epoch, args.epochs)
        order = torch.randperm(len(train)).tolist()
        record = {"epoch": epoch + 1, "train": run_epoch(model, train, order, args.batch, optimiser, f"train {epoch + 1}",
                                                                 augment=True, class_weights=class_weights,
                                                                 rotate_rad=math.radians(args.rotate_deg))}
        if val:
            record["val"] = run_epoch(model, val, list(range(len(val))), args.batch, None, f"val {epoch + 1}")
        history.append(record)
        epochs.set_postfix(loss=f"{record['train']['loss']:.3f}")
        tqdm.write(json.dumps(record))
        save_checkpoint(checkpoint, {"stage": "detector", "profile": profile["name"], "model": model.state_dict(),
                                     "optimiser": optimiser.state_dict(), "epoch": epoch + 1, "history": history})
    model.eval()
    weights_name = f"perception_{profile['name']}.safetensors"
    sp.export_safetensors(model, os.path.join(args.out, weights_name),
                          {"stage": "detector", "epochs": str(len(history)), "seed": str(args.seed),
                           "train": json.dumps(train.sources), "note": args.note or "trained by train_perception.py",
                           **({"started_from": json.dumps(started_from)} if started_from else {})})
    write_model_card(args.out, args, profile, train, val, history, weights_name, started_from)
    print(json.dumps({"out": args.out, "epochs": len(history), "last": history[-1] if history else None}))


def train_fusion(args, profile):
    init = os.path.abspath(args.init)
    model = sp.load_safetensors(init, profile)
    _, init_meta = sp.s2d_safetensors.load(init)
    if init_meta.get("heading") != sp.HEADING_CODE:
        # Its decoder stays frozen here, so it would go on coding the heading its own way.
        sys.exit(f"{init}: its decoder regresses the heading as {init_meta.get('heading', 'sin yaw, cos yaw')!r}, "
                 f"not {sp.HEADING_CODE!r}: train it with --stage detector --init first")
    detector = detector_stage_of(init, init_meta)
    # A fusion export as --init: its fusion layer is trained on, and the card says so.
    earlier = json.loads(init_meta["fusion"]) if "fusion" in init_meta else None
    for p in model.parameters():
        p.requires_grad_(False)
    if args.fused_decoder:
        model.add_fused_decoder()
    elif model.fused_decoder is not None:
        raise SystemExit(f"{init} has a fused decoder: pass --fused-decoder to train it with the fusion layer")
    trainable_modules = [("fusion", model.fusion)] + ([(sp.FUSED_DECODER, model.fused_decoder)]
                                                      if args.fused_decoder else [])
    trainable = []
    for prefix, module in trainable_modules:
        for name, p in module.named_parameters():
            p.requires_grad_(True)
            trainable.append(f"{prefix}.{name}")
    optimiser = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=args.lr)
    noise = (args.pose_noise_m, math.radians(args.pose_noise_deg))
    history, first_epoch, baseline = [], 0, {}
    checkpoint = os.path.join(args.out, "checkpoint.pt")
    if args.resume:
        state = load_checkpoint(checkpoint, profile, "fusion")
        if state["init"] != init:
            raise SystemExit(f"{checkpoint}: started from {state['init']}, not {init}")
        model.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimiser"])
        history, first_epoch, baseline = state["history"], state["epoch"], state["baseline"]

    cache = FeatureCache(args.feature_cache_gb * 2**30) if args.feature_cache_gb > 0 else None
    train = FusionSamples(profile, args.train, args.max_frames, args.every, args.max_latency_frames, args.max_supporters,
                          args.hidden_weight, cache, math.radians(args.rotate_deg))
    val = (FusionSamples(profile, args.val, args.max_frames, args.every, args.max_latency_frames, args.max_supporters,
                         cache=cache)
           if args.val else None)
    if val and not baseline:
        both = run_fusion_epoch(model, val, list(range(len(val))), args.batch, None, "val baseline", baseline=True)
        baseline = {"val_no_fusion": both["no_fusion"], "val_fusion_init": both["fusion"]}
        tqdm.write(f"val loss without fusion {baseline['val_no_fusion']['loss']:.4f}, "
                   f"with the untrained fusion {baseline['val_fusion_init']['loss']:.4f}")
    epochs = tqdm(range(first_epoch, args.epochs), desc="epochs", initial=first_epoch, total=args.epochs)
    for epoch in epochs:
        cosine_lr(optimiser, args.lr, epoch, args.epochs)
        order = torch.randperm(len(train)).tolist()
        record = {"epoch": epoch + 1,
                  "train": run_fusion_epoch(model, train, order, args.batch, optimiser, f"train {epoch + 1}",
                                            augment=noise)}
        if val:
            record["val"] = run_fusion_epoch(model, val, list(range(len(val))), args.batch, None, f"val {epoch + 1}")
        if cache is not None:
            record["feature_cache"] = {"gib": round(cache.bytes / 2**30, 2), "sweeps": len(cache.entries),
                                       "hit_share": round(cache.hits / max(cache.hits + cache.misses, 1), 3)}
        history.append(record)
        epochs.set_postfix(loss=f"{record['train']['loss']:.3f}")
        tqdm.write(json.dumps(record))
        save_checkpoint(checkpoint, {"stage": "fusion", "profile": profile["name"], "init": init,
                                     "model": model.state_dict(), "optimiser": optimiser.state_dict(),
                                     "epoch": epoch + 1, "history": history, "baseline": baseline})
    model.eval()
    weights_name = f"perception_{profile['name']}.safetensors"
    augmentation = {"max_latency_frames": args.max_latency_frames,
                    "frame_interval_s": train.datasets[0].meta.get("frame_interval_s"),
                    "latency": "per supporter k ~ U{0..L} frames; k = 0 where frame t - k is of another route or "
                               "lacks the supporter's id",
                    "pose_noise_m": args.pose_noise_m, "pose_noise_deg": args.pose_noise_deg,
                    "pose_noise": "Gaussian on each supporter's reported x, y (m) and yaw (deg)",
                    "max_supporters": args.max_supporters,
                    **({"rotate_deg": args.rotate_deg, "rotation": "the frame turned by U(-R, R) degrees about the "
                        "ego's sensor: boxes turned, the ego's map warped into it, supporters' warps composed"}
                       if args.rotate_deg else {})}
    fusion = {"stage": "fusion", "init": init, "trained": "fusion layer" + (" + fused decoder" if args.fused_decoder else ""),
              "frozen": "encoder (pfn, backbone), decoder",
              "trainable": trainable, "epochs": len(history), "batch": args.batch, "lr": args.lr, "seed": args.seed,
              "data": {"train": train.sources, "val": val.sources if val else []},
              "targets": "boxes seen by any agent of the frame, in the ego's sensor frame (true pose)",
              "augmentation": augmentation, "fused_decoder": args.fused_decoder,
              "feature_cache_gib": args.feature_cache_gb,
              **({"hidden_weight": args.hidden_weight, "hidden": "training loss terms of the boxes hidden from the "
                  "ego (it hits < 5 points, another agent >= 20) weighed this much; validation unweighted"}
                 if args.hidden_weight != 1.0 else {}),
              **({"continues": {k: earlier.get(k) for k in ("trained", "epochs", "lr", "seed", "hidden_weight", "init", "data")
                                if k in earlier}}
                 if earlier else {}),
              "val": "clean (k = 0, no pose noise)", "baseline": baseline, "losses": history}
    summary = {k: v for k, v in fusion.items() if k not in ("losses", "baseline")}
    summary["last_epoch"] = history[-1] if history else None
    sp.export_safetensors(model, os.path.join(args.out, weights_name),
                          {"stage": "fusion", "stages": "detector,fusion", "init": init,
                           "detector": json.dumps(detector), "fusion": json.dumps(summary),
                           "note": args.note or "trained by train_perception.py (detector, then fusion stage)"})
    write_fusion_model_card(args.out, args, profile, detector, fusion, weights_name)
    print(json.dumps({"out": args.out, "epochs": len(history), "baseline": baseline,
                      "last": history[-1] if history else None}))


def class_weights_arg(text):
    try:
        weights = [float(v) for v in text.split(",")]
    except ValueError:
        weights = []
    if len(weights) != len(sp.CLASSES) or not all(math.isfinite(w) and w > 0 for w in weights):
        raise argparse.ArgumentTypeError(f"{text!r}: {len(sp.CLASSES)} positive numbers, comma-separated "
                                         f"({', '.join(sp.CLASSES)})")
    return weights


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stage", default="detector", choices=("detector", "fusion"),
                    help="detector: encoder + decoder on every agent's sweep (default); fusion: the fusion layer "
                         "on top of --init's frozen encoder and decoder")
    ap.add_argument("--train", action="append", required=True, help="SIL dataset directory (repeatable)")
    ap.add_argument("--val", action="append", default=[], help="held-out SIL dataset directory (repeatable)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--profile", default="default", choices=sorted(sp.PROFILES))
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--lr", type=float, default=None, help="Adam learning rate (default 2e-3 detector, 1e-3 fusion)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--max-frames", type=int, default=None, help="at most N frames per dataset (after --every)")
    ap.add_argument("--every", type=int, default=1, help="take every K-th frame of a dataset")
    ap.add_argument("--agents", default="all", choices=("all", "ego"),
                    help="detector stage: train on every agent's sweep (ego, supporter vehicles, RSUs; default) "
                         "or the ego's")
    ap.add_argument("--init", default=None,
                    help="fusion stage: the detector's weights (safetensors); detector stage: weights to start "
                         "from, backbone blocks they lack starting as identities")
    ap.add_argument("--down-blocks", type=int, default=None,
                    help="detector stage: this many extra stride-2 blocks instead of the profile's (weights to "
                         "grow from with --init; the runtime loads only the profile's own)")
    ap.add_argument("--deep-blocks", type=int, default=None,
                    help="detector stage: this many stride-4 blocks instead of the profile's (0: no stride-4 stage; "
                         "weights to grow from with --init)")
    ap.add_argument("--max-latency-frames", type=int, default=3,
                    help="fusion stage: a supporter's data is 0..L frames old (default 3: 0-600 ms at 0.2 s)")
    ap.add_argument("--pose-noise-m", type=float, default=0.2, help="fusion stage: sigma of a supporter's x, y noise")
    ap.add_argument("--pose-noise-deg", type=float, default=0.2, help="fusion stage: sigma of a supporter's yaw noise")
    ap.add_argument("--max-supporters", type=int, default=MAX_SUPPORTERS,
                    help="fusion stage: the nearest N supporters of a frame (default 5, the C++ fusion's limit)")
    ap.add_argument("--feature-cache-gb", type=float, default=12.0, metavar="G",
                    help="fusion stage: keep what the frozen detector makes of each sweep across epochs, in half "
                         "precision, up to G GiB of memory (default 12; 0: encode every sweep every time)")
    ap.add_argument("--fused-decoder", action="store_true",
                    help="fusion stage: decode the fused map with a decoder of its own, trained with the fusion layer")
    ap.add_argument("--hidden-weight", type=float, default=1.0, metavar="W",
                    help="fusion stage: weigh the training loss of the boxes hidden from the ego (it hits them "
                         "with < 5 points, another agent with >= 20) by W (default 1: unweighted)")
    ap.add_argument("--rotate-deg", type=float, default=0.0, metavar="R",
                    help="turn each training sample by an angle drawn from [-R, R] degrees about the ego sensor's z "
                         "axis: the detector stage its sweep and boxes (default 0: mirroring only), the fusion stage "
                         "its frame (boxes turned, the ego's map warped into it)")
    ap.add_argument("--class-weights", type=class_weights_arg, default=None, metavar="V,B,P",
                    help="detector stage: scale each class's heatmap loss in training (vehicle, bicycle, pedestrian)")
    ap.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    ap.add_argument("--note", default="", help="free text for the model card")
    args = ap.parse_args()
    if args.lr is None:
        args.lr = 2e-3 if args.stage == "detector" else 1e-3
    if args.stage == "fusion" and not args.init:
        ap.error("--stage fusion needs --init WEIGHTS.safetensors")
    if args.down_blocks is not None and (args.stage != "detector" or args.down_blocks < 0):
        ap.error("--down-blocks N (N >= 0) is for --stage detector")
    if args.deep_blocks is not None and (args.stage != "detector" or args.deep_blocks < 0):
        ap.error("--deep-blocks N (N >= 0) is for --stage detector")
    if args.max_latency_frames < 0:
        ap.error("--max-latency-frames must be >= 0")
    if args.rotate_deg and not 0 < args.rotate_deg <= 180:
        ap.error("--rotate-deg R needs 0 < R <= 180")
    if args.class_weights and args.stage != "detector":
        ap.error("--class-weights is for --stage detector")
    if args.hidden_weight != 1.0 and (args.stage != "fusion" or not math.isfinite(args.hidden_weight)
                                      or args.hidden_weight <= 0):
        ap.error("--hidden-weight W (W > 0) is for --stage fusion")
    if not (args.feature_cache_gb >= 0):
        ap.error("--feature-cache-gb must be >= 0")
    if args.fused_decoder and args.stage != "fusion":
        ap.error("--fused-decoder is for --stage fusion")

    torch.set_num_threads(args.threads)
    seed_everything(args.seed)
    profile = sp.PROFILES[args.profile]
    os.makedirs(args.out, exist_ok=True)
    if args.stage == "detector":
        train_detector(args, profile)
    else:
        train_fusion(args, profile)


if __name__ == "__main__":
    main()
