#!/usr/bin/python3
"""Read SIL datasets (docs/sil_dataset.md) with numpy and the standard library alone.

    from sil_dataset import Dataset
    data = Dataset("out/dataset")
    frame = data.frame(0)           # dict of numpy arrays, plus "meta" (frame, time, route, agents)
    frame["agent0.points"]          # (N, 4) float32: x, y, z, intensity in the ego sensor frame
    frame["boxes"]                  # (M, 9) float32: x, y, z, length, width, height, yaw, vx, vy

    sil_dataset.py --summary DIR    # frames, agents, points and boxes per frame, classes
"""

import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
import s2d_safetensors  # noqa: E402

NUMPY_DTYPES = {"F32": np.float32, "F64": np.float64, "I32": np.int32, "I64": np.int64, "U8": np.uint8}
FORMAT_VERSION = 1


def load_frame(path):
    tensors, metadata = s2d_safetensors.load(path)
    if metadata.get("format_version") != str(FORMAT_VERSION):
        raise ValueError(f"{path}: format version {metadata.get('format_version')}, this reader knows {FORMAT_VERSION}")
    frame = {name: np.frombuffer(data, dtype=NUMPY_DTYPES[dtype]).reshape(shape)
             for name, (dtype, shape, data) in tensors.items()}
    frame["meta"] = {"frame": int(metadata["frame"]), "time_s": float(metadata["time_s"]),
                     "route": metadata.get("route", ""),
                     "agents": json.loads(metadata["agents"])}
    return frame


class Dataset:
    def __init__(self, directory):
        self.directory = directory
        with open(os.path.join(directory, "meta.json"), encoding="utf-8") as f:
            self.meta = json.load(f)
        if self.meta.get("format_version") != FORMAT_VERSION:
            raise ValueError(f"{directory}: format version {self.meta.get('format_version')}, "
                             f"this reader knows {FORMAT_VERSION}")
        frames_dir = os.path.join(directory, "frames")
        self.files = sorted(os.path.join(frames_dir, name) for name in os.listdir(frames_dir)
                            if name.endswith(".safetensors"))

    def __len__(self):
        return len(self.files)

    def frame(self, i):
        return load_frame(self.files[i])

    def __iter__(self):
        return (self.frame(i) for i in range(len(self)))


def summary(directory):
    data = Dataset(directory)
    print(f"{directory}: {len(data)} frames of '{data.meta['source']}', seed {data.meta['seed']}, "
          f"agents {data.meta['agent_kinds']}")
    classes = data.meta["classes"]
    points, boxes, per_class = [], [], np.zeros(len(classes), dtype=np.int64)
    for frame in data:
        points.append(sum(frame[f"agent{i}.points"].shape[0] for i in range(len(frame["meta"]["agents"]))))
        boxes.append(frame["boxes"].shape[0])
        per_class += np.bincount(frame["boxes.class"], minlength=len(classes))
    if points:
        print(f"points per frame (all agents): mean {np.mean(points):.0f}, boxes per frame: mean {np.mean(boxes):.1f}")
    print("boxes by class: " + ", ".join(f"{c} {n}" for c, n in zip(classes, per_class)))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--summary", metavar="DIR", required=True)
    summary(parser.parse_args().summary)


if __name__ == "__main__":
    main()
