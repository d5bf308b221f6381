#!/usr/bin/python3
"""Reference outputs of PyTorch for the kernel parity tests (tests/unit/kernels/parity_test.cpp).

    gen_kernels.py OUT.safetensors

Runs each operation the C++ kernels implement in PyTorch (Debian's python3-torch) on fixed,
seeded inputs and stores inputs, weights and outputs. Feature maps are stored channels-last
(H, W, C), the layout of the C++ kernels; weights in PyTorch's own layouts, which the C++
packing functions take as they are.
"""

import math
import os
import sys

import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
import s2d_safetensors  # noqa: E402

tensors = {}


def put(name, t):
    t = t.detach().contiguous().float()
    tensors[name] = ("F32", list(t.shape), t.numpy().tobytes())


def uniform(shape, lo, hi, g):
    return torch.rand(shape, generator=g) * (hi - lo) + lo


def hwc(x):  # (1, C, H, W) -> (H, W, C)
    return x[0].permute(1, 2, 0)


def conv_cases():
    g = torch.Generator().manual_seed(1)
    for name, (c_in, c_out, h, w, k, s, p) in {
        "conv3x3": (16, 24, 9, 13, 3, 1, 1),
        "conv3x3s2": (8, 20, 11, 10, 3, 2, 1),
        "conv1x1": (32, 3, 6, 7, 1, 1, 0),
        "conv5x5": (5, 16, 8, 8, 5, 1, 2),
    }.items():
        x = torch.randn(1, c_in, h, w, generator=g)
        conv = torch.nn.Conv2d(c_in, c_out, k, stride=s, padding=p)
        conv.weight.data = uniform(conv.weight.shape, -0.3, 0.3, g)
        conv.bias.data = uniform(conv.bias.shape, -0.5, 0.5, g)
        put(f"{name}.x", hwc(x))
        put(f"{name}.weight", conv.weight)
        put(f"{name}.bias", conv.bias)
        put(f"{name}.y", hwc(conv(x)))
    # Conv -> BatchNorm (eval) -> ReLU, the backbone's block, folded by the C++ packer.
    x = torch.randn(1, 12, 7, 9, generator=g)
    conv = torch.nn.Conv2d(12, 16, 3, padding=1, bias=False)
    bn = torch.nn.BatchNorm2d(16).eval()
    conv.weight.data = uniform(conv.weight.shape, -0.3, 0.3, g)
    bn.weight.data = torch.rand(16, generator=g) + 0.5
    bn.bias.data = torch.randn(16, generator=g)
    bn.running_mean = torch.randn(16, generator=g)
    bn.running_var = torch.rand(16, generator=g) + 0.2
    put("convbn.x", hwc(x))
    put("convbn.weight", conv.weight)
    for field in ("weight", "bias", "running_mean", "running_var"):
        put(f"convbn.bn_{field}", getattr(bn, field))
    put("convbn.y", hwc(F.relu(bn(conv(x)))))


def deconv_cases():
    g = torch.Generator().manual_seed(2)
    for name, (c_in, c_out, h, w, k, p) in {"deconv4x4": (16, 8, 5, 7, 4, 1), "deconv2x2": (6, 10, 4, 3, 2, 0)}.items():
        x = torch.randn(1, c_in, h, w, generator=g)
        deconv = torch.nn.ConvTranspose2d(c_in, c_out, k, stride=2, padding=p)
        deconv.weight.data = uniform(deconv.weight.shape, -0.3, 0.3, g)
        deconv.bias.data = uniform(deconv.bias.shape, -0.5, 0.5, g)
        prelu = torch.nn.PReLU(c_out, init=0.2)
        put(f"{name}.x", hwc(x))
        put(f"{name}.weight", deconv.weight)
        put(f"{name}.bias", deconv.bias)
        put(f"{name}.slopes", prelu.weight)
        put(f"{name}.y", hwc(prelu(deconv(x))))


