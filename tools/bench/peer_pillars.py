#!/usr/bin/python3
"""PyTorch peer of the `pillars_paper` bench case: the PointPillars encoder as OpenCOOD /
V2Xverse run it (PillarVFE with absolute xyz, one PFNLayer, PointPillarScatter), timed on one
thread. Run it with Debian's /usr/bin/python3 (python3-torch, python3-numpy).

Input: one synthetic 64-beam sweep, made here deterministically: a spinning LiDAR 1.8 m above
a ground plane, with cars and two building fronts as boxes, cropped to the paper grid
(x in [-36, 36), y in [-12, 12), z in [-3, 1), 0.125 m cells: 576 x 192). --points-out
writes the same points (float32 x, y, z, intensity records, the KITTI layout) for the C++
case, so both sides encode exactly the same sweep.

Grouping (the voxeliser: cell of each point, first 32 points per pillar, at most 20000
pillars in order of first appearance, as s2d's group_points) runs in numpy OUTSIDE the
timing, as the voxeliser of OpenCOOD's data loader does; the timing covers what the model
does with its output [P, 32, 4] voxels, counts and coords: decoration, Linear(10, 64,
bias=False) + BatchNorm1d (eval) + ReLU, max over points, scatter onto a [64, 192, 576]
canvas. Two ways:
  cold  the modules as written (fresh tensors every call), eval mode, under torch.no_grad()
        as OpenCOOD's inference runs them;
  warm  everything pre-allocated and reused, out= and in-place ops, batch-norm folded into
        the linear layer (one addmm), and only the previous frame's cells of the reused
        canvas cleared, which is what the C++ side does. Its output is checked against cold.

    peer_pillars.py --json [--points-out sweep.bin] [--repeats 20]
    peer_pillars.py --points-only --points-out sweep.bin     (the sweep only, no timing)
prints [{"name": "pillars_paper", "shape": "<N> points -> 192x576x64", "peer": "torch",
"peer_ms": <warm median>, "peer_cold_ms": <cold median>}].
--weights-out / --canvas-out write the folded weights ([64][10] then [64], float32) and the
warm canvas ([64][192][576] float32) so a C++ run can be checked against this one.
"""

import argparse
import json
import statistics
import sys
import time

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

X_MIN, X_MAX, Y_MIN, Y_MAX, Z_MIN, Z_MAX = -36.0, 36.0, -12.0, 12.0, -3.0, 1.0
CELL = 0.125
COLS, ROWS = 576, 192
MAX_POINTS, MAX_PILLARS, CHANNELS = 32, 20000, 64


# ------------------------------------------------------------------------------ the sweep

def box_hits(origin, dirs, lo, hi):
    """Slab-method distance along each ray to an axis-aligned box, inf where it misses."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
        t0 = (lo - origin) * inv
        t1 = (hi - origin) * inv
    t_near = np.nanmax(np.minimum(t0, t1), axis=1)
    t_far = np.nanmin(np.maximum(t0, t1), axis=1)
    hit = (t_near <= t_far) & (t_far > 0.0)
    return np.where(hit, np.where(t_near > 0.0, t_near, t_far), np.inf)


def synthetic_sweep(azimuth_steps=1600, seed=2019):
    """A 64-beam sweep (HDL-64E-like elevations +2 to -24.8 deg) in the sensor frame, cropped
    to the grid's box. The ground is z = -1.8 (the sensor 1.8 m up)."""
    rng = np.random.default_rng(seed)
    elevation = np.deg2rad(np.linspace(2.0, -24.8, 64))
    azimuth = np.arange(azimuth_steps) * (2.0 * np.pi / azimuth_steps)
    el, az = np.meshgrid(elevation, azimuth, indexing="ij")
    dirs = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1).reshape(-1, 3)
    origin = np.zeros(3)

    t = np.full(dirs.shape[0], np.inf)
    with np.errstate(divide="ignore"):
        ground = np.where(dirs[:, 2] < 0.0, -1.8 / dirs[:, 2], np.inf)
    t = np.minimum(t, ground)
    intensity = np.where(np.isfinite(ground), 0.15, 0.0)
    boxes = []  # (x0, y0, x1, y1, height, reflectance): cars in lanes, two building fronts
    for i, x in enumerate([-30.0, -21.0, -9.5, 6.0, 14.0, 25.0]):
        boxes.append((x, 2.6, x + 4.5, 4.4, 1.6, 0.6 + 0.05 * i))
    for i, x in enumerate([-26.0, -13.0, 3.5, 11.0, 31.0]):
        boxes.append((x, -4.4, x + 4.5, -2.6, 1.5, 0.5 + 0.05 * i))
    boxes.append((-33.0, -9.0, -28.5, -7.2, 1.7, 0.7))
    boxes.append((20.0, 7.0, 24.5, 8.8, 1.6, 0.75))
    boxes.append((-40.0, 10.5, 40.0, 14.0, 8.0, 0.35))   # building front at y = 10.5
    boxes.append((-40.0, -15.0, 40.0, -11.0, 6.0, 0.3))  # and at y = -11
    for x0, y0, x1, y1, height, reflectance in boxes:
        hit = box_hits(origin, dirs, np.array([x0, y0, -1.8]), np.array([x1, y1, -1.8 + height]))
        closer = hit < t
        t = np.where(closer, hit, t)
        intensity = np.where(closer, reflectance, intensity)
    returned = np.isfinite(t) & (t < 120.0)
    r = t[returned] + rng.normal(0.0, 0.02, returned.sum())  # range noise
    pts = dirs[returned] * r[:, None]
    refl = np.clip(intensity[returned] + rng.normal(0.0, 0.05, returned.sum()), 0.0, 1.0)
    cloud = np.concatenate([pts, refl[:, None]], axis=1).astype(np.float32)
    inside = ((cloud[:, 0] >= X_MIN) & (cloud[:, 0] < X_MAX) & (cloud[:, 1] >= Y_MIN) & (cloud[:, 1] < Y_MAX) &
              (cloud[:, 2] >= Z_MIN) & (cloud[:, 2] < Z_MAX))
    return np.ascontiguousarray(cloud[inside])


