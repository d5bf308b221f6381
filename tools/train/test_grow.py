#!/usr/bin/python3
"""Self-check of growing a detector by a backbone block (s2d_perception.grow_from_safetensors,
train_perception.py --stage detector --init): the grown model computes exactly what the
file's model computed, and files that cannot be grown are refused.

    /usr/bin/python3 tools/train/test_grow.py      # exit status 0 when every check passes
"""

import os
import sys
import tempfile

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import s2d_perception as sp  # noqa: E402
from self_check import check, report  # noqa: E402

DEFAULT = sp.PROFILES["default"]


def refuses(fn):
    try:
        fn()
    except ValueError as e:
        return str(e)
    return None


def heads(model, canvas):
    with torch.no_grad():
        return model.decoder(model.backbone(canvas))


def main():
    fewer = dict(DEFAULT, down_blocks=DEFAULT["down_blocks"] - 1)
    small = sp.randomise(sp.PerceptionModel(fewer), seed=7).eval()
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "fewer.safetensors")
        sp.export_safetensors(small, path)
        grown, names = sp.grow_from_safetensors(path, DEFAULT)
        grown.eval()
        check("the missing block is named", names == [f"down{DEFAULT['down_blocks']}"], str(names))

        canvas = torch.relu(torch.randn(2, DEFAULT["pillar_channels"], 24, 40, generator=torch.Generator().manual_seed(3)))
        for label, a, b in zip(("heatmap", "regression"), heads(small, canvas), heads(grown, canvas)):
            err = float((a - b).abs().max())
            check(f"grown {label} equals the file's", err == 0.0, f"max abs difference {err}")

        _, none_grown = sp.grow_from_safetensors(path, fewer)
        check("nothing grown for the file's own profile", none_grown == [], str(none_grown))
        check("the fusion layer is carried", all(torch.equal(p, q) for p, q in
                                                 zip(small.fusion.parameters(), grown.fusion.parameters())))

        paper = refuses(lambda: sp.grow_from_safetensors(path, sp.PROFILES["paper"]))
        check("another profile is refused", paper is not None and "profile" in paper, str(paper))
        wider = dict(DEFAULT, head_channels=2 * DEFAULT["head_channels"])
        shapes = refuses(lambda: sp.grow_from_safetensors(path, wider))
        check("another layer width is refused", shapes is not None and "differs" in shapes, str(shapes))
        # Same tensor shapes, another grid: only the geometry line tells them apart.
        higher = dict(DEFAULT, sensor_height=2.0)
        height = refuses(lambda: sp.grow_from_safetensors(path, higher))
        check("another sensor height is refused", height is not None and "differs" in height, str(height))
        # The committed weights' path: a file without the stride-4 stage grown by all of it.
        flat = dict(fewer, deep_blocks=0)
        flat_model = sp.randomise(sp.PerceptionModel(flat), seed=8).eval()
        flat_path = os.path.join(tmp, "flat.safetensors")
        sp.export_safetensors(flat_model, flat_path)
        deep_grown, deep_names = sp.grow_from_safetensors(flat_path, DEFAULT)
        deep_grown.eval()
        stage = [f"deep{k}" for k in range(DEFAULT["deep_blocks"])] + ["deep_up", f"down{DEFAULT['down_blocks']}", "mid"]
        check("the stride-4 stage is named", deep_names == sorted(stage), str(deep_names))
        for label, a, b in zip(("heatmap", "regression"), heads(flat_model, canvas), heads(deep_grown, canvas)):
            err = float((a - b).abs().max())
            check(f"{label} with a grown stride-4 stage equals the file's", err == 0.0, f"max abs difference {err}")
        other_depth = dict(DEFAULT, deep_blocks=DEFAULT["deep_blocks"] + 1)
        depth = refuses(lambda: sp.grow_from_safetensors(path, other_depth))
        check("a stride-4 stage of another depth is refused", depth is not None and "another depth" in depth, str(depth))
        shallower = dict(DEFAULT, down_blocks=DEFAULT["down_blocks"] - 2)
        shrink = refuses(lambda: sp.grow_from_safetensors(path, shallower))
        check("a file deeper than the profile is refused", shrink is not None and "no backbone to grow" in shrink,
              str(shrink))
    return report()


if __name__ == "__main__":
    sys.exit(main())