def warp_cases():
    g = torch.Generator().manual_seed(3)
    # DMVFN's warp (the flow in pixels; grid_sample bilinear, border padding, align_corners).
    h, w, c = 9, 14, 16
    x = torch.randn(1, c, h, w, generator=g)
    flow = (torch.rand(1, 2, h, w, generator=g) - 0.5) * 8
    flow[0, 0, 0, 0] = 40.0  # far outside: clamped to the border
    flow[0, 1, 2, 3] = -25.0
    gx = torch.linspace(-1.0, 1.0, w).view(1, 1, 1, w).expand(1, 1, h, w)
    gy = torch.linspace(-1.0, 1.0, h).view(1, 1, h, 1).expand(1, 1, h, w)
    f = torch.cat([flow[:, 0:1] / ((w - 1.0) / 2.0), flow[:, 1:2] / ((h - 1.0) / 2.0)], 1)
    grid = (torch.cat([gx, gy], 1) + f).permute(0, 2, 3, 1)
    put("flow.x", hwc(x))
    put("flow.flow", hwc(flow))
    put("flow.y", hwc(F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=True)))
    # OpenCOOD's warp_affine_simple: affine_grid + grid_sample with zero padding.
    a = 0.4
    theta = torch.tensor([[[math.cos(a), -math.sin(a), 0.3], [math.sin(a), math.cos(a), -0.2]]])
    for align in (False, True):
        grid = F.affine_grid(theta, [1, c, h + 3, w - 2], align_corners=align)
        put(f"affine{int(align)}.y", hwc(F.grid_sample(x, grid, mode="bilinear", padding_mode="zeros", align_corners=align)))
    put("affine.theta", theta[0])


def attention_cases():
    g = torch.Generator().manual_seed(4)
    c, heads, agents, h, w = 32, 4, 4, 3, 5
    feats = torch.randn(agents, h * w, c, generator=g)
    mha = torch.nn.MultiheadAttention(c, heads).eval()
    mha.in_proj_weight.data = uniform(mha.in_proj_weight.shape, -0.3, 0.3, g)
    mha.in_proj_bias.data = uniform(mha.in_proj_bias.shape, -0.2, 0.2, g)
    mha.out_proj.weight.data = uniform(mha.out_proj.weight.shape, -0.3, 0.3, g)
    mha.out_proj.bias.data = uniform(mha.out_proj.bias.shape, -0.2, 0.2, g)
    out, _ = mha(feats[0:1], feats, feats, need_weights=False)
    for j in range(agents):
        put(f"mha.f{j}", feats[j].reshape(h, w, c))
    put("mha.in_proj_weight", mha.in_proj_weight)
    put("mha.in_proj_bias", mha.in_proj_bias)
    put("mha.out_proj_weight", mha.out_proj.weight)
    put("mha.out_proj_bias", mha.out_proj.bias)
    put("mha.y", out[0].reshape(h, w, c))
    # Without projections, with confidence weights (Eq. 9), 2 heads, as batched matmul.
    conf = torch.rand(agents, h * w, generator=g)
    d = c // 2
    q = feats[0].view(h * w, 2, d).transpose(0, 1)                      # heads, cells, d
    kv = feats.permute(1, 0, 2).reshape(h * w, agents, 2, d).permute(2, 0, 1, 3)  # heads, cells, agents, d
    scores = torch.einsum("hcd,hcad->hca", q, kv) / math.sqrt(d)
    weights = torch.softmax(scores, dim=-1) * conf.t().unsqueeze(0)
    plain = torch.einsum("hca,hcad->hcd", weights, kv).transpose(0, 1).reshape(h, w, c)
    for j in range(agents):
        put(f"plain.conf{j}", conf[j].reshape(h, w, 1))
    put("plain.y", plain)


def pool_resize_cases():
    g = torch.Generator().manual_seed(5)
    x = torch.randn(1, 12, 9, 11, generator=g)
    put("pool.x", hwc(x))
    put("pool.max2", hwc(F.max_pool2d(x, 2, 2)))
    put("pool.max3", hwc(F.max_pool2d(x, 3, 2, 1)))
    put("pool.avg3", hwc(F.avg_pool2d(x, 3, 1, 1)))
    put("resize.up0", hwc(F.interpolate(x, size=(18, 22), mode="bilinear", align_corners=False)))
    put("resize.up1", hwc(F.interpolate(x, size=(17, 21), mode="bilinear", align_corners=True)))
    put("resize.down0", hwc(F.interpolate(x, size=(4, 5), mode="bilinear", align_corners=False)))


def main():
    torch.set_num_threads(1)
    with torch.no_grad():
        conv_cases()
        deconv_cases()
        warp_cases()
        attention_cases()
        pool_resize_cases()
    s2d_safetensors.save(sys.argv[1], tensors, {"generator": "tools/parity/gen_kernels.py", "torch": torch.__version__})


if __name__ == "__main__":
    main()