# ---------------------------------------------------------------------- grouping (untimed)

def group(cloud):
    """Voxels [P, 32, 4], counts [P] and OpenCOOD coords [P, 4] (batch, z, y, x), grouped as
    s2d's group_points: float32 cell arithmetic, first-come pillar order, first 32 points."""
    x, y = cloud[:, 0], cloud[:, 1]
    col = np.minimum(np.floor((x - np.float32(X_MIN)) / np.float32(CELL)).astype(np.int64), COLS - 1)
    row = np.minimum(np.floor((y - np.float32(Y_MIN)) / np.float32(CELL)).astype(np.int64), ROWS - 1)
    cell = row * COLS + col
    unique, first, inverse = np.unique(cell, return_index=True, return_inverse=True)
    rank = np.empty(len(unique), dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(unique))
    pillar = rank[inverse]
    order = np.argsort(pillar, kind="stable")  # points of each pillar, in sweep order
    counts = np.bincount(pillar)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.empty(len(cloud), dtype=np.int64)
    slot[order] = np.arange(len(cloud)) - starts[pillar[order]]
    keep = (slot < MAX_POINTS) & (pillar < MAX_PILLARS)
    pillars = min(len(unique), MAX_PILLARS)
    voxels = np.zeros((pillars, MAX_POINTS, 4), dtype=np.float32)
    voxels[pillar[keep], slot[keep]] = cloud[keep]
    cell_of = np.empty(len(unique), dtype=np.int64)
    cell_of[rank] = unique
    cell_of = cell_of[:pillars]
    coords = np.stack([np.zeros(pillars), np.zeros(pillars), cell_of // COLS, cell_of % COLS], axis=1).astype(np.int32)
    return voxels, np.minimum(counts[:pillars], MAX_POINTS).astype(np.int32), coords, int(keep.sum())


# ------------------------------------------------------------------- the model as written

class PFNLayer(nn.Module):  # OpenCOOD's last (only) PFN layer
    def __init__(self, in_channels, out_channels):
        super().__init__()
        self.linear = nn.Linear(in_channels, out_channels, bias=False)
        self.norm = nn.BatchNorm1d(out_channels, eps=1e-3, momentum=0.01)

    def forward(self, inputs):
        x = self.linear(inputs)
        x = self.norm(x.permute(0, 2, 1)).permute(0, 2, 1)
        x = F.relu(x)
        return torch.max(x, dim=1, keepdim=True)[0]


class PillarVFE(nn.Module):  # with_distance False, use_absolute_xyz True: 10 features
    def __init__(self):
        super().__init__()
        self.pfn_layers = nn.ModuleList([PFNLayer(10, CHANNELS)])
        self.voxel_x = self.voxel_y = CELL
        self.voxel_z = Z_MAX - Z_MIN
        self.x_offset = self.voxel_x / 2 + X_MIN
        self.y_offset = self.voxel_y / 2 + Y_MIN
        self.z_offset = self.voxel_z / 2 + Z_MIN

    @staticmethod
    def get_paddings_indicator(actual_num, max_num, axis=0):
        actual_num = torch.unsqueeze(actual_num, axis + 1)
        max_num_shape = [1] * len(actual_num.shape)
        max_num_shape[axis + 1] = -1
        max_num = torch.arange(max_num, dtype=torch.int, device=actual_num.device).view(max_num_shape)
        return actual_num.int() > max_num

    def forward(self, voxel_features, voxel_num_points, coords):
        points_mean = voxel_features[:, :, :3].sum(dim=1, keepdim=True) / \
            voxel_num_points.type_as(voxel_features).view(-1, 1, 1)
        f_cluster = voxel_features[:, :, :3] - points_mean
        f_center = torch.zeros_like(voxel_features[:, :, :3])
        f_center[:, :, 0] = voxel_features[:, :, 0] - (
            coords[:, 3].to(voxel_features.dtype).unsqueeze(1) * self.voxel_x + self.x_offset)
        f_center[:, :, 1] = voxel_features[:, :, 1] - (
            coords[:, 2].to(voxel_features.dtype).unsqueeze(1) * self.voxel_y + self.y_offset)
        f_center[:, :, 2] = voxel_features[:, :, 2] - (
            coords[:, 1].to(voxel_features.dtype).unsqueeze(1) * self.voxel_z + self.z_offset)
        features = torch.cat([voxel_features, f_cluster, f_center], dim=-1)
        mask = self.get_paddings_indicator(voxel_num_points, features.shape[1], axis=0)
        features *= torch.unsqueeze(mask, -1).type_as(voxel_features)
        for pfn in self.pfn_layers:
            features = pfn(features)
        return features.squeeze(1)


class PointPillarScatter(nn.Module):
    def __init__(self):
        super().__init__()
        self.num_bev_features, self.nx, self.ny, self.nz = CHANNELS, COLS, ROWS, 1

    def forward(self, pillar_features, coords):
        batch_spatial_features = []
        batch_size = int(coords[:, 0].max().item()) + 1
        for batch_idx in range(batch_size):
            spatial_feature = torch.zeros(self.num_bev_features, self.nz * self.nx * self.ny,
                                          dtype=pillar_features.dtype, device=pillar_features.device)
            batch_mask = coords[:, 0] == batch_idx
            this_coords = coords[batch_mask, :]
            indices = (this_coords[:, 1] + this_coords[:, 2] * self.nx + this_coords[:, 3]).type(torch.long)
            spatial_feature[:, indices] = pillar_features[batch_mask, :].t()
            batch_spatial_features.append(spatial_feature)
        batch_spatial_features = torch.stack(batch_spatial_features, 0)
        return batch_spatial_features.view(batch_size, self.num_bev_features * self.nz, self.ny, self.nx)


# ------------------------------------------------------------------------ the warm version

class WarmEncoder:
    """The same computation on buffers allocated once, batch-norm folded into one addmm."""

    def __init__(self, vfe, pillars):
        pfn = vfe.pfn_layers[0]
        with torch.no_grad():
            scale = pfn.norm.weight / torch.sqrt(pfn.norm.running_var + pfn.norm.eps)
            self.weight_t = (pfn.linear.weight * scale[:, None]).t().contiguous()  # [10, 64]
            self.bias = (pfn.norm.bias - pfn.norm.running_mean * scale).contiguous()
        self.slots = torch.arange(MAX_POINTS, dtype=torch.int32).view(1, -1)
        self.features = torch.empty(pillars, MAX_POINTS, 10)
        self.mean = torch.empty(pillars, 1, 3)
        self.centre = torch.empty(pillars, 1, 3)
        self.mask = torch.empty(pillars, MAX_POINTS, dtype=torch.bool)
        self.linear = torch.empty(pillars * MAX_POINTS, CHANNELS)
        self.pillar_max = torch.empty(pillars, CHANNELS)
        self.canvas = torch.zeros(CHANNELS, ROWS * COLS)
        self.previous = torch.empty(0, dtype=torch.long)
        self.offsets = torch.tensor([X_MIN + CELL / 2, Y_MIN + CELL / 2, (Z_MIN + Z_MAX) / 2])

    def __call__(self, voxels, counts, coords):
        p = voxels.shape[0]
        feat, mean, centre = self.features[:p], self.mean[:p], self.centre[:p]
        xyz = voxels[:, :, :3]
        torch.sum(xyz, dim=1, keepdim=True, out=mean)
        mean.div_(counts.view(-1, 1, 1))
        torch.mul(coords[:, [3, 2, 1]].view(-1, 1, 3), CELL, out=centre)  # z index is 0: offset only
        centre.add_(self.offsets)
        feat[:, :, 0:4].copy_(voxels)
        torch.sub(xyz, mean, out=feat[:, :, 4:7])
        torch.sub(xyz, centre, out=feat[:, :, 7:10])
        torch.gt(counts.view(-1, 1), self.slots, out=self.mask[:p])
        feat.mul_(self.mask[:p].unsqueeze(-1))
        linear = self.linear[:p * MAX_POINTS]
        torch.addmm(self.bias, feat.view(-1, 10), self.weight_t, out=linear)
        linear.relu_()
        torch.amax(linear.view(p, MAX_POINTS, CHANNELS), dim=1, out=self.pillar_max[:p])
        indices = coords[:, 2].long() * COLS + coords[:, 3].long()
        self.canvas.index_fill_(1, self.previous, 0.0)
        self.canvas.index_copy_(1, indices, self.pillar_max[:p].t())
        self.previous = indices
        return self.canvas.view(1, CHANNELS, ROWS, COLS)


def median_ms(fn, repeats, warmup=3):
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter_ns()
        fn()
        times.append((time.perf_counter_ns() - start) / 1e6)
    return statistics.median(times), times


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="print the JSON records only")
    parser.add_argument("--points-out", help="write the sweep here (float32 x, y, z, intensity records)")
    parser.add_argument("--weights-out", help="write the folded PFN weights ([64][10] then [64] float32)")
    parser.add_argument("--canvas-out", help="write the warm canvas ([64][192][576] float32)")
    parser.add_argument("--points-only", action="store_true", help="write --points-out and stop (no timing)")
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    if args.points_only and not args.points_out:
        parser.error("--points-only needs --points-out")

    torch.set_num_threads(1)
    torch.set_num_interop_threads(1)
    torch.manual_seed(0)

    cloud = synthetic_sweep()
    if args.points_out:
        cloud.tofile(args.points_out)
    if args.points_only:
        return
    voxels_np, counts_np, coords_np, kept = group(cloud)
    voxels, counts, coords = torch.from_numpy(voxels_np), torch.from_numpy(counts_np), torch.from_numpy(coords_np)

    vfe, scatter = PillarVFE(), PointPillarScatter()
    with torch.no_grad():  # trained-looking batch-norm statistics instead of the identity
        norm = vfe.pfn_layers[0].norm
        norm.weight.uniform_(0.5, 1.5)
        norm.bias.uniform_(-0.5, 0.5)
        norm.running_mean.uniform_(-1.0, 1.0)
        norm.running_var.uniform_(0.2, 2.0)
    vfe.eval()
    scatter.eval()

    def cold():
        with torch.no_grad():
            return scatter(vfe(voxels, counts, coords), coords)

    warm_encoder = WarmEncoder(vfe, voxels.shape[0])

    def warm():
        with torch.no_grad():
            return warm_encoder(voxels, counts, coords)

    reference = cold()
    result = warm()
    err = (result - reference).abs().max().item()
    if not torch.allclose(result, reference, rtol=1e-4, atol=1e-4):
        sys.exit(f"peer_pillars.py: warm and cold encoders disagree (max |diff| {err})")

    cold_ms, cold_times = median_ms(cold, args.repeats)
    warm_ms, warm_times = median_ms(warm, args.repeats)

    if args.weights_out:
        w = warm_encoder.weight_t.t().contiguous().numpy().astype(np.float32)
        np.concatenate([w.ravel(), warm_encoder.bias.numpy().astype(np.float32)]).tofile(args.weights_out)
    if args.canvas_out:
        warm().numpy().astype(np.float32).tofile(args.canvas_out)

    shape = f"{len(cloud)} points -> {ROWS}x{COLS}x{CHANNELS}"
    records = [{"name": "pillars_paper", "shape": shape, "peer": "torch", "peer_ms": round(warm_ms, 3),
                "peer_cold_ms": round(cold_ms, 3)}]
    if args.json:
        print(json.dumps(records))
        return
    print(f"sweep: {len(cloud)} points in the grid, {voxels.shape[0]} pillars, {kept} points kept "
          f"({len(cloud) - kept} beyond 32 a pillar)")
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread; warm vs cold max |diff| {err:.2e}")
    print(f"cold: median {cold_ms:.2f} ms (min {min(cold_times):.2f}, max {max(cold_times):.2f}) over {args.repeats}")
    print(f"warm: median {warm_ms:.2f} ms (min {min(warm_times):.2f}, max {max(warm_times):.2f}) over {args.repeats}")


if __name__ == "__main__":
    main()
