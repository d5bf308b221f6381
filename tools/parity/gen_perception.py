#!/usr/bin/python3
"""Reference outputs of the PyTorch perception mirror for the C++ graph's parity test
(tests/unit/runtime/perception_parity_test.cpp).

    gen_perception.py --out DIR [--profile default] [--seed 7]

Writes DIR/perception_weights.safetensors (random, untrained weights of the mirror in
tools/train/s2d_perception.py, the layout the runtime loads) and DIR/perception_reference.safetensors:
a seeded synthetic sweep (`points`, with points outside the box, non-finite ones and a pillar
over capacity), the ego's F, heatmap logits, regression and confidence map, and the fusion of
the ego with 4 supporters (their F masked to the cells they send, their confidence maps as
weights): `fused_attention` and `fused_max`, and the attention-fused map through the fused
decoder (`fused_heatmap`, `fused_regression`). Maps are channels-last (H, W, C) as in C++.
"""

import argparse
import os
import sys

import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "train"))
sys.path.insert(0, os.path.join(HERE, "..", "python"))
import s2d_perception as sp  # noqa: E402
import s2d_safetensors  # noqa: E402

SUPPORTERS = 4


def synthetic_sweep(profile, g, n=24000):
    """Ground, box-shaped clusters, and the edge cases of the pillar grouping."""
    lo = torch.tensor([profile["x_min"], profile["y_min"]])
    hi = torch.tensor([profile["x_max"], profile["y_max"]])
    ground = torch.rand(n, 2, generator=g) * (hi - lo + 8) + lo - 4  # some outside the box
    ground_z = torch.full((n, 1), -1.8) + torch.randn(n, 1, generator=g) * 0.03
    clusters = []
    for _ in range(20):
        centre = torch.rand(2, generator=g) * (hi - lo) + lo
        pts = centre + (torch.rand(300, 2, generator=g) - 0.5) * torch.tensor([4.0, 1.8])
        z = torch.rand(300, 1, generator=g) * 1.6 - 1.8
        clusters.append(torch.cat([pts, z], 1))
    dense = torch.tensor([[1.1, 2.2, -1.0]]).repeat(80, 1) + torch.rand(80, 3, generator=g) * 0.05  # > 32 points
    xyz = torch.cat([torch.cat([ground, ground_z], 1)] + clusters + [dense])
    intensity = torch.rand(xyz.shape[0], 1, generator=g)
    points = torch.cat([xyz, intensity], 1)
    points = points[torch.randperm(points.shape[0], generator=g)]
    points[5, 0] = float("nan")
    points[6, 3] = float("inf")
    points[7, 2] = 5.0  # above z_max
    return points.contiguous()


def check_projection_math():
    """The mirror's fusion with projections and unit confidence is nn.MultiheadAttention."""
    pr = dict(sp.PROFILES["paper"], feature_channels=16, attention_heads=4, ffn_channels=8)
    fusion = sp.randomise(sp.Fusion(pr), 3)
    mha = torch.nn.MultiheadAttention(16, 4)
    mha.in_proj_weight.data = fusion.attention.in_proj_weight.data
    mha.in_proj_bias.data = fusion.attention.in_proj_bias.data
    mha.out_proj.weight.data = fusion.attention.out_proj.weight.data
    mha.out_proj.bias.data = fusion.attention.out_proj.bias.data
    feats = torch.randn(3, 16, 2, 5, generator=torch.Generator().manual_seed(4))
    seq = feats.permute(0, 2, 3, 1).reshape(3, 10, 16)
    expected, _ = mha(seq[0:1], seq, seq, need_weights=False)
    attended = expected[0].t().reshape(1, 16, 2, 5)
    expected = attended + fusion.ffn2(torch.relu(fusion.ffn1(attended)))
    got = fusion(feats, torch.ones(3, 1, 2, 5))
    err = (got - expected).abs().max().item()
    if err > 1e-5:
        raise SystemExit(f"gen_perception.py: the mirror's projected attention differs from nn.MultiheadAttention by {err}")


def hwc(x):  # (1, C, H, W) -> (H, W, C)
    return x[0].permute(1, 2, 0).contiguous()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--profile", default="default", choices=sorted(sp.PROFILES))
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    torch.set_num_threads(1)
    profile = sp.PROFILES[args.profile]
    model = sp.randomise(sp.PerceptionModel(profile, fused_decoder=True), args.seed).eval()
    g = torch.Generator().manual_seed(args.seed + 1)
    tensors = {}

    def put(name, t):
        t = t.detach().contiguous().float()
        tensors[name] = ("F32", list(t.shape), t.numpy().tobytes())

    with torch.no_grad():
        check_projection_math()
        sweeps = [synthetic_sweep(profile, g) for _ in range(1 + SUPPORTERS)]
        feats, confs = [], []
        for j, points in enumerate(sweeps):
            f = model.encode(points)
            heat, reg = model.decode(f)
            conf = sp.confidence_map(heat)
            if j == 0:
                put("points", points)
                put("features", hwc(f))
                put("heatmap", hwc(heat))
                put("regression", hwc(reg))
                put("confidence", hwc(conf))
            else:
                # Message packing leaves zeros where a supporter sends nothing.
                sent = (torch.rand(1, 1, *f.shape[2:], generator=g) < 0.5).float()
                f = f * sent
                put(f"supporter{j}.features", hwc(f))
                put(f"supporter{j}.confidence", hwc(conf))
            feats.append(f)
            confs.append(conf)
        stacked = torch.cat(feats)
        fused = model.fusion(stacked, torch.cat(confs))
        put("fused_attention", hwc(fused))
        fused_heat, fused_reg = model.decode_fused(fused)
        put("fused_heatmap", hwc(fused_heat))
        put("fused_regression", hwc(fused_reg))
        put("fused_max", hwc(sp.max_fusion(stacked)))
    os.makedirs(args.out, exist_ok=True)
    sp.export_safetensors(model, os.path.join(args.out, "perception_weights.safetensors"),
                          {"note": "untrained: random weights for parity (tools/parity/gen_perception.py)",
                           "seed": str(args.seed)})
    s2d_safetensors.save(os.path.join(args.out, "perception_reference.safetensors"), tensors,
                         {"generator": "tools/parity/gen_perception.py", "profile": profile["name"],
                          "seed": str(args.seed), "torch": torch.__version__})


if __name__ == "__main__":
    main()
