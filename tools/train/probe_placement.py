#!/usr/bin/python3
"""Where the perception weights place road users, by whose view they come from: the measurements
behind box refinement (docs/architecture.md, "Boxes from the agent that sees them").

    probe_placement.py --data DIR [--weights W.safetensors] [--every K] turns [--cls pedestrian]
    probe_placement.py --data DIR [--weights W.safetensors] [--every K] views

turns: for each road user of class --cls within 11 m that the ego sees with >= 20 points (within
    11 m so that it stays in the grid of every turned view), the ego's points on it are taken
    out of the ego's sweep, and a virtual supporter at the ego's place sees the whole sweep
    turned by theta (and, once, shifted half a cell). Its map is warped into the ego's grid
    (s2d_perception.warp_to_ego) and fused with the ego's as in training; the fused decoder's
    box is read at the best cell of that class within 1 m. Prints per case the median centre
    error, the share within 0.1 m, the median axis error and score. "ego alone" is the ego's
    decoder on the ego's full sweep.
views: the ego's decoder on every agent's own sweep (at the reference height, as the runtime
    runs it), for every road user that agent sees with >= 20 points: the median centre error
    per agent kind and class.

Data: an `s2d sil dataset` directory. Default weights: the committed ones.
"""

import argparse
import collections
import math
import os
import sys

import numpy as np
import torch

import s2d_perception as sp
import train_perception as tp
from train_perception import Dataset

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
WEIGHTS = os.path.join(ROOT, "runtime", "models", "perception_default.safetensors")
SEARCH_CELLS = 4  # the best cell within 1 m of the true centre (0.25 m cells)


def best_box(profile, heat, reg, cls, x, y):
    """(x, y, axis yaw, score) of the best class-`cls` cell within SEARCH_CELLS of (x, y)."""
    cell = profile["cell"]
    h = torch.sigmoid(heat[0, cls]).numpy()
    r = reg[0, sp.BOX_CHANNELS * cls:sp.BOX_CHANNELS * (cls + 1)].numpy()
    c0, r0 = int((x - profile["x_min"]) / cell), int((y - profile["y_min"]) / cell)
    rows = slice(max(0, r0 - SEARCH_CELLS), min(h.shape[0], r0 + SEARCH_CELLS + 1))
    cols = slice(max(0, c0 - SEARCH_CELLS), min(h.shape[1], c0 + SEARCH_CELLS + 1))
    window = h[rows, cols]
    i, j = np.unravel_index(np.argmax(window), window.shape)
    row, col = rows.start + i, cols.start + j
    return (profile["x_min"] + (col + 0.5 + r[0, row, col]) * cell,
            profile["y_min"] + (row + 0.5 + r[1, row, col]) * cell,
            0.5 * math.atan2(r[6, row, col], r[7, row, col]), float(h[row, col]))


def axis_error_deg(a, b):
    d = (a - b) % math.pi
    return math.degrees(min(d, math.pi - d))


def seen_boxes(frame, agent, reference_height, cls=None, max_range=None):
    """Boxes `agent` sees with >= 20 points (sensor frame, reference height), and their classes."""
    visibility = frame[f"agent{agent}.visibility"]
    boxes, classes = tp.boxes_in_sensor_frame(frame, agent, reference_height)
    keep = visibility[visibility >= 1] >= 20
    if cls is not None:
        keep &= classes == cls
    if max_range is not None:
        keep &= np.hypot(boxes[:, 0], boxes[:, 1]) < max_range
    return boxes[keep], classes[keep]


def without_points_on(points, boxes, margin=0.2):
    keep = np.ones(len(points), bool)
    for x, y, _, length, width, _, yaw in boxes:
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = points[:, 0] - x, points[:, 1] - y
        keep &= ~((np.abs(c * dx + s * dy) < length / 2 + margin) & (np.abs(-s * dx + c * dy) < width / 2 + margin))
    return points[keep]


def seen_from(points, shift_x, shift_y, theta):
    """The sweep as a sensor at (shift_x, shift_y) of the ego frame, turned by theta, sees it."""
    c, s = math.cos(theta), math.sin(theta)
    out = points.copy()
    dx, dy = points[:, 0] - shift_x, points[:, 1] - shift_y
    out[:, 0], out[:, 1] = c * dx + s * dy, -s * dx + c * dy
    return out


TURN_CASES = [("ego alone", None), ("aligned", (0.0, 0.0, 0)), ("aligned, half a cell aside", (0.125, 0.125, 0)),
              ("turned 30", (0.0, 0.0, 30)), ("turned 60", (0.0, 0.0, 60)), ("turned 90", (0.0, 0.0, 90)),
              ("turned 135", (0.0, 0.0, 135)), ("turned 180", (0.0, 0.0, 180))]


