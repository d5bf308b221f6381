#!/usr/bin/python3
"""Read and write safetensors files with the Python standard library only.

The format: an 8-byte little-endian unsigned header length N, N bytes of UTF-8 JSON mapping
each tensor name to {"dtype", "shape", "data_offsets": [begin, end]} (offsets relative to the
byte buffer after the header) plus an optional "__metadata__" object of strings, then the
byte buffer, covered exactly by the tensors.

This module is deliberately independent of the C++ reader in runtime/src/safetensors.cpp
(no shared code, no numpy), so the unit tests can check each side against the other:

    save(path, {"w": ("F32", [2, 3], struct.pack("<6f", *range(6)))}, {"profile": "test"})
    tensors, metadata = load(path)   # {"w": ("F32", [2, 3], b"...")}, {"profile": "test"}

Command line (used by tests/unit/runtime/safetensors_test.cpp):
    s2d_safetensors.py --selftest-write OUT   write the fixed file described by selftest_tensors()
    s2d_safetensors.py --selftest-read IN     exit 0 if IN holds exactly that content
    s2d_safetensors.py --dump IN              print names, dtypes, shapes and metadata
"""

import argparse
import json
import struct
import sys

DTYPE_SIZES = {
    "F64": 8, "I64": 8,
    "F32": 4, "I32": 4,
    "F16": 2, "BF16": 2, "I16": 2,
    "I8": 1, "U8": 1, "BOOL": 1,
}

# Real headers are kilobytes; a larger length means a corrupt file, not a big model.
MAX_HEADER_BYTES = 100 << 20


class SafetensorsError(ValueError):
    """A file or a set of tensors that does not follow the format."""


def _nbytes(dtype, shape):
    if dtype not in DTYPE_SIZES:
        raise SafetensorsError(f"unknown dtype {dtype!r}")
    if not isinstance(shape, (list, tuple)):
        raise SafetensorsError(f"shape {shape!r} is not a list")
    count = 1
    for extent in shape:
        if not isinstance(extent, int) or isinstance(extent, bool) or extent < 0:
            raise SafetensorsError(f"shape {shape!r} has an extent that is not a non-negative integer")
        count *= extent
    return count * DTYPE_SIZES[dtype]


def save(path, tensors, metadata=None):
    """Write `tensors` ({name: (dtype_str, shape, bytes)}) and string `metadata` to `path`.

    Tensors are laid out largest element size first, and the header is padded with spaces
    to a multiple of 8 bytes, so every tensor is aligned for its dtype (as the reference
    implementation does, and as the C++ reader requires).
    """
    metadata = dict(metadata or {})
    for key, value in metadata.items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise SafetensorsError(f"metadata {key!r}: keys and values must be strings")
    for name, (dtype, shape, data) in tensors.items():
        if name == "__metadata__":
            raise SafetensorsError("the tensor name '__metadata__' is reserved")
        if _nbytes(dtype, shape) != len(data):
            raise SafetensorsError(f"tensor {name!r}: shape {list(shape)} of {dtype} needs "
                                   f"{_nbytes(dtype, shape)} bytes, got {len(data)}")

    order = sorted(tensors, key=lambda name: (-DTYPE_SIZES[tensors[name][0]], name))
    header = {}
    offset = 0
    for name in order:
        dtype, shape, data = tensors[name]
        header[name] = {"dtype": dtype, "shape": list(shape), "data_offsets": [offset, offset + len(data)]}
        offset += len(data)
    if metadata:
        header["__metadata__"] = metadata
    text = json.dumps(header, separators=(",", ":"), ensure_ascii=False).encode("utf-8")
    text += b" " * (-len(text) % 8)
    with open(path, "wb") as out:
        out.write(struct.pack("<Q", len(text)))
        out.write(text)
        for name in order:
            out.write(bytes(tensors[name][2]))


