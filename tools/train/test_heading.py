#!/usr/bin/python3
"""Self-check of the heading's coding as an axis (train_perception.make_targets, the fusion
stage's --init check; kernels/include/s2d/kernels/detection.hpp decodes it): a box and the
same box turned by 180 degrees get the same targets, the decoded axis is the box's, and a
file that codes the yaw itself is refused where its decoder would stay frozen.

    /usr/bin/python3 tools/train/test_heading.py      # exit status 0 when every check passes
"""

import math
import os
import subprocess
import sys
import tempfile

import numpy as np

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


def main():
    for yaw in (0.0, 0.4, 1.2, math.pi / 2, -2.5):
        front, back = box_targets(yaw), box_targets(yaw + math.pi)
        check(f"yaw {yaw:.2f} and its reverse get the same targets", np.allclose(front, back, atol=1e-5),
              f"{front[6:]} against {back[6:]}")
        check(f"yaw {yaw:.2f} decodes to its axis", axis_error(decoded_yaw(front), yaw) < 1e-5,
              f"decoded {decoded_yaw(front):.5f}")
        check(f"yaw {yaw:.2f} decodes into (-pi/2, pi/2]", -0.5 * math.pi < decoded_yaw(front) <= 0.5 * math.pi)

    check_turning()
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