def fused_heads(model, ego_map, supporter_map, supporter_pose):
    conf = sp.confidence_map(model.decoder(supporter_map)[0])
    warped = sp.warp_to_ego(torch.cat([supporter_map, conf], 1),
                            sp.ego_from_supporter_matrix(model.profile, (0.0, 0.0, 0.0), supporter_pose))
    feats = torch.cat([ego_map, warped[:, :-1]], 0)
    confs = torch.cat([torch.ones_like(warped[:, -1:]), warped[:, -1:]], 0)
    return model.decode_fused(model.fusion(feats, conf=confs))


def probe_turns(model, data, every, cls):
    profile, ref = model.profile, model.profile["sensor_height"]
    encode = lambda p: model.encode(torch.from_numpy(np.ascontiguousarray(p)))  # noqa: E731
    results = {name: [] for name, _ in TURN_CASES}
    for i in range(0, len(data), every):
        frame = data.frame(i)
        info = frame["meta"]["agents"][0]
        points = tp.to_reference_height(frame["agent0.points"], info["sensor_height"], ref)
        boxes, _ = seen_boxes(frame, 0, ref, cls=cls, max_range=11.0)
        if not len(boxes):
            continue
        with torch.no_grad():
            hidden_map = encode(without_points_on(points, boxes))
            for name, case in TURN_CASES:
                if case is None:
                    heat, reg = model.decode(encode(points))
                else:
                    sx, sy, degrees = case
                    theta = math.radians(degrees)
                    heat, reg = fused_heads(model, hidden_map, encode(seen_from(points, sx, sy, theta)), (sx, sy, theta))
                for b in boxes:
                    x, y, yaw, score = best_box(profile, heat, reg, cls, b[0], b[1])
                    results[name].append((math.hypot(x - b[0], y - b[1]), axis_error_deg(yaw, b[6]), score))
        print(f"\rframe {i + 1}/{len(data)}", end="", file=sys.stderr)
    print(file=sys.stderr)
    if not results["ego alone"]:
        sys.exit(f"probe_placement.py: no {sp.CLASSES[cls]} within 11 m that the ego sees with >= 20 points in "
                 f"every {every}th frame; try a smaller --every or another dataset")
    print(f"{sp.CLASSES[cls]}: {len(results['ego alone'])} road users within 11 m the ego sees with >= 20 points")
    print(f"{'supporter':28s} {'centre med':>10s} {'< 0.1 m':>8s} {'axis med':>9s} {'score med':>9s}")
    for name, _ in TURN_CASES:
        a = np.array(results[name])
        print(f"{name:28s} {np.median(a[:, 0]):9.3f}m {np.mean(a[:, 0] < 0.1):8.2f} {np.median(a[:, 1]):8.1f}d"
              f" {np.median(a[:, 2]):9.2f}")


def probe_views(model, data, every):
    profile, ref = model.profile, model.profile["sensor_height"]
    results = collections.defaultdict(list)
    inside = lambda b: profile["x_min"] < b[0] < profile["x_max"] and profile["y_min"] < b[1] < profile["y_max"]  # noqa: E731
    for i in range(0, len(data), every):
        frame = data.frame(i)
        for agent, info in enumerate(frame["meta"]["agents"]):
            points = tp.to_reference_height(frame[f"agent{agent}.points"], info["sensor_height"], ref)
            with torch.no_grad():
                heat, reg = model.decode(model.encode(torch.from_numpy(np.ascontiguousarray(points))))
            for b, c in zip(*seen_boxes(frame, agent, ref)):
                if inside(b):
                    x, y, _, _ = best_box(profile, heat, reg, int(c), b[0], b[1])
                    results[(info["kind"], sp.CLASSES[int(c)])].append(math.hypot(x - b[0], y - b[1]))
        print(f"\rframe {i + 1}/{len(data)}", end="", file=sys.stderr)
    print(file=sys.stderr)
    print(f"{'agent':8s} {'class':11s} {'n':>5s} {'centre med':>10s} {'< 0.1 m':>8s}")
    for (kind, name), errors in sorted(results.items()):
        e = np.array(errors)
        print(f"{kind:8s} {name:11s} {len(e):5d} {np.median(e):9.3f}m {np.mean(e < 0.1):8.2f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="an s2d sil dataset directory")
    ap.add_argument("--weights", default=WEIGHTS)
    ap.add_argument("--every", type=int, default=10, help="every K-th frame (default 10)")
    ap.add_argument("probe", choices=("turns", "views"))
    ap.add_argument("--cls", choices=sp.CLASSES, default="pedestrian", help="turns: the class probed")
    args = ap.parse_args()
    if not os.path.isdir(args.data):
        sys.exit(f"probe_placement.py: {args.data} is not a dataset directory")
    torch.set_num_threads(1)
    model = sp.load_safetensors(args.weights).eval()
    data = Dataset(args.data)
    if args.probe == "turns":
        probe_turns(model, data, args.every, sp.CLASSES.index(args.cls))
    else:
        probe_views(model, data, args.every)


if __name__ == "__main__":
    main()
