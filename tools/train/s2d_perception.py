#!/usr/bin/python3
"""The PyTorch mirror of the C++ perception graph (runtime/include/s2d/runtime/perception/).

Layer for layer the same model as runtime/src/perception/perception_model.cpp, with the same
parameter names, so `export_safetensors` writes a file the C++ side loads as it is:

    encoder: PointPillars (Lang et al. 2019) pillar feature net -> scatter -> BEV backbone -> F
    decoder: CenterPoint-style (Yin et al. 2021) shared 3x3 conv -> heatmap (3) + regression (24)
    fusion:  per-location multi-head attention with confidence weights + feed-forward (Eq. 9)
    fused_decoder (optional): a decoder of the same shape for the attention-fused map; without
             it the fused map goes through `decoder` (docs/architecture.md, "The fused decoder")

Maps are NCHW inside PyTorch (its native layout); the C++ graph is channels-last, and the
parity tools transpose at the boundary. Points are grouped into pillars exactly as
kernels/src/pillars.cpp does (float32 cell arithmetic, first max_points_per_pillar points of a
pillar, pillars in order of first appearance, at most max_pillars), so both sides see the
same pillars.

Regression channels per class c at [8c, 8c + 8): dx, dy (centre offset inside the cell, in
cells), z (m), log l, log w, log h (m), sin 2yaw, cos 2yaw (kernels/include/s2d/kernels/detection.hpp;
the paper's Eq. 2 says 8 per class without naming them: these are CenterPoint's, with the
heading as an axis, twice the yaw; metadata `heading` says so, HEADING_CODE).
"""

import math
import os
import re
import sys
import warnings
from typing import NamedTuple

import torch
import torch.nn as nn
import torch.nn.functional as F

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
import s2d_safetensors  # noqa: E402

CLASSES = ("vehicle", "bicycle", "pedestrian")
BOX_CHANNELS = 8
BN_EPS = 1e-3  # runtime/src/perception/perception_model.cpp kBatchNormEps
FUSED_DECODER = "fused_decoder"  # the prefix of its tensors; a file without them has none
HEADING_CODE = "sin 2yaw, cos 2yaw"  # perception_model.hpp kHeadingCode (metadata `heading`)
# PyTorch 1.13 calls scatter_reduce beta; its "amax" (the pillar max) is what the net needs.
warnings.filterwarnings("ignore", message=r"scatter_reduce\(\) is in beta")

# The same table as runtime/src/perception/profile.cpp (init refuses a weights file whose
# metadata names another profile; shapes are checked tensor by tensor).
_DEFAULT = dict(name="default", x_min=-36.0, x_max=36.0, y_min=-12.0, y_max=12.0, z_min=-3.0, z_max=1.0,
                cell=0.25, sensor_height=1.8, max_points_per_pillar=32, max_pillars=12000, pillar_channels=32,
                feature_channels=32, down_channels=64, down_blocks=2, deep_channels=64, deep_blocks=3, head_channels=32,
                attention_heads=1, attention_projections="query", attention_confidence=False, ffn_channels=64, max_candidates=256,
                max_detections=128, min_score=0.1, nms_iou=0.1)
PROFILES = {
    "default": _DEFAULT,
    "paper": dict(_DEFAULT, name="paper", cell=0.125, down_blocks=1, deep_blocks=0, max_pillars=40000, pillar_channels=64,
                  feature_channels=64, down_channels=128, head_channels=64, attention_projections="all", attention_confidence=True,
                  ffn_channels=128),
}


# attention_projections: "none" (q = k = v = the features), "query" (q = Wq f_0 + bq, k = v =
# the features) or "all" (nn.MultiheadAttention's); the signature's code for each, as
# runtime/src/perception/profile.cpp writes it.
PROJECTION_CODES = {"none": "0", "query": "q", "all": "1"}


