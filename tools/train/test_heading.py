#!/usr/bin/python3
"""Self-check of the heading's coding as an axis (train_perception.make_targets, the fusion
stage's --init check; kernels/include/s2d/kernels/detection.hpp decodes it): a box and the
same box turned by 180 degrees get the same targets, the decoded axis is the box's, the
rotation augmentations of both stages turn boxes and maps together, and a file that codes the
yaw itself is refused where its decoder would stay frozen.

    /usr/bin/python3 tools/train/test_heading.py      # exit status 0 when every check passes
"""

import math
import os
import subprocess
import sys
import tempfile

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import s2d_perception as sp  # noqa: E402
import train_perception as tp  # noqa: E402
from self_check import check, report  # noqa: E402

DEFAULT = sp.PROFILES["default"]


def box_targets(yaw):
    """The 8 regression targets of one vehicle box at (5.1, 1.2) with this yaw."""
    box = np.array([[5.1, 1.2, -0.9, 4.5, 1.9, 1.5, yaw]], np.float32)
    _, reg, mask, _ = tp.make_targets(DEFAULT, box, np.array([0]))
    row, col = np.argwhere(mask[0] > 0)[0]
    return reg[0:8, row, col]


def decoded_yaw(targets):
    return 0.5 * math.atan2(float(targets[6]), float(targets[7]))  # decode_boxes


def axis_error(a, b):
    return abs((a - b + 0.5 * math.pi) % math.pi - 0.5 * math.pi)


def check_turning():
    """The detector stage's rotation augmentation (--rotate-deg): points and boxes turned about
    z together, headings wrapped into (-pi, pi], the sample's own arrays left as they were."""
    points = np.array([[10.0, 0.0, 0.5, 0.3], [0.0, 5.0, -1.0, 0.9]], np.float32)
    boxes = np.array([[10.0, 0.0, -0.9, 4.5, 1.9, 1.5, 0.0], [0.0, 5.0, -0.9, 1.8, 0.6, 1.7, 3.0]], np.float32)
    kept_points, kept_boxes = points.copy(), boxes.copy()
    p, b = tp.turned(points, boxes, math.pi / 2)
    check("turned: points rotate about z, z and intensity stay",
          np.allclose(p, [[0.0, 10.0, 0.5, 0.3], [-5.0, 0.0, -1.0, 0.9]], atol=1e-5), str(p))
    check("turned: box centres rotate, sizes stay, headings turn and wrap",
          np.allclose(b[:, :6], [[0.0, 10.0, -0.9, 4.5, 1.9, 1.5], [-5.0, 0.0, -0.9, 1.8, 0.6, 1.7]], atol=1e-5)
          and np.allclose(b[:, 6], [math.pi / 2, 3.0 + math.pi / 2 - 2 * math.pi], atol=1e-5), str(b))
    check("turned: the sample's arrays are not changed", np.array_equal(points, kept_points)
          and np.array_equal(boxes, kept_boxes))


def hot_cell(profile, x, y):
    """A one-channel map (1, 1, H, W) of the profile's grid, 1 at the cell holding (x, y)."""
    m = torch.zeros(1, 1, *sp.grid_shape(profile))
    m[0, 0, int((y - profile["y_min"]) / profile["cell"]), int((x - profile["x_min"]) / profile["cell"])] = 1.0
    return m


def peak(profile, m):
    """The grid point (x, y) of a map's largest value."""
    r, c = np.unravel_index(int(torch.argmax(m[0, 0])), tuple(m.shape[2:]))
    return (profile["x_min"] + (c + 0.5) * profile["cell"], profile["y_min"] + (r + 0.5) * profile["cell"])


def check_turned_frame():
    """The fusion stage's rotation augmentation (--rotate-deg, tp.turned_frame): the ego's map
    warped into the turned frame keeps its road user on the turned box, and a supporter warped
    with the turned frame's pose lands where the ego's own map does."""
    ego_pose = (100.0, 50.0, 0.7)
    box = np.array([[10.0, 2.0, -0.9, 4.5, 1.9, 1.5, 0.1]], np.float32)
    angle = math.radians(30.0)
    boxes, frame_pose, matrix = tp.turned_frame(DEFAULT, box, ego_pose, angle)
    c, s = math.cos(angle), math.sin(angle)
    check("turned frame: the box turns about the sensor", np.allclose(boxes[0, :2], [10 * c - 2 * s, 10 * s + 2 * c],
                                                                      atol=1e-5)
          and abs(boxes[0, 6] - (0.1 + angle)) < 1e-5, str(boxes))
    check("turned frame: its sample's boxes are not changed", box[0, 0] == 10.0 and box[0, 6] == np.float32(0.1))
    own = sp.warp_to_ego(hot_cell(DEFAULT, 10.0, 2.0), matrix)
    px, py = peak(DEFAULT, own)
    check("turned frame: the ego's map peaks on the turned box",
          math.hypot(px - boxes[0, 0], py - boxes[0, 1]) <= DEFAULT["cell"], f"peak ({px:.2f}, {py:.2f})")
    # A supporter 8 m behind the ego on its axis sees the same road user 8 m farther ahead.
    behind = (ego_pose[0] - 8.0 * math.cos(0.7), ego_pose[1] - 8.0 * math.sin(0.7), 0.7)
    theirs = sp.warp_to_ego(hot_cell(DEFAULT, 18.0, 2.0), sp.ego_from_supporter_matrix(DEFAULT, frame_pose, behind))
    check("turned frame: a supporter's map lands where the ego's does",
          math.hypot(peak(DEFAULT, theirs)[0] - px, peak(DEFAULT, theirs)[1] - py) <= DEFAULT["cell"],
          f"supporter peak {peak(DEFAULT, theirs)}, ego peak ({px:.2f}, {py:.2f})")


def main():
    for yaw in (0.0, 0.4, 1.2, math.pi / 2, -2.5):
        front, back = box_targets(yaw), box_targets(yaw + math.pi)
        check(f"yaw {yaw:.2f} and its reverse get the same targets", np.allclose(front, back, atol=1e-5),
              f"{front[6:]} against {back[6:]}")
        check(f"yaw {yaw:.2f} decodes to its axis", axis_error(decoded_yaw(front), yaw) < 1e-5,
              f"decoded {decoded_yaw(front):.5f}")
        check(f"yaw {yaw:.2f} decodes into (-pi/2, pi/2]", -0.5 * math.pi < decoded_yaw(front) <= 0.5 * math.pi)

    check_turning()
    check_turned_frame()
    model = sp.randomise(sp.PerceptionModel(DEFAULT), seed=3).eval()
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "heading.safetensors")
        sp.export_safetensors(model, path)
        tensors, meta = sp.s2d_safetensors.load(path)
        check("an export names its heading code", meta.get("heading") == sp.HEADING_CODE, str(meta.get("heading")))
        old = os.path.join(tmp, "old.safetensors")
        sp.s2d_safetensors.save(old, tensors, {k: v for k, v in meta.items() if k != "heading"})
        run = subprocess.run([sys.executable, os.path.join(HERE, "train_perception.py"), "--stage", "fusion", "--init", old,
                              "--train", tmp, "--out", os.path.join(tmp, "out")], capture_output=True, text=True)
        check("the fusion stage refuses an init that codes the yaw itself",
              run.returncode != 0 and "heading" in run.stderr and "--stage detector" in run.stderr,
              f"exit {run.returncode}: {run.stderr[-300:]}")
    return report()


if __name__ == "__main__":
    sys.exit(main())