def load(path):
    """Return ({name: (dtype_str, shape, bytes)}, metadata) read from `path`.

    Raises SafetensorsError when the file breaks the format: truncated, corrupt header,
    unknown dtype, sizes that disagree with shapes, overlaps, holes or trailing bytes.
    """
    with open(path, "rb") as f:
        blob = f.read()
    if len(blob) < 8:
        raise SafetensorsError(f"{path}: truncated: {len(blob)} bytes, a safetensors file needs at least 8")
    (length,) = struct.unpack("<Q", blob[:8])
    if length > MAX_HEADER_BYTES or 8 + length > len(blob):
        raise SafetensorsError(f"{path}: header length {length} exceeds file size {len(blob)}")
    try:
        header = json.loads(blob[8:8 + length].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise SafetensorsError(f"{path}: corrupt header: {error}") from error
    if not isinstance(header, dict):
        raise SafetensorsError(f"{path}: corrupt header: not a JSON object")
    buffer = blob[8 + length:]

    metadata = header.pop("__metadata__", {})
    if not isinstance(metadata, dict) or not all(isinstance(v, str) for v in metadata.values()):
        raise SafetensorsError(f"{path}: __metadata__ must be an object of strings")

    tensors = {}
    spans = []
    for name, entry in header.items():
        try:
            dtype, shape, (begin, end) = entry["dtype"], entry["shape"], entry["data_offsets"]
        except (TypeError, KeyError, ValueError) as error:
            raise SafetensorsError(f"{path}: tensor {name!r}: malformed entry {entry!r}") from error
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in (begin, end)) or not 0 <= begin <= end:
            raise SafetensorsError(f"{path}: tensor {name!r}: bad data_offsets {[begin, end]}")
        try:
            needed = _nbytes(dtype, shape)
        except SafetensorsError as error:
            raise SafetensorsError(f"{path}: tensor {name!r}: {error}") from error
        if needed != end - begin:
            raise SafetensorsError(f"{path}: tensor {name!r}: shape {shape} of {dtype} needs {needed} bytes, "
                                   f"data_offsets give {end - begin}")
        if end > len(buffer):
            raise SafetensorsError(f"{path}: tensor {name!r}: data_offsets {[begin, end]} lie outside the buffer")
        tensors[name] = (dtype, list(shape), buffer[begin:end])
        spans.append((begin, end, name))

    covered = 0
    for begin, end, name in sorted(spans):
        if begin != covered:
            kind = "overlap" if begin < covered else "hole"
            raise SafetensorsError(f"{path}: {kind} at tensor {name!r}: begins at {begin}, expected {covered}")
        covered = end
    if covered != len(buffer):
        raise SafetensorsError(f"{path}: {len(buffer) - covered} trailing bytes after the last tensor")
    return tensors, metadata


def selftest_tensors():
    """The fixed content of --selftest-write, which the C++ tests know too."""
    tensors = {
        "w": ("F32", [2, 3], struct.pack("<6f", 0.0, 1.0, 2.0, 3.0, 4.0, 5.0)),
        "idx": ("I64", [4], struct.pack("<4q", 10, 20, 30, 40)),
    }
    return tensors, {"profile": "test"}


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--selftest-write", metavar="OUT", help="write the fixed self-test file")
    group.add_argument("--selftest-read", metavar="IN", help="check that IN holds the self-test content")
    group.add_argument("--dump", metavar="IN", help="print the tensors and metadata of IN")
    args = parser.parse_args(argv)

    if args.selftest_write:
        save(args.selftest_write, *selftest_tensors())
        return 0
    path = args.selftest_read or args.dump
    try:
        tensors, metadata = load(path)
    except (OSError, SafetensorsError) as error:
        print(error, file=sys.stderr)
        return 1
    if args.dump:
        for name, (dtype, shape, data) in sorted(tensors.items()):
            print(f"{name}\t{dtype}\t{shape}\t{len(data)} bytes")
        for key, value in sorted(metadata.items()):
            print(f"metadata\t{key}\t{value}")
        return 0
    expected = selftest_tensors()
    if (tensors, metadata) != expected:
        print(f"{path}: content differs from the self-test file:\n  got      {(tensors, metadata)}\n"
              f"  expected {expected}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
