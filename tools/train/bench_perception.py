#!/usr/bin/python3
"""PyTorch side of `s2d bench perception`: the mirror (s2d_perception.py) with the weights the
C++ bench wrote, on the same sweep, one thread, eval mode under torch.no_grad().

    bench_perception.py --weights W.safetensors --points SWEEP.bin [--supporters 4] [--repeats 7]

prints one JSON object: encode_ms, decode_ms, encode_decode_ms, fusion_ms (attention over the
ego and the supporters, Eq. 9), max_fusion_ms; medians after 2 warm-up runs. Pillar grouping
runs inside encode here, as it does in the C++ encode.
"""

import argparse
import json
import statistics
import time

import numpy as np
import torch

import s2d_perception as sp


def median_ms(fn, repeats):
    for _ in range(2):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--weights", required=True)
    ap.add_argument("--points", required=True)
    ap.add_argument("--supporters", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    torch.set_num_threads(1)
    model = sp.load_safetensors(args.weights).eval()
    points = torch.from_numpy(np.fromfile(args.points, dtype=np.float32).reshape(-1, 4).copy())
    out = {}
    with torch.no_grad():
        f = model.encode(points)
        out["encode_ms"] = median_ms(lambda: model.encode(points), args.repeats)
        out["decode_ms"] = median_ms(lambda: (lambda h: sp.confidence_map(h[0]))(model.decode(f)), args.repeats)

        def encode_decode():
            heat, _ = model.decode(model.encode(points))
            sp.confidence_map(heat)

        out["encode_decode_ms"] = median_ms(encode_decode, args.repeats)
        agents = torch.cat([f] * (1 + args.supporters))
        conf = torch.rand(agents.shape[0], 1, *f.shape[2:])
        out["fusion_ms"] = median_ms(lambda: model.fusion(agents, conf), args.repeats)
        out["max_fusion_ms"] = median_ms(lambda: sp.max_fusion(agents), args.repeats)
    out["torch"] = torch.__version__
    print(json.dumps(out))


if __name__ == "__main__":
    main()
