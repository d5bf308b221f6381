#!/usr/bin/python3
"""Self-check of the fusion stage's warp (s2d_perception.ego_from_supporter_matrix and
warp_to_ego) against the convention the C++ evaluator uses (kernels' affine warp: bilinear,
zero padding, pixel centres at +0.5 cell).

    /usr/bin/python3 tools/train/test_fusion_warp.py      # exit status 0 when every check passes
"""

import math
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import s2d_perception as sp  # noqa: E402
from self_check import check, report  # noqa: E402

DEFAULT = sp.PROFILES["default"]
# A square 8 x 8 grid of 0.5 m cells centred on the sensor (for the 90-degree rotation).
SQUARE = dict(DEFAULT, name="square", x_min=-2.0, x_max=2.0, y_min=-2.0, y_max=2.0, cell=0.5)


def close(a, b, atol=1e-5):
    return torch.allclose(torch.as_tensor(a, dtype=torch.float32), torch.as_tensor(b, dtype=torch.float32), atol=atol)


def reference_warp(image, m):
    """kernels/src/reference/warp_ref.cpp's affine_warp, in numpy (CHW instead of HWC)."""
    c_, h, w = image.shape
    out = np.zeros_like(image)
    for y in range(h):
        for x in range(w):
            sx = np.float32(m[0] * x + m[1] * y + m[2])
            sy = np.float32(m[3] * x + m[4] * y + m[5])
            if sx <= -1 or sy <= -1 or sx >= w or sy >= h:
                continue
            x0, y0 = int(math.floor(sx)), int(math.floor(sy))
            tx, ty = sx - x0, sy - y0
            for (yy, xx, wt) in ((y0, x0, (1 - tx) * (1 - ty)), (y0, x0 + 1, tx * (1 - ty)),
                                 (y0 + 1, x0, (1 - tx) * ty), (y0 + 1, x0 + 1, tx * ty)):
                if 0 <= yy < h and 0 <= xx < w:
                    out[:, y, x] += wt * image[:, yy, xx]
    return out


