#!/usr/bin/python3
"""Self-check of the fusion stage's feature cache (train_perception.FeatureCache): a sample
drawn again takes its agents' maps from the cache without reading a frame, fuses to what
encoding its sweeps anew gives (exactly in single precision, within half precision's
rounding in the half-precision cache the stage uses), and a cache past its budget keeps
nothing and changes nothing.

    /usr/bin/python3 tools/train/test_feature_cache.py      # exit status 0 when every check passes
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
AGENTS = 3  # the ego and two supporters


class FakeDataset:
    """Frames of random sweeps inside the grid, counting how often one is read."""

    def __init__(self, frames):
        rng = np.random.default_rng(5)
        self.reads = 0
        self.frames = []
        for j in range(frames):
            f = {}
            for a in range(AGENTS):
                n = 3000
                f[f"agent{a}.points"] = np.stack([rng.uniform(-30, 30, n), rng.uniform(-10, 10, n),
                                                  rng.uniform(-1.5, 1.0, n), rng.uniform(0, 1, n)], 1).astype(np.float32)
                f[f"agent{a}.pose_reported"] = np.array([2.0 * a + 0.1 * j, -1.0 * a, 0.05 * a], np.float32)
            self.frames.append(f)

    def frame(self, j):
        self.reads += 1
        return self.frames[j]


def samples_with(cache, data):
    """Two samples (frames 1 and 2), each the ego and both supporters one frame late."""
    s = tp.FusionSamples.__new__(tp.FusionSamples)
    s.datasets, s.dirs, s.cache, s.max_latency, s.hidden_weight = [data], ["/fake"], cache, 1, 1.0
    height = DEFAULT["sensor_height"]
    s.items = [{"dataset": 0, "frame": t, "ego_height": height, "boxes": np.zeros((0, 7), np.float32),
                "classes": np.zeros(0, np.int64), "hidden": np.zeros(0, bool),
                "supporters": [[(t - 1, a, height), (t - 1, a, height)] for a in range(1, AGENTS)]}
               for t in (1, 2)]
    return s


def fused_of(model, samples):
    items = [samples.tensors(DEFAULT, i, False) for i in range(len(samples))]
    with torch.no_grad():
        fused, ego = tp.fuse(model, items, False, samples.cache)
    return fused, ego


def main():
    model = sp.randomise(sp.PerceptionModel(DEFAULT), seed=3).eval()
    reference, reference_ego = fused_of(model, samples_with(None, FakeDataset(3)))
    scale = float(reference.abs().max())
    check("the fused maps are not all zero", scale > 0.0, str(scale))

    data = FakeDataset(3)
    exact = samples_with(tp.FeatureCache(2**40, torch.float32), data)
    first, _ = fused_of(model, exact)
    reads = data.reads
    again, again_ego = fused_of(model, exact)
    sweeps = 2 * AGENTS
    # Each sample reads its own frame and the one before (its supporters' late sweeps).
    check("the first pass reads the frames and caches every sweep",
          reads == 4 and len(exact.cache.entries) == sweeps and exact.cache.misses == sweeps,
          f"reads {reads}, entries {len(exact.cache.entries)}, misses {exact.cache.misses}")
    check("the second pass reads no frame and takes every sweep from the cache",
          data.reads == reads and exact.cache.hits == sweeps, f"reads {data.reads - reads}, hits {exact.cache.hits}")
    check("encoding and caching give the maps of no cache", torch.equal(first, reference), "")
    check("the cached maps fuse to the same in single precision",
          torch.equal(again, reference) and torch.equal(again_ego, reference_ego),
          f"max abs difference {float((again - reference).abs().max()):.3g}")

    half = samples_with(tp.FeatureCache(2**40), FakeDataset(3))
    fused_of(model, half)
    from_half, _ = fused_of(model, half)
    error = float((from_half - reference).abs().max()) / scale
    check("the half-precision cache fuses within 0.5 % of the fused map's largest value", error < 5e-3, f"{error:.3g}")
    check("half precision takes 2 bytes a value",
          half.cache.bytes == sum(m.numel() for m, _ in half.cache.entries.values()) * 2, str(half.cache.bytes))

    one = next(iter(half.cache.entries.values()))[0].numel() * 2
    tight = samples_with(tp.FeatureCache(one - 1), FakeDataset(3))
    fused_of(model, tight)
    past_budget, _ = fused_of(model, tight)
    check("a cache smaller than one sweep keeps nothing and changes nothing",
          not tight.cache.entries and tight.cache.bytes == 0 and torch.equal(past_budget, reference),
          f"{len(tight.cache.entries)} entries")
    return report()


if __name__ == "__main__":
    sys.exit(main())
