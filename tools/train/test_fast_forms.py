#!/usr/bin/python3
"""Self-check of the forms the training mirror computes faster than the textbook (the weights
they train must mean what the C++ graph makes of them):
- the flat pillar feature net (s2d_perception.PillarFeatureNet) against PointPillars over the
  padded (P, M, 10) tensor whose empty slots are zero, in training (batch statistics,
  running-statistics update, gradients) and in eval;
- the stride-2 3x3 convolution as space-to-depth + 2x2 (ConvBnRelu) against F.conv2d;
- the 2x2 stride-2 transposed convolution as 1x1 + depth-to-space (DeconvBnRelu) against
  F.conv_transpose2d; outputs and gradients of input and weight.

    /usr/bin/python3 tools/train/test_fast_forms.py      # exit status 0 when every check passes
"""

import copy
import os
import sys

import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import s2d_perception as sp  # noqa: E402
from self_check import check, report  # noqa: E402


def padded_reference(net, feats, pillars):
    """The textbook form: scatter the points into M slots per pillar, linear + batch-norm over
    all P * M rows, ReLU, max over the slots. Run in float64 as the reference: PyTorch's own
    float32 batch-norm over the padded rows is off by ~1e-4 here, the flat form by ~1e-6."""
    p, m = pillars.counts.numel(), net.slots
    first = torch.cumsum(pillars.counts, 0) - pillars.counts
    order = torch.argsort(pillars.pillar, stable=True)
    slot = torch.empty_like(pillars.pillar)
    slot[order] = torch.arange(order.numel()) - first[pillars.pillar[order]]
    padded = torch.zeros(p, m, 10, dtype=feats.dtype)
    padded[pillars.pillar, slot] = feats
    y = net.bn(net.linear(padded.reshape(p * m, 10))).reshape(p, m, -1)
    return F.relu(y).max(1).values


def sweep(generator, n):
    """Points crowded into few cells, so that many pillars overflow their M slots."""
    xy = (torch.rand(n, 2, generator=generator) - 0.5) * torch.tensor([6.0, 3.0])
    z = torch.rand(n, 1, generator=generator) * 3.0 - 2.5
    i = torch.rand(n, 1, generator=generator)
    pts = torch.cat([xy, z, i], 1)
    pts[: n // 10, :2] = 0.1  # one pillar far beyond max_points_per_pillar
    return pts


def check_against(name, fast, reference, x, weight):
    """fast(x, weight) against reference(x, weight): outputs, input and weight gradients."""
    outs, grads = [], []
    for fn in (fast, reference):
        xi, wi = x.clone().requires_grad_(True), weight.clone().requires_grad_(True)
        y = fn(xi, wi)
        y.backward(torch.ones_like(y) + torch.arange(y.numel(), dtype=y.dtype).view_as(y) % 7)
        outs.append(y)
        grads.append((xi.grad, wi.grad))
    check(f"{name}: shapes equal", outs[0].shape == outs[1].shape, f"{tuple(outs[0].shape)} vs {tuple(outs[1].shape)}")
    if outs[0].shape != outs[1].shape:
        return
    for what, a, b in (("output", *outs), ("input gradient", grads[0][0], grads[1][0]),
                       ("weight gradient", grads[0][1], grads[1][1])):
        err = (a - b).abs().max().item()
        check(f"{name}: {what} equals the reference's", err < 1e-9, f"max abs error {err:.2e}")


def check_convolution_forms(g):
    x = torch.randn(2, 5, 10, 14, generator=g, dtype=torch.float64)
    w = torch.randn(7, 5, 3, 3, generator=g, dtype=torch.float64)
    check_against("stride-2 3x3 convolution", sp._conv3x3_stride2,
                  lambda xi, wi: F.conv2d(xi, wi, stride=2, padding=1), x, w)
    block = sp.ConvBnRelu(5, 7, 3, stride=2).double().eval()
    odd = torch.randn(1, 5, 9, 13, generator=g, dtype=torch.float64)
    with torch.no_grad():
        block.conv.weight.copy_(w)
        ref = F.relu(block.bn(F.conv2d(odd, w, stride=2, padding=1)))
        check("stride-2 block on odd sizes takes the plain convolution",
              torch.allclose(block(odd), ref, atol=1e-12, rtol=0))
    xd = torch.randn(2, 6, 5, 7, generator=g, dtype=torch.float64)
    wd = torch.randn(6, 4, 2, 2, generator=g, dtype=torch.float64)
    check_against("2x2 stride-2 transposed convolution", sp._deconv2x2_stride2,
                  lambda xi, wi: F.conv_transpose2d(xi, wi, stride=2), xd, wd)
    up = sp.DeconvBnRelu(6, 4).double().eval()
    with torch.no_grad():
        up.conv.weight.copy_(wd)
        ref = F.relu(up.bn(F.conv_transpose2d(xd, wd, stride=2)))
        check("transposed-convolution block equals F.conv_transpose2d + batch-norm + ReLU",
              torch.allclose(up(xd), ref, atol=1e-12, rtol=0))


def main():
    torch.manual_seed(3)
    g = torch.Generator().manual_seed(5)
    profile = sp.PROFILES["default"]
    pillars = sp.group_points(profile, sweep(g, 6000))
    feats = sp.decorate(profile, pillars)
    m = profile["max_points_per_pillar"]
    check("some pillars are full and some are not",
          bool((pillars.counts == m).any()) and bool((pillars.counts < m).any()),
          f"counts from {int(pillars.counts.min())} to {int(pillars.counts.max())}")
    check("points kept are the counts' sum", int(pillars.counts.sum()) == feats.shape[0])

    flat = sp.PillarFeatureNet(profile["pillar_channels"], m)
    with torch.no_grad():
        flat.bn.weight.uniform_(0.5, 1.5)
        flat.bn.bias.uniform_(-0.3, 0.3)
    padded = copy.deepcopy(flat).double()
    for train in (True, False):
        flat.train(train)
        padded.train(train)
        for net in (flat, padded):
            net.zero_grad()
        out_flat = flat(feats, pillars.pillar, pillars.counts)
        out_padded = padded_reference(padded, feats.double(), pillars)
        mode = "train" if train else "eval"
        err = (out_flat.double() - out_padded).abs().max().item()
        check(f"{mode}: outputs equal the padded form's", err < 1e-5, f"max abs error {err:.2e}")
        weights = torch.randn(out_flat.shape, generator=g)
        (out_flat * weights).sum().backward()
        (out_padded * weights.double()).sum().backward()
        for (name, a), (_, b) in zip(flat.named_parameters(), padded.named_parameters()):
            err = (a.grad.double() - b.grad).abs().max().item() / max(b.grad.abs().max().item(), 1e-12)
            check(f"{mode}: gradient of {name} equals the padded form's", err < 1e-4, f"relative error {err:.2e}")
        for (name, a), (_, b) in zip(flat.named_buffers(), padded.named_buffers()):
            err = (a.double() - b.double()).abs().max().item()
            check(f"{mode}: {name} equals the padded form's", err < 1e-5, f"max abs error {err:.2e}")
    check("the training step moved the running statistics",
          not torch.allclose(flat.bn.running_var, torch.ones_like(flat.bn.running_var)))
    check_convolution_forms(g)
    return report()


if __name__ == "__main__":
    sys.exit(main())
