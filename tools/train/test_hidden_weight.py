#!/usr/bin/python3
"""Self-check of the fusion stage's --hidden-weight (train_perception.py): which boxes the
occlusion rule calls hidden from the ego, which lie in the grid, the weight map make_targets
draws for them, and the losses it scales (weights of 1 change nothing; a weighted box's terms
grow by its weight).

    /usr/bin/python3 tools/train/test_hidden_weight.py      # exit status 0 when every check passes
"""

import os
import sys

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import s2d_perception as sp  # noqa: E402
import train_perception as tp  # noqa: E402
from self_check import check, report  # noqa: E402

DEFAULT = sp.PROFILES["default"]
# A car the ego sees and one only a supporter sees, both in the ego grid.
BOXES = np.array([[8.0, 2.0, -0.9, 4.5, 1.9, 1.5, 0.0],
                  [20.0, -4.0, -0.9, 4.5, 1.9, 1.5, 0.3]], np.float32)
CLASSES = np.array([0, 0])


def check_hidden_rule():
    frame = {"meta": {"agents": [{}, {}, {}]},
             "agent0.visibility": np.array([40, 4, 4, 0, 5]),
             "agent1.visibility": np.array([40, 25, 19, 0, 30]),
             "agent2.visibility": np.array([0, 0, 3, 0, 0])}
    seen = np.array([True, True, True, False, True])
    got = tp.hidden_from_ego(frame, seen).tolist()
    # Box 2: no other agent reaches 20 points; box 4: the ego's 5 points are not < 5.
    check("hidden: the ego < 5 points and another agent >= 20", got == [False, True, False, False], str(got))


def check_grid():
    edge = np.array([[0.0, 0.0], [35.9, 11.9], [36.0, 0.0], [0.0, -12.1]], np.float32)
    boxes = np.concatenate([edge, np.zeros((4, 5), np.float32)], 1)
    got = tp.in_grid(DEFAULT, boxes).tolist()
    check("in the grid: x in [-36, 36), y in [-12, 12)", got == [True, True, False, False], str(got))


def check_weight_map():
    heat, reg, mask, none = tp.make_targets(DEFAULT, BOXES, CLASSES)
    check("no weights asked, no map", none is None)
    heat_w, reg_w, mask_w, weight = tp.make_targets(DEFAULT, BOXES, CLASSES, np.array([1.0, 3.0], np.float32))
    check("the targets are the same with weights",
          np.array_equal(heat, heat_w) and np.array_equal(reg, reg_w) and np.array_equal(mask, mask_w))
    cell = DEFAULT["cell"]
    row, col = (int((BOXES[1, 1] - DEFAULT["y_min"]) // cell), int((BOXES[1, 0] - DEFAULT["x_min"]) // cell))
    radius = max(2, int(tp.gaussian_radius(BOXES[1, 3] / cell, BOXES[1, 4] / cell)))
    square = np.zeros_like(weight, bool)
    square[0, row - radius:row + radius + 1, col - radius:col + radius + 1] = True
    check("the hidden box's centre cell is its centre-mask cell", mask[0, row, col] == 1.0)
    check("the map is 3 over the hidden box's square and 1 elsewhere",
          np.all(weight[square] == 3.0) and np.all(weight[~square] == 1.0),
          f"{int((weight == 3.0).sum())} cells at 3, square of {int(square.sum())}")


def check_losses():
    heat, reg, mask, _ = tp.make_targets(DEFAULT, BOXES, CLASSES)
    _, _, _, ones = tp.make_targets(DEFAULT, BOXES, CLASSES, np.array([1.0, 1.0], np.float32))
    _, _, _, weight = tp.make_targets(DEFAULT, BOXES, CLASSES, np.array([1.0, 3.0], np.float32))
    torch.manual_seed(1)
    logits = torch.randn(1, *heat.shape)
    pred = torch.randn(1, *reg.shape)
    heat_t, reg_t, mask_t = (torch.from_numpy(a).unsqueeze(0) for a in (heat, reg, mask))
    ones_t, weight_t = torch.from_numpy(ones).unsqueeze(0), torch.from_numpy(weight).unsqueeze(0)
    plain = (tp.focal_loss(logits, heat_t), tp.box_loss(pred, reg_t, mask_t))
    same = (tp.focal_loss(logits, heat_t, cell_weights=ones_t), tp.box_loss(pred, reg_t, mask_t, ones_t))
    check("weights of 1 change neither loss", all(torch.allclose(a, b) for a, b in zip(plain, same)))
    # The hidden box's terms grow 3x; both losses stay over the number of objects (2 here, and
    # the box loss of the hidden box alone is over 1).
    only = torch.from_numpy((weight == 3.0).astype(np.float32)).unsqueeze(0)
    hidden_box = tp.box_loss(pred, reg_t, mask_t * only)
    weighted_box = tp.box_loss(pred, reg_t, mask_t, weight_t)
    check("the hidden box's regression terms count 3x",
          torch.allclose(weighted_box, plain[1] + 2.0 * hidden_box / 2), f"{weighted_box} against {plain[1] + hidden_box}")
    hidden_heat = tp.focal_loss(logits, heat_t, cell_weights=only)
    weighted_heat = tp.focal_loss(logits, heat_t, cell_weights=weight_t)
    check("the hidden box's heatmap terms count 3x", torch.allclose(weighted_heat, plain[0] + 2.0 * hidden_heat),
          f"{weighted_heat} against {plain[0] + 2.0 * hidden_heat}")


def main():
    check_hidden_rule()
    check_grid()
    check_weight_map()
    check_losses()
    return report()


if __name__ == "__main__":
    sys.exit(main())
