#!/usr/bin/env python3
"""Peer timings for `s2d bench kernels --peers`, run with Debian's PyTorch (/usr/bin/python3).

    peers.py --json [--warm] [--names NAME,...] [--quick] [--points FILE]

Prints a JSON list of {"name", "shape", "peer", "ms"}: the median of repeated single-thread
runs (torch.set_num_threads(1)) after two warm-up runs, of the PyTorch operation that does
what the C++ case of the same name and shape does.

cold (default): as a user runs it: the default allocator and a fresh output every call.
--warm: outputs reused: `out=` where the operation has it; the caller also runs this process
under jemalloc (LD_PRELOAD) told never to return freed memory (MALLOC_CONF
dirty_decay_ms:-1,muzzy_decay_ms:-1), so that freed outputs are reused instead of
page-faulted anew; jemalloc's default purges allocations above 8 MiB at once.
"""

import argparse
import json
import math
import os
import statistics
import sys
import time

try:
    import torch
    import torch.nn.functional as F
except ImportError as error:  # the caller turns this into a clear message
    print(f"peers.py: PyTorch is not importable ({error}); run with /usr/bin/python3 "
          "and install python3-torch", file=sys.stderr)
    sys.exit(3)

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


def median_ms(fn, min_runs=7, min_seconds=0.3):
    for _ in range(2):
        fn()
    times = []
    start = time.perf_counter()
    while len(times) < min_runs or (time.perf_counter() - start < min_seconds and len(times) < 50):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def nhwc(h, w, c):
    return torch.randn(1, c, h, w).contiguous(memory_format=torch.channels_last)


def conv3x3(h, w, c, warm):
    x = nhwc(h, w, c)
    weight = torch.randn(c, c, 3, 3).contiguous(memory_format=torch.channels_last) * 0.05
    bias = torch.randn(c)
    return lambda: F.conv2d(x, weight, bias, padding=1)


def deconv(h, w, c_in, c_out, warm):
    x = nhwc(h, w, c_in)
    weight = torch.randn(c_in, c_out, 4, 4) * 0.05
    slope = torch.tensor([0.25])
    return lambda: F.prelu(F.conv_transpose2d(x, weight, stride=2, padding=1), slope)


def flow_warp(h, w, c, warm):
    # DMVFN's warp: the flow (pixels) normalised to grid_sample's [-1, 1], added to the
    # cached base grid; bilinear, border padding, align_corners=True.
    x = nhwc(h, w, c)
    flow = (torch.rand(1, 2, h, w) - 0.5) * 6
    gx = torch.linspace(-1.0, 1.0, w).view(1, 1, 1, w).expand(1, 1, h, w)
    gy = torch.linspace(-1.0, 1.0, h).view(1, 1, h, 1).expand(1, 1, h, w)
    base = torch.cat([gx, gy], 1)

    def run():
        f = torch.cat([flow[:, 0:1] / ((w - 1.0) / 2.0), flow[:, 1:2] / ((h - 1.0) / 2.0)], 1)
        grid = (base + f).permute(0, 2, 3, 1)
        return F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=True)
    return run


def affine_warp(h, w, c, warm):
    # OpenCOOD's warp_affine_simple: affine_grid + grid_sample, zero padding.
    x = nhwc(h, w, c)
    a = 0.1745
    theta = torch.tensor([[[math.cos(a), -math.sin(a) * h / w, 0.22], [math.sin(a) * w / h, math.cos(a), -0.17]]])

    def run():
        grid = F.affine_grid(theta, [1, c, h, w], align_corners=False)
        return F.grid_sample(x, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    return run


def attention_plain(h, w, c, agents, heads, warm):
    # Where2Comm's per-location attention as batched matmul + softmax over (cells, agents),
    # with the confidence weights of Eq. 9.
    cells = h * w
    x = torch.randn(cells, agents, c)
    conf = torch.rand(cells, 1, agents)
    q = x[:, 0:1, :]
    out = torch.empty(cells, 1, c) if warm else None
    scale = 1.0 / math.sqrt(c // heads)

    def run():
        scores = torch.bmm(q, x.transpose(1, 2)) * scale
        attn = torch.softmax(scores, dim=-1) * conf
        return torch.bmm(attn, x, out=out) if warm else torch.bmm(attn, x)
    return run


def attention_heads(h, w, c, agents, heads, warm):
    # The same per head: channels split into heads as nn.MultiheadAttention splits them
    # (head-major), the agents of a cell and head as one batch of the matmuls.
    cells, d = h * w, c // heads
    x = torch.randn(cells, agents, c)
    conf = torch.rand(cells, 1, 1, agents)
    xh = x.view(cells, agents, heads, d).transpose(1, 2)  # cells, heads, agents, d
    q = xh[:, :, 0:1, :]
    out = torch.empty(cells, heads, 1, d) if warm else None
    scale = 1.0 / math.sqrt(d)

    def run():
        scores = torch.matmul(q, xh.transpose(-1, -2)) * scale
        attn = torch.softmax(scores, dim=-1) * conf
        return torch.matmul(attn, xh, out=out) if warm else torch.matmul(attn, xh)
    return run


def attention_proj(h, w, c, agents, heads, warm):
    cells = h * w
    mha = torch.nn.MultiheadAttention(c, heads)
    mha.eval()
    query = torch.randn(1, cells, c)
    kv = torch.randn(agents, cells, c)
    return lambda: mha(query, kv, kv, need_weights=False)[0]


def max_pool(h, w, c, warm):
    x = nhwc(h, w, c)
    return lambda: F.max_pool2d(x, 2, 2)


def shape(h, w, c):
    return f"{h}x{w}x{c}"


def cases(quick, points):
    big = (96, 288) if quick else (192, 576)
    yield "conv3x3_64_64", shape(96, 288, 64), lambda warm: conv3x3(96, 288, 64, warm)
    if not quick:
        yield "conv3x3_64_64", shape(192, 576, 64), lambda warm: conv3x3(192, 576, 64, warm)
    yield "deconv4x4s2_64_32", shape(96, 288, 64) + "->" + shape(192, 576, 32), lambda warm: deconv(96, 288, 64, 32, warm)
    yield "flow_warp_64", shape(*big, 64), lambda warm: flow_warp(*big, 64, warm)
    yield "affine_warp_64", shape(*big, 64), lambda warm: affine_warp(*big, 64, warm)
    yield "attention_5agents_8heads_proj", shape(96, 288, 64), lambda warm: attention_proj(96, 288, 64, 5, 8, warm)
    yield "attention_5agents_8heads", shape(96, 288, 64), lambda warm: attention_heads(96, 288, 64, 5, 8, warm)
    yield "attention_5agents_1heads", shape(*big, 64), lambda warm: attention_plain(*big, 64, 5, 1, warm)
    yield "maxpool2x2_64", shape(*big, 64), lambda warm: max_pool(*big, 64, warm)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", required=True)
    parser.add_argument("--warm", action="store_true")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--names", default="")
    parser.add_argument("--points", default="")
    args = parser.parse_args()
    torch.set_num_threads(1)
    wanted = set(filter(None, args.names.split(",")))
    records = []
    with torch.no_grad():
        for name, shp, make in cases(args.quick, args.points):
            if wanted and name not in wanted:
                continue
            print(f"peers.py: timing {name} {shp} ({'warm' if args.warm else 'cold'})", file=sys.stderr)
            records.append({"name": name, "shape": shp, "peer": "torch", "ms": median_ms(make(args.warm))})
    json.dump(records, sys.stdout)
    print()


if __name__ == "__main__":
    main()
