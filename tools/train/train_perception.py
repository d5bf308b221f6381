#!/usr/bin/python3
"""Trains the ego detector of the perception mirror (s2d_perception.py) on SIL datasets.

    train_perception.py --train DIR [--train DIR ...] [--val DIR] --out OUT
                        [--profile default] [--epochs N] [--batch B] [--lr LR] [--seed S]
                        [--max-frames N] [--resume]

Data: `s2d sil dataset` directories (docs/sil_dataset.md), read with tools/sil/sil_dataset.py.
The ego's sweep (agent 0, sensor frame) is the input; the targets are the boxes the ego's
LiDAR hits at least once (agent0.visibility >= 1), brought into the sensor frame with
agent0.pose_true (z minus the sensor height).

Targets and losses (CenterPoint, Yin et al. CVPR 2021, after CenterNet, Zhou et al. 2019):
  heatmap: per class a Gaussian around each box centre's cell, radius from CenterNet's
           gaussian_radius(l, w in cells, min_overlap 0.1), at least 2 cells;
           loss = the penalty-reduced focal loss (alpha 2, beta 4) over the number of objects;
  boxes:   at each centre cell, the 8 channels of its class (dx, dy, z, log l, log w, log h,
           sin yaw, cos yaw; detection.hpp); loss = L1 summed over the 8, over the number of
           objects, weight 0.25 (CenterPoint's).
Fixed seeds (torch, numpy, python); a checkpoint after every epoch (OUT/checkpoint.pt: model,
optimiser, epoch, losses, RNG states), which --resume continues; at the end OUT holds
perception_<profile>.safetensors (the runtime's weights; metadata names the profile) and
model_card.json / model_card.md (profile, data seeds and sizes, epochs, losses).

This session trains only tiny smoke runs; the full training of the default profile (and the
fusion stage with supporter features and pose/latency augmentation) is a later step.
"""

import argparse
import datetime
import json
import math
import os
import random
import sys

import numpy as np
import torch
from tqdm import tqdm

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "sil"))
import s2d_perception as sp  # noqa: E402
from sil_dataset import Dataset  # noqa: E402

REG_WEIGHT = 0.25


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


def boxes_in_sensor_frame(frame):
    """The boxes agent 0 sees, in its sensor frame: (M, 7) x, y, z, l, w, h, yaw and (M,) class."""
    boxes, classes = frame["boxes"], frame["boxes.class"]
    seen = frame["agent0.visibility"] >= 1
    px, py, pyaw = frame["agent0.pose_true"]
    height = frame["meta"]["agents"][0]["sensor_height"]
    b = boxes[seen].astype(np.float64)
    c, s = math.cos(pyaw), math.sin(pyaw)
    dx, dy = b[:, 0] - px, b[:, 1] - py
    out = np.stack([c * dx + s * dy, -s * dx + c * dy, b[:, 2] - height, b[:, 3], b[:, 4], b[:, 5],
                    np.arctan2(np.sin(b[:, 6] - pyaw), np.cos(b[:, 6] - pyaw))], 1)
    return out.astype(np.float32), classes[seen].astype(np.int64)


def make_targets(profile, boxes, classes):
    rows, cols = sp.grid_shape(profile)
    cell = profile["cell"]
    heat = np.zeros((len(sp.CLASSES), rows, cols), np.float32)
    reg = np.zeros((sp.BOX_CHANNELS * len(sp.CLASSES), rows, cols), np.float32)
    mask = np.zeros((len(sp.CLASSES), rows, cols), np.float32)
    for (x, y, z, l, w, h, yaw), cls in zip(boxes, classes):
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
                                               math.log(h), math.sin(yaw), math.cos(yaw)]
        mask[cls, row, col] = 1.0
    return heat, reg, mask


def focal_loss(logits, target):
    """CenterNet's penalty-reduced focal loss, normalised by the number of objects."""
    p = torch.sigmoid(logits).clamp(1e-4, 1 - 1e-4)
    pos = target.eq(1).float()
    neg = 1.0 - pos
    pos_loss = -(torch.log(p) * (1 - p) ** 2 * pos).sum()
    neg_loss = -(torch.log(1 - p) * p ** 2 * (1 - target) ** 4 * neg).sum()
    return (pos_loss + neg_loss) / pos.sum().clamp(min=1.0)


def box_loss(pred, target, mask):
    """L1 over the 8 channels of each object's class at its centre cell."""
    m = mask.repeat_interleave(sp.BOX_CHANNELS, dim=1)
    return (torch.abs(pred - target) * m).sum() / mask.sum().clamp(min=1.0)


class Frames:
    """Pillarised sweeps and targets, computed once (the pillar grouping is deterministic)."""

    def __init__(self, profile, dirs, max_frames):
        self.items, self.sources = [], []
        for d in dirs:
            data = Dataset(d)
            n = len(data) if max_frames is None else min(len(data), max_frames)
            self.sources.append({"dir": os.path.abspath(d), "seed": data.meta.get("seed"),
                                 "source": data.meta.get("source"), "frames": n})
            for i in tqdm(range(n), desc=f"load {os.path.basename(os.path.normpath(d))}", leave=False):
                frame = data.frame(i)
                points = torch.from_numpy(np.ascontiguousarray(frame["agent0.points"], dtype=np.float32))
                pp, counts, cells = sp.group_points(profile, points)
                feats = sp.decorate(profile, pp, counts, cells)
                boxes, classes = boxes_in_sensor_frame(frame)
                heat, reg, mask = make_targets(profile, boxes, classes)
                self.items.append((feats, cells, torch.from_numpy(heat), torch.from_numpy(reg), torch.from_numpy(mask)))

    def __len__(self):
        return len(self.items)