def main():
    torch.set_num_threads(1)
    torch.manual_seed(0)
    rows, cols = sp.grid_shape(DEFAULT)
    maps = torch.rand(2, 5, rows, cols)

    # 1. Identity: equal poses (anywhere, any yaw) give the identity matrix and the same map.
    for pose in ((0.0, 0.0, 0.0), (123.4, -56.7, 2.3)):
        m = sp.ego_from_supporter_matrix(DEFAULT, pose, pose)
        check(f"identity matrix at {pose}", m.dtype == torch.float32 and close(m, [[1, 0, 0], [0, 1, 0]]), str(m))
        check(f"identity warp at {pose}", close(sp.warp_to_ego(maps, m), maps), "map changed")

    # 2. Translation by exactly one cell along the supporter's (and ego's) x: ego pixel c reads
    #    supporter pixel c - 1 (the supporter sits one cell ahead), column 0 reads outside -> 0.
    cell = DEFAULT["cell"]
    for yaw in (0.0, 0.9):
        ego = (10.0, 20.0, yaw)
        sup = (10.0 + cell * math.cos(yaw), 20.0 + cell * math.sin(yaw), yaw)
        m = sp.ego_from_supporter_matrix(DEFAULT, ego, sup)
        check(f"x translation matrix (yaw {yaw})", close(m, [[1, 0, -1], [0, 1, 0]], 1e-4), str(m))
        w = sp.warp_to_ego(maps, m)
        check(f"x translation shifts one pixel (yaw {yaw})",
              close(w[..., 1:], maps[..., :-1], 1e-4) and close(w[..., 0], torch.zeros_like(w[..., 0]), 1e-4))
    # ... and along y: the supporter one cell to the ego's right (-y): ego row r reads row r + 1.
    ego, sup = (0.0, 0.0, 0.0), (0.0, -cell, 0.0)
    m = sp.ego_from_supporter_matrix(DEFAULT, ego, sup)
    w = sp.warp_to_ego(maps, m)
    check("y translation matrix", close(m, [[1, 0, 0], [0, 1, 1]]), str(m))
    check("y translation shifts one pixel",
          close(w[:, :, :-1], maps[:, :, 1:]) and close(w[:, :, -1], torch.zeros_like(w[:, :, -1])))

    # 3. 90 degrees on a square grid: ego at the origin, yaw 0; supporter at the origin, yaw 90.
    #    Supporter cell (u, v) = (5, 1) has its centre at q = (-2 + 5.5 * 0.5, -2 + 1.5 * 0.5) =
    #    (0.75, -1.25) in the supporter frame; in the world (= ego frame) that is R(90) q =
    #    (1.25, 0.75), the centre of ego cell c = (1.25 + 2) / 0.5 - 0.5 = 6, r = (0.75 + 2) / 0.5 - 0.5 = 5.
    m = sp.ego_from_supporter_matrix(SQUARE, (0.0, 0.0, 0.0), (0.0, 0.0, math.pi / 2))
    check("90-degree matrix", close(m, [[0, 1, 0], [-1, 0, 7]]), str(m))
    marked = torch.zeros(1, 1, 8, 8)
    marked[0, 0, 1, 5] = 1.0  # row v = 1, column u = 5
    w = sp.warp_to_ego(marked, m)
    expected = torch.zeros(1, 1, 8, 8)
    expected[0, 0, 5, 6] = 1.0
    check("90-degree marked cell lands at ego (c 6, r 5)", close(w, expected), str(torch.nonzero(w > 0.5).tolist()))
    # The same with translations on both sides (ego at (3, 4) yaw 0.3, supporter rotated +90 about it).
    ego = (3.0, 4.0, 0.3)
    m = sp.ego_from_supporter_matrix(SQUARE, ego, (3.0, 4.0, 0.3 + math.pi / 2))
    check("90-degree marked cell, shifted poses", close(sp.warp_to_ego(marked, m), expected))

    # 4. Outside the supporter's map reads 0: far away, half a map away, and the half-pixel
    #    border (u = -0.5 reads half of pixel 0, the other half is zero padding).
    far = sp.ego_from_supporter_matrix(DEFAULT, (0.0, 0.0, 0.0), (1000.0, 1000.0, 0.0))
    check("far supporter reads 0", close(sp.warp_to_ego(maps, far), torch.zeros_like(maps)))
    half = sp.ego_from_supporter_matrix(DEFAULT, (0.0, 0.0, 0.0), ((cols // 2) * cell, 0.0, 0.0))
    w = sp.warp_to_ego(maps, half)
    check("half map away: left half 0, right half shifted",
          close(w[..., :cols // 2], torch.zeros_like(w[..., :cols // 2]), 1e-4)
          and close(w[..., cols // 2:], maps[..., :cols - cols // 2], 1e-4))
    m = sp.ego_from_supporter_matrix(DEFAULT, (0.0, 0.0, 0.0), (0.5 * cell, 0.0, 0.0))
    w = sp.warp_to_ego(maps, m)
    check("half-pixel border reads half of pixel 0 (zero padding)", close(w[..., 0], 0.5 * maps[..., 0], 1e-4))

    # 5. A general pose against a transcription of the C++ reference kernel, on a small grid.
    small = dict(DEFAULT, name="small", x_min=-3.0, x_max=5.0, y_min=-2.0, y_max=2.0, cell=0.5)
    sr, sc = sp.grid_shape(small)
    image = torch.rand(3, sr, sc)
    m = sp.ego_from_supporter_matrix(small, (7.0, -1.0, 0.4), (8.1, -0.3, -0.35))
    got = sp.warp_to_ego(image.unsqueeze(0), m)[0]
    want = reference_warp(image.numpy(), m.flatten().tolist())
    check("general pose matches the C++ reference kernel", close(got, want, 1e-5),
          f"max diff {float((got - torch.from_numpy(want)).abs().max())}")
    # Batched matrices: one per map.
    mats = torch.stack([sp.ego_from_supporter_matrix(DEFAULT, (0, 0, 0), (0, 0, 0)), far])
    w = sp.warp_to_ego(maps, mats)
    check("batched matrices", close(w[0], maps[0]) and close(w[1], torch.zeros_like(maps[1])))

    return report()


if __name__ == "__main__":
    sys.exit(main())