def profile_signature(profile):
    """The line runtime/src/perception/profile.cpp's profile_signature() writes (%g numbers)."""
    g = lambda v: f"{float(torch.tensor(v, dtype=torch.float32)):g}"  # noqa: E731 (C++ prints the float32)
    p = profile
    return (f"grid {g(p['x_min'])} {g(p['x_max'])} {g(p['y_min'])} {g(p['y_max'])} {g(p['z_min'])} {g(p['z_max'])} "
            f"{g(p['cell'])} P {p['pillar_channels']} D {p['feature_channels']} B {p['down_channels']} "
            f"blocks {p['down_blocks']} Hc {p['head_channels']} heads {p['attention_heads']} "
            f"proj {PROJECTION_CODES[p['attention_projections']]} conf {int(p['attention_confidence'])} "
            f"F {p['ffn_channels']} h {g(p['sensor_height'])}"
            + (f" deep {p['deep_blocks']} B4 {p['deep_channels']}" if p["deep_blocks"] > 0 else ""))


def grid_shape(profile):
    f32 = lambda v: torch.tensor(v, dtype=torch.float32)  # noqa: E731
    cols = int(torch.round((f32(profile["x_max"]) - f32(profile["x_min"])) / f32(profile["cell"])))
    rows = int(torch.round((f32(profile["y_max"]) - f32(profile["y_min"])) / f32(profile["cell"])))
    return rows, cols


def _axis_index(v, lo, hi, cell, count):
    lo, cell = torch.tensor(lo, dtype=torch.float32), torch.tensor(cell, dtype=torch.float32)
    top = torch.minimum(torch.tensor(hi, dtype=torch.float32), lo + torch.tensor(float(count)) * cell)
    inside = (v >= lo) & (v < top)
    idx = ((v - lo) / cell).clamp(min=0).to(torch.int64).clamp(max=count - 1)
    return idx, inside


class Pillars(NamedTuple):
    """A sweep grouped into pillars, kept flat: only the points a pillar holds, no padding."""
    points: torch.Tensor  # (K, 4) the points kept, in sweep order
    pillar: torch.Tensor  # (K,) the pillar of each kept point
    counts: torch.Tensor  # (P,) points kept per pillar (at most max_points_per_pillar)
    cells: torch.Tensor  # (P,) each pillar's cell, row * cols + col


def group_points(profile, points):
    """points (N, 4) float32 -> Pillars as the C++ kernel forms them."""
    rows, cols = grid_shape(profile)
    m, max_pillars = profile["max_points_per_pillar"], profile["max_pillars"]
    points = points.to(torch.float32)
    col, in_x = _axis_index(points[:, 0], profile["x_min"], profile["x_max"], profile["cell"], cols)
    row, in_y = _axis_index(points[:, 1], profile["y_min"], profile["y_max"], profile["cell"], rows)
    z = points[:, 2]
    keep = in_x & in_y & (z >= profile["z_min"]) & (z < profile["z_max"]) & torch.isfinite(points[:, 3])
    idx = torch.nonzero(keep).squeeze(1)
    cell = (row * cols + col)[idx]
    # Pillars in order of first appearance, at most max_pillars of them.
    uniq, inverse, group_sizes = torch.unique(cell, return_inverse=True, return_counts=True)
    _, by_cell = torch.sort(inverse, stable=True)  # stable: a group's first entry is its first point
    first = by_cell[torch.cumsum(group_sizes, 0) - group_sizes]
    order = torch.argsort(first)
    rank_of_uniq = torch.empty_like(order)
    rank_of_uniq[order] = torch.arange(order.numel())
    pillar = rank_of_uniq[inverse]
    # Slot of each point inside its pillar: its rank among the pillar's points in sweep order.
    sorted_pillar, perm = torch.sort(pillar, stable=True)
    starts = torch.searchsorted(sorted_pillar, sorted_pillar, right=False)
    slot = torch.empty_like(pillar)
    slot[perm] = torch.arange(pillar.numel()) - starts
    ok = (pillar < max_pillars) & (slot < m)
    n_pillars = min(int(order.numel()), max_pillars)
    kept = pillar[ok]
    counts = torch.zeros(n_pillars, dtype=torch.int64).index_add_(0, kept, torch.ones_like(kept))
    return Pillars(points[idx[ok]], kept, counts, uniq[order[:n_pillars]])