def run_epoch(model, frames, order, batch, optimiser=None, desc=""):
    training = optimiser is not None
    model.train(training)
    totals = {"loss": 0.0, "heatmap": 0.0, "box": 0.0}
    steps = 0
    bar = tqdm(range(0, len(order), batch), desc=desc, leave=False)
    with torch.set_grad_enabled(training):
        for start in bar:
            items = [frames.items[i] for i in order[start:start + batch]]
            f = model.encode_pillars([it[0] for it in items], [it[1] for it in items])
            heat, reg = model.decode(f)
            hm = focal_loss(heat, torch.stack([it[2] for it in items]))
            bx = box_loss(reg, torch.stack([it[3] for it in items]), torch.stack([it[4] for it in items]))
            loss = hm + REG_WEIGHT * bx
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


def seed_everything(seed):
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def write_model_card(out, args, profile, train, val, history, weights_name):
    card = {
        "model": "s2d perception (PointPillars encoder, CenterPoint-style heads, attention fusion)",
        "profile": profile,
        "weights": weights_name,
        "trained": {"epochs": len(history), "batch": args.batch, "lr": args.lr, "seed": args.seed,
                    "stage": "ego detector only (encoder + decoder); the fusion layer keeps its initial weights"},
        "data": {"train": train.sources, "val": val.sources if val else []},
        "losses": history,
        "torch": torch.__version__,
        "written": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "note": args.note,
    }
    with open(os.path.join(out, "model_card.json"), "w", encoding="utf-8") as f:
        json.dump(card, f, indent=2)
    last = history[-1] if history else {}
    lines = [f"# Model card: s2d perception, profile `{profile['name']}`", "",
             f"- Weights: `{weights_name}` (safetensors; metadata names the profile)",
             f"- Training: {len(history)} epochs, batch {args.batch}, Adam lr {args.lr}, seed {args.seed};"
             " ego detector only, the fusion layer is untrained",
             "- Data: " + "; ".join(f"{s['dir']} (seed {s['seed']}, {s['frames']} frames)" for s in train.sources),
             "- Held out: " + ("; ".join(f"{s['dir']} (seed {s['seed']}, {s['frames']} frames)" for s in val.sources)
                              if val else "none"),
             f"- Last epoch: {json.dumps(last)}",
             "- Metrics: losses only so far; AP comes with `s2d eval perception` (not built yet)",
             f"- Note: {args.note}", ""]
    with open(os.path.join(out, "model_card.md"), "w", encoding="utf-8") as f:
        f.write("\n".join(lines))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--train", action="append", required=True, help="SIL dataset directory (repeatable)")
    ap.add_argument("--val", action="append", default=[], help="held-out SIL dataset directory (repeatable)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--profile", default="default", choices=sorted(sp.PROFILES))
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--max-frames", type=int, default=None, help="at most N frames per dataset")
    ap.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    ap.add_argument("--note", default="", help="free text for the model card")
    args = ap.parse_args()

    torch.set_num_threads(args.threads)
    seed_everything(args.seed)
    profile = sp.PROFILES[args.profile]
    os.makedirs(args.out, exist_ok=True)
    model = sp.PerceptionModel(profile)
    optimiser = torch.optim.Adam(model.parameters(), lr=args.lr)
    history, first_epoch = [], 0
    checkpoint = os.path.join(args.out, "checkpoint.pt")
    if args.resume:
        if not os.path.exists(checkpoint):
            raise SystemExit(f"train_perception.py: --resume but no {checkpoint}")
        state = torch.load(checkpoint)
        if state["profile"] != profile["name"]:
            raise SystemExit(f"{checkpoint}: profile {state['profile']!r}, not {profile['name']!r}")
        model.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimiser"])
        history, first_epoch = state["history"], state["epoch"]
        random.setstate(state["rng"]["python"])
        np.random.set_state(state["rng"]["numpy"])
        torch.set_rng_state(state["rng"]["torch"])

    train = Frames(profile, args.train, args.max_frames)
    val = Frames(profile, args.val, args.max_frames) if args.val else None
    epochs = tqdm(range(first_epoch, args.epochs), desc="epochs", initial=first_epoch, total=args.epochs)
    for epoch in epochs:
        order = torch.randperm(len(train)).tolist()
        record = {"epoch": epoch + 1, "train": run_epoch(model, train, order, args.batch, optimiser, f"train {epoch + 1}")}
        if val:
            record["val"] = run_epoch(model, val, list(range(len(val))), args.batch, None, f"val {epoch + 1}")
        history.append(record)
        epochs.set_postfix(loss=f"{record['train']['loss']:.3f}")
        torch.save({"profile": profile["name"], "model": model.state_dict(), "optimiser": optimiser.state_dict(),
                    "epoch": epoch + 1, "history": history,
                    "rng": {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}},
                   checkpoint + ".tmp")
        os.replace(checkpoint + ".tmp", checkpoint)
    model.eval()
    weights_name = f"perception_{profile['name']}.safetensors"
    sp.export_safetensors(model, os.path.join(args.out, weights_name),
                          {"epochs": str(len(history)), "seed": str(args.seed),
                           "train": json.dumps(train.sources), "note": args.note or "trained by train_perception.py"})
    write_model_card(args.out, args, profile, train, val, history, weights_name)
    print(json.dumps({"out": args.out, "epochs": len(history), "last": history[-1] if history else None}))


if __name__ == "__main__":
    main()