def decorate(profile, pillars):
    """The 10 PointPillars features of each kept point (pillars.hpp): x, y, z, intensity, the
    offsets to its pillar's point mean and to the pillar's centre. -> (K, 10)."""
    rows, cols = grid_shape(profile)
    points, pillar, counts, cells = pillars
    xyz = points[:, :3]
    sums = torch.zeros(counts.numel(), 3, dtype=torch.float32).index_add_(0, pillar, xyz)
    mean = sums / counts.clamp(min=1).unsqueeze(1).float()
    cell = torch.tensor(profile["cell"], dtype=torch.float32)
    cx = torch.tensor(profile["x_min"], dtype=torch.float32) + ((cells % cols).float() + 0.5) * cell
    cy = torch.tensor(profile["y_min"], dtype=torch.float32) + ((cells // cols).float() + 0.5) * cell
    z_min, z_max = torch.tensor(profile["z_min"]), torch.tensor(profile["z_max"])
    cz = (z_min + 0.5 * (z_max - z_min)).expand_as(cx)
    centre = torch.stack([cx, cy, cz], 1)
    return torch.cat([points, xyz - mean[pillar], xyz - centre[pillar]], 1)


def _conv3x3_stride2(x, weight):
    """conv2d(x, weight, stride=2, padding=1) for even H and W in a form PyTorch 1.13 trains
    several times faster: space-to-depth, then a 2x2 convolution. Output (i, j) reads input
    rows 2i + d, d in {-1, 0, 1}; with d = 2a + p (a in {-1, 0}, p the row's parity) a 3x3
    tap becomes a 2x2 tap over the (C, p_row, p_col) channels of pixel_unshuffle, and the
    combination d = -2 (a = -1, p = 0) is the zero that F.pad puts in front of the kernel.
    (oneDNN's stride-2 backward ran at 38 GFLOP/s here, the 2x2 form at ~200.)"""
    o, c = weight.shape[:2]
    taps = F.pad(weight, (1, 0, 1, 0))  # (O, C, 4, 4): index 2 a' + p, a' = a + 1
    taps = taps.view(o, c, 2, 2, 2, 2).permute(0, 1, 3, 5, 2, 4).reshape(o, 4 * c, 2, 2)
    return F.conv2d(F.pad(F.pixel_unshuffle(x, 2), (1, 0, 1, 0)), taps)


def _deconv2x2_stride2(x, weight):
    """conv_transpose2d(x, weight, stride=2) for a 2x2 kernel as a 1x1 convolution to the four
    outputs of each input pixel, then depth-to-space: the same sums, and PyTorch 1.13's own
    transposed kernel trains ~1.7x slower here. Weight (Cin, Cout, 2, 2) -> (4 Cout, Cin)."""
    return F.pixel_shuffle(F.conv2d(x, weight.permute(1, 2, 3, 0).reshape(-1, weight.shape[0], 1, 1)), 2)


class ConvBnRelu(nn.Module):
    def __init__(self, cin, cout, k, stride=1):
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, k, stride=stride, padding=k // 2, bias=False)
        self.bn = nn.BatchNorm2d(cout, eps=BN_EPS)

    def forward(self, x):
        even = x.shape[2] % 2 == 0 and x.shape[3] % 2 == 0
        if self.conv.stride == (2, 2) and self.conv.kernel_size == (3, 3) and even:
            y = _conv3x3_stride2(x, self.conv.weight)
        else:
            y = self.conv(x)
        return F.relu(self.bn(y))


class DeconvBnRelu(nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.conv = nn.ConvTranspose2d(cin, cout, 2, stride=2, bias=False)
        self.bn = nn.BatchNorm2d(cout, eps=BN_EPS)

    def forward(self, x):
        return F.relu(self.bn(_deconv2x2_stride2(x, self.conv.weight)))


class PillarFeatureNet(nn.Module):
    """Linear (no bias), batch-norm, ReLU, max over a pillar's max_points_per_pillar slots, as
    PointPillars over a padded (P, M, 10) tensor whose empty slots are zero, but computed on
    the K kept points only (a sweep fills about an eighth of the slots). An empty slot's linear
    output is 0, so it enters the batch statistics as a zero row and the max as the
    normalised value of 0: the same outputs and gradients as the padded tensor
    (tools/train/test_fast_forms.py checks it against the padded form)."""

    def __init__(self, channels, slots):
        super().__init__()
        self.slots = slots  # max_points_per_pillar
        self.linear = nn.Linear(10, channels, bias=False)
        self.bn = nn.BatchNorm1d(channels, eps=BN_EPS)

    def forward(self, feats, pillar, counts):  # (K, 10), (K,), (P,) -> (P, C)
        y = self.linear(feats)
        mean, var = self._statistics(y, counts.numel() * self.slots)
        scale = self.bn.weight / torch.sqrt(var + self.bn.eps)
        shift = self.bn.bias - mean * scale  # an empty slot's value
        rows = torch.where((counts < self.slots).unsqueeze(1), shift.expand(counts.numel(), -1),
                           torch.full_like(shift, -math.inf).expand(counts.numel(), -1))
        best = rows.scatter_reduce(0, pillar.unsqueeze(1).expand_as(y), y * scale + shift, "amax", include_self=True)
        return F.relu(best)

    def _statistics(self, y, slots):
        """Batch-norm's (mean, biased variance) over all slots in training, where it also
        updates the running statistics as nn.BatchNorm1d does; the running ones in eval."""
        if not self.training:
            return self.bn.running_mean, self.bn.running_var
        empty = slots - y.shape[0]
        mean = y.sum(0) / slots
        var = (((y - mean) ** 2).sum(0) + empty * mean ** 2) / slots
        with torch.no_grad():
            m = self.bn.momentum
            self.bn.running_mean.mul_(1 - m).add_(m * mean)
            self.bn.running_var.mul_(1 - m).add_(m * var * (slots / max(slots - 1, 1)))
            self.bn.num_batches_tracked.add_(1)
        return mean, var


class Backbone(nn.Module):
    def __init__(self, pr):
        super().__init__()
        P, D, B = pr["pillar_channels"], pr["feature_channels"], pr["down_channels"]
        self.conv0 = ConvBnRelu(P, D, 3)
        for k in range(1 + pr["down_blocks"]):
            setattr(self, f"down{k}", ConvBnRelu(D if k == 0 else B, B, 3, stride=2 if k == 0 else 1))
        self.down_count = 1 + pr["down_blocks"]
        # The stride-4 stage (runtime/include/s2d/runtime/perception/perception_model.hpp).
        B4, self.deep_count = pr["deep_channels"], pr["deep_blocks"]
        for k in range(self.deep_count):
            setattr(self, f"deep{k}", ConvBnRelu(B if k == 0 else B4, B4, 3, stride=2 if k == 0 else 1))
        if self.deep_count:
            self.deep_up = DeconvBnRelu(B4, B)
            self.mid = ConvBnRelu(2 * B, B, 1)
        self.up = DeconvBnRelu(B, D)
        self.merge = ConvBnRelu(2 * D, D, 1)

    def forward(self, canvas):
        c0 = self.conv0(canvas)
        x = c0
        for k in range(self.down_count):
            x = getattr(self, f"down{k}")(x)
        if self.deep_count:
            d = x
            for k in range(self.deep_count):
                d = getattr(self, f"deep{k}")(d)
            x = self.mid(torch.cat([x, self.deep_up(d)], 1))
        return self.merge(torch.cat([c0, self.up(x)], 1))


class Decoder(nn.Module):
    def __init__(self, pr):
        super().__init__()
        self.shared = ConvBnRelu(pr["feature_channels"], pr["head_channels"], 3)
        self.heatmap = nn.Conv2d(pr["head_channels"], len(CLASSES), 1)
        self.regression = nn.Conv2d(pr["head_channels"], BOX_CHANNELS * len(CLASSES), 1)
        nn.init.constant_(self.heatmap.bias, -2.19)  # CenterPoint's prior: sigmoid = 0.1

    def forward(self, f):
        s = self.shared(f)
        return self.heatmap(s), self.regression(s)


class _Projections(nn.Module):
    """nn.MultiheadAttention's parameters under its names (in_proj_weight, out_proj.weight)."""

    def __init__(self, d):
        super().__init__()
        self.in_proj_weight = nn.Parameter(torch.empty(3 * d, d))
        self.in_proj_bias = nn.Parameter(torch.zeros(3 * d))
        self.out_proj = nn.Linear(d, d)
        nn.init.xavier_uniform_(self.in_proj_weight)


class Fusion(nn.Module):
    """Eq. 9: A = MHA(F_0; F_j) with the softmax weights of agent j scaled by Conf_j (not
    renormalised, as kernels/include/s2d/kernels/attention.hpp), then A + FFN(A)."""

    def __init__(self, pr):
        super().__init__()
        d = pr["feature_channels"]
        self.heads = pr["attention_heads"]
        mode = pr["attention_projections"]
        if mode not in PROJECTION_CODES:
            raise ValueError(f"attention_projections {mode!r} is not one of {sorted(PROJECTION_CODES)}")
        # Where2Comm's AttentionFusion has none: q = k = v = the features.
        self.attention = _Projections(d) if mode == "all" else None
        self.query = None
        if mode == "query":
            # Zero: the attention starts uniform over the agents, so
            # the supporters get gradient from the first step; q = f_0 would start saturated
            # on the ego's own vector (docs/architecture.md, "Perception").
            self.query = nn.Conv2d(d, d, 1)
            nn.init.zeros_(self.query.weight)
            nn.init.zeros_(self.query.bias)
        # Eq. 9's confidence weights (profile.hpp's attention_confidence says why the default
        # profile has none).
        self.confidence_weights = pr["attention_confidence"]
        self.ffn1 = nn.Conv2d(d, pr["ffn_channels"], 1)
        self.ffn2 = nn.Conv2d(pr["ffn_channels"], d, 1)

    def forward(self, feats, conf=None):
        """feats (A, D, H, W), agent 0 the ego; conf (A, 1, H, W) or None -> (1, D, H, W)."""
        a, d, h, w = feats.shape
        x = feats.permute(0, 2, 3, 1).reshape(a, h * w, d)
        hd = d // self.heads
        if self.attention is not None:
            wq, wk, wv = self.attention.in_proj_weight.split(d)
            bq, bk, bv = self.attention.in_proj_bias.split(d)
            q = F.linear(x[0], wq, bq).view(h * w, self.heads, hd)
            k = F.linear(x, wk, bk).view(a, h * w, self.heads, hd)
            v = F.linear(x, wv, bv).view(a, h * w, self.heads, hd)
        else:
            q = x[0] if self.query is None else F.linear(x[0], self.query.weight.view(d, d), self.query.bias)
            q = q.view(h * w, self.heads, hd)
            k = v = x.view(a, h * w, self.heads, hd)
        scores = torch.einsum("chd,achd->cha", q, k) / math.sqrt(hd)
        weights = torch.softmax(scores, dim=-1)
        if conf is not None and self.confidence_weights:
            weights = weights * conf.reshape(a, h * w).t().unsqueeze(1)
        out = torch.einsum("cha,achd->chd", weights, v).reshape(h * w, d)
        if self.attention is not None:
            out = self.attention.out_proj(out)
        attended = out.t().reshape(1, d, h, w)
        return attended + self.ffn2(F.relu(self.ffn1(attended)))


def max_fusion(feats):
    return feats.max(0, keepdim=True).values


class PerceptionModel(nn.Module):
    def __init__(self, profile, fused_decoder=False):
        super().__init__()
        self.profile = dict(profile)
        self.rows, self.cols = grid_shape(profile)
        self.pfn = PillarFeatureNet(profile["pillar_channels"], profile["max_points_per_pillar"])
        self.backbone = Backbone(profile)
        self.decoder = Decoder(profile)
        self.fusion = Fusion(profile)
        self.fused_decoder = Decoder(profile) if fused_decoder else None

    def pillarise(self, points):
        pillars = group_points(self.profile, points)
        return decorate(self.profile, pillars), pillars

    def encode_pillars(self, feats_list, pillars_list):
        """Batched: lists of decorated points and their Pillars -> F (N, D, H, W)."""
        p = self.profile["pillar_channels"]
        canvases = []
        for feats, pillars in zip(feats_list, pillars_list):
            canvas = torch.zeros(p, self.rows * self.cols, dtype=torch.float32)
            if pillars.counts.numel():
                canvas[:, pillars.cells] = self.pfn(feats, pillars.pillar, pillars.counts).t()
            canvases.append(canvas.view(p, self.rows, self.cols))
        return self.backbone(torch.stack(canvases))

    def encode(self, points):
        feats, pillars = self.pillarise(points)
        return self.encode_pillars([feats], [pillars])

    def decode(self, f):
        return self.decoder(f)

    def fused_heads(self):
        """The decoder of the attention-fused map: the fused decoder where the model has one."""
        return self.decoder if self.fused_decoder is None else self.fused_decoder

    def decode_fused(self, fused):
        return self.fused_heads()(fused)

    def add_fused_decoder(self):
        """Gives the fused map a decoder of its own, starting as a copy of the ego's (so the
        model decodes as before until it is trained)."""
        if self.fused_decoder is None:
            self.fused_decoder = Decoder(self.profile)
            self.fused_decoder.load_state_dict(self.decoder.state_dict())
        return self.fused_decoder


def confidence_map(heatmap_logits, sigma=1.0):
    """Eq. 3 as Where2Comm: Gaussian5(max_c sigmoid(H)), kernel exp(-r^2 / 2 s^2) / (2 pi s)."""
    r = torch.arange(-2, 3, dtype=torch.float32)
    yy, xx = torch.meshgrid(r, r, indexing="ij")
    kernel = torch.exp(-(xx ** 2 + yy ** 2) / (2 * sigma ** 2)) / (2 * math.pi * sigma)
    c = torch.sigmoid(heatmap_logits).max(1, keepdim=True).values
    return F.conv2d(c, kernel.view(1, 1, 5, 5), padding=2)


def ego_from_supporter_matrix(profile, ego_pose, supporter_pose):
    """The 2x3 pixel matrix M with (u, v) = M (c, r, 1): ego pixel (c, r) reads the supporter's
    map at (u, v). Poses are (x, y, yaw) in the world (the reported ones); pixel centres:
    ego pixel (c, r) is the ego-frame point p = (x_min + (c + 0.5) cell, y_min + (r + 0.5) cell),
    world = R(yaw_e) p + t_e, supporter point q = R(-yaw_s) (world - t_s), and
    (u, v) = ((q_x - x_min) / cell - 0.5, (q_y - y_min) / cell - 0.5). The same convention as
    the kernels' affine warp (kernels/include/s2d/kernels/warp.hpp: bilinear, zero padding).
    Float64 arithmetic, returned as a float32 (2, 3) tensor."""
    f32 = lambda v: float(torch.tensor(float(v), dtype=torch.float32))  # noqa: E731 (the profile is float32 in C++)
    x0, y0, cell = f32(profile["x_min"]), f32(profile["y_min"]), f32(profile["cell"])
    xe, ye, yaw_e = (float(v) for v in ego_pose)
    xs, ys, yaw_s = (float(v) for v in supporter_pose)
    d = yaw_e - yaw_s
    a = ((math.cos(d), -math.sin(d)), (math.sin(d), math.cos(d)))  # R(-yaw_s) R(yaw_e)
    cs, ss = math.cos(yaw_s), math.sin(yaw_s)
    bx, by = cs * (xe - xs) + ss * (ye - ys), -ss * (xe - xs) + cs * (ye - ys)  # R(-yaw_s) (t_e - t_s)
    px, py = x0 + 0.5 * cell, y0 + 0.5 * cell  # the centre of pixel (0, 0)
    # q = A (cell (c, r) + p00) + b and (u, v) = (q - p00) / cell.
    m = [[a[0][0], a[0][1], (a[0][0] * px + a[0][1] * py + bx - px) / cell],
         [a[1][0], a[1][1], (a[1][0] * px + a[1][1] * py + by - py) / cell]]
    return torch.tensor(m, dtype=torch.float64).to(torch.float32)


def warp_to_ego(map_nchw, matrix):
    """Samples `map_nchw` (N, C, H, W) at M (c, r, 1) for every output pixel (c, r): bilinear,
    0 outside the map (F.grid_sample, zeros padding, align_corners=False). `matrix` (2, 3) for
    all N maps or (N, 2, 3), one per map; from ego_from_supporter_matrix. -> (N, C, H, W)."""
    n, _, h, w = map_nchw.shape
    m = matrix.to(torch.float32)
    if m.dim() == 2:
        m = m.unsqueeze(0).expand(n, 2, 3)
    c = torch.arange(w, dtype=torch.float32).view(1, 1, w)
    r = torch.arange(h, dtype=torch.float32).view(1, h, 1)
    u = m[:, 0, 0].view(n, 1, 1) * c + m[:, 0, 1].view(n, 1, 1) * r + m[:, 0, 2].view(n, 1, 1)
    v = m[:, 1, 0].view(n, 1, 1) * c + m[:, 1, 1].view(n, 1, 1) * r + m[:, 1, 2].view(n, 1, 1)
    grid = torch.stack([(2 * u + 1) / w - 1, (2 * v + 1) / h - 1], dim=3)
    return F.grid_sample(map_nchw, grid.to(map_nchw.dtype), mode="bilinear", padding_mode="zeros", align_corners=False)


def randomise(model, seed):
    """Untrained but non-trivial weights (for parity and timing): every parameter and batch-norm
    statistic drawn from a seeded generator, scaled so activations keep their magnitude."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for name, t in list(model.named_parameters()) + list(model.named_buffers()):
            if name.endswith("num_batches_tracked"):
                continue
            if name.endswith("running_var"):
                t.copy_(torch.rand(t.shape, generator=g) * 0.5 + 0.5)
            elif name.endswith("running_mean") or name.endswith("bias"):
                t.copy_((torch.rand(t.shape, generator=g) - 0.5) * 0.2)
            elif name.endswith("bn.weight"):
                t.copy_(torch.rand(t.shape, generator=g) * 0.5 + 0.75)
            else:
                fan_in = t[0].numel() if t.dim() > 1 else t.numel()
                if "up.conv" in name:
                    fan_in = t.shape[0]
                bound = math.sqrt(3.0 / fan_in)
                t.copy_((torch.rand(t.shape, generator=g) * 2 - 1) * bound)
    return model


def state_tensors(model):
    out = {}
    for name, t in model.state_dict().items():
        if name.endswith("num_batches_tracked"):
            continue
        t = t.detach().contiguous().float()
        out[name] = ("F32", list(t.shape), t.numpy().tobytes())
    return out


def export_safetensors(model, path, metadata=None):
    meta = {"profile": model.profile["name"], "geometry": profile_signature(model.profile),
            "heading": HEADING_CODE, "format": "s2d perception weights v2"}
    meta.update(metadata or {})
    s2d_safetensors.save(path, state_tensors(model), meta)


def signature_blocks(geometry):
    """The backbone's block count in a profile_signature() line, or None."""
    found = re.search(r"\bblocks (\d+)\b", geometry or "")
    return int(found.group(1)) if found else None


def signature_deep_blocks(geometry):
    """The stride-4 stage's block count in a profile_signature() line (0: the line has none)."""
    found = re.search(r"\bdeep (\d+)\b", geometry or "")
    return int(found.group(1)) if found else 0


def _load_tensors(model, tensors, path, keep=(), missing_hint=""):
    """Every tensor of the model's state from a loaded safetensors file, checked by name, dtype
    and shape; those whose names start with one of `keep` stay as the model has them."""
    state = model.state_dict()
    for key in state:
        if key.endswith("num_batches_tracked") or key.startswith(keep):
            continue
        if key not in tensors:
            raise ValueError(f"{path}: missing tensor {key}{missing_hint}")
        dtype, shape, data = tensors[key]
        if dtype != "F32" or list(shape) != list(state[key].shape):
            raise ValueError(f"{path}: {key} is {dtype} {shape}, expected F32 {list(state[key].shape)}")
        state[key] = torch.frombuffer(bytearray(data), dtype=torch.float32).reshape(shape)
    model.load_state_dict(state)


def identity_conv_bn(block):
    """A ConvBnRelu that passes its input through: the centre tap the identity, batch-norm
    neutral. Exact on what it is given after a ReLU (x >= 0), so a network grown by such a
    block computes what it did before the block was added."""
    with torch.no_grad():
        w = block.conv.weight
        w.zero_()
        k = w.shape[2] // 2
        for c in range(min(w.shape[0], w.shape[1])):
            w[c, c, k, k] = 1.0
        block.bn.weight.fill_(1.0)
        block.bn.bias.zero_()
        block.bn.running_mean.zero_()
        block.bn.running_var.fill_(1.0 - BN_EPS)  # (var + eps) = 1


def grow_from_safetensors(path, profile):
    """A model of `profile` that starts from the weights of `path`, written for the same profile
    with fewer backbone blocks at stride 2 and/or without the stride-4 stage: every tensor of
    the file is taken as it is, the stride-2 blocks the file lacks (backbone.down{k}) and the
    stride-4 stage's merge (backbone.mid, [I | 0] over [d, u4]) start as identities, and the
    rest of that stage keeps PyTorch's initialisation, which the zero half of `mid` hides. So
    the grown model's outputs equal the file's. -> (model, names of the grown layers)."""
    tensors, metadata = s2d_safetensors.load(path)
    if metadata.get("profile") != profile["name"]:
        raise ValueError(f"{path}: weights are for profile {metadata.get('profile')!r}, not {profile['name']!r}")
    # Everything but the block counts must be the profile's: equal tensor shapes alone would
    # let weights for another cell size or sensor height through.
    geometry = metadata.get("geometry", "")
    blocks, deep = signature_blocks(geometry), signature_deep_blocks(geometry)
    if blocks is None or blocks > profile["down_blocks"]:
        raise ValueError(f"{path}: geometry {geometry!r} has no backbone to grow into {profile_signature(profile)!r}")
    if deep not in (0, profile["deep_blocks"]):
        raise ValueError(f"{path}: geometry {geometry!r} has a stride-4 stage of another depth than "
                         f"{profile_signature(profile)!r} (only a missing stage can be grown)")
    if geometry != profile_signature(dict(profile, down_blocks=blocks, deep_blocks=deep)):
        raise ValueError(f"{path}: geometry {geometry!r} differs from {profile_signature(profile)!r} by more than "
                         "the backbone blocks")
    model = PerceptionModel(profile)
    state = model.state_dict()
    missing = sorted({key.split(".")[1] for key in state
                      if key.startswith("backbone.") and not key.endswith("num_batches_tracked") and key not in tensors})
    for name in missing:
        if name.startswith("down") or name == "mid":
            identity_conv_bn(getattr(model.backbone, name))
    _load_tensors(model, tensors, path, keep=tuple(f"backbone.{g}." for g in missing),
                  missing_hint=" (only backbone blocks can be grown)")
    return model, missing


def load_safetensors(path, profile=None):
    """A model with the weights of `path` (the C++ loader's file); the profile from its metadata."""
    tensors, metadata = s2d_safetensors.load(path)
    name = metadata.get("profile")
    if profile is None:
        if name not in PROFILES:
            raise ValueError(f"{path}: metadata profile {name!r} is not one of {sorted(PROFILES)}")
        profile = PROFILES[name]
    elif name != profile["name"]:
        raise ValueError(f"{path}: weights are for profile {name!r}, not {profile['name']!r}")
    if metadata.get("geometry") != profile_signature(profile):
        raise ValueError(f"{path}: geometry {metadata.get('geometry')!r}, profile is {profile_signature(profile)!r}")
    model = PerceptionModel(profile, fused_decoder=any(k.startswith(FUSED_DECODER + ".") for k in tensors))
    _load_tensors(model, tensors, path)
    return model
