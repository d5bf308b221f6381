#!/usr/bin/python3
"""Write PyTorch's forward pass of nn.Linear (with each activation) and nn.GRUCell on fixed
random inputs to a safetensors file, for the C++ parity test (kernels_parity_dense).

Run with Debian's interpreter, which has python3-torch:
    /usr/bin/python3 tools/parity/gen_dense.py --out build/.../dense_parity.safetensors

Each case <name> stores its inputs, parameters and PyTorch's output as tensors named
"<name>.<role>" (Linear: x, weight, bias, slopes, y; GRUCell: x, h, weight_ih, weight_hh,
bias_ih, bias_hh, h_out), all F32; a parameter the layer lacks is absent. Metadata: "cases"
(comma-separated names) and, per case, "<name>.kind" (linear, gru) and for Linear
"<name>.activation" (none, relu, prelu, sigmoid). The seed is fixed: the file is the same
on every run of the same PyTorch.
"""

import argparse
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent / "python"))
import s2d_safetensors  # noqa: E402  (the project's stdlib writer, found next to this tool)

try:
    import torch
except ImportError:
    print("gen_dense.py: PyTorch is missing; run it with /usr/bin/python3 (Debian's python3-torch)",
          file=sys.stderr)
    sys.exit(1)

# (name, batch, in, out, bias, activation, PReLU parameters)
LINEAR_CASES = [
    ("linear_relu", 1, 64, 32, True, "relu", 0),
    ("linear_none", 3, 37, 19, True, "none", 0),
    ("linear_sigmoid_nobias", 2, 5, 7, False, "sigmoid", 0),
    ("linear_prelu_channel", 2, 17, 23, True, "prelu", 23),
    ("linear_prelu_shared", 4, 130, 9, True, "prelu", 1),
    ("linear_wide", 5, 256, 128, True, "relu", 0),
]

# (name, batch, input, hidden, bias)
GRU_CASES = [
    ("gru_square", 1, 64, 64, True),
    ("gru_odd", 3, 13, 21, True),
    ("gru_nobias", 2, 7, 5, False),
    ("gru_wide", 2, 128, 256, True),
]


def f32(tensor):
    t = tensor.detach().to(torch.float32).contiguous()
    return ("F32", list(t.shape), t.numpy().astype("<f4").tobytes())


def uniform(shape, lo, hi):
    return torch.rand(shape, dtype=torch.float32) * (hi - lo) + lo


def linear_case(name, batch, n_in, n_out, bias, activation, slopes, tensors, metadata):
    layer = torch.nn.Linear(n_in, n_out, bias=bias)
    x = uniform((batch, n_in), -2.0, 2.0)
    y = layer(x)
    if activation == "relu":
        y = torch.relu(y)
    elif activation == "sigmoid":
        y = torch.sigmoid(y)
    elif activation == "prelu":
        prelu = torch.nn.PReLU(slopes)
        with torch.no_grad():
            prelu.weight.copy_(uniform((slopes,), 0.0, 0.5))  # not the constant 0.25 default
        y = prelu(y)
        tensors[name + ".slopes"] = f32(prelu.weight)
    tensors[name + ".x"] = f32(x)
    tensors[name + ".weight"] = f32(layer.weight)
    if bias:
        tensors[name + ".bias"] = f32(layer.bias)
    tensors[name + ".y"] = f32(y)
    metadata[name + ".kind"] = "linear"
    metadata[name + ".activation"] = activation


def gru_case(name, batch, n_input, hidden, bias, tensors, metadata):
    cell = torch.nn.GRUCell(n_input, hidden, bias=bias)
    x = uniform((batch, n_input), -2.0, 2.0)
    h = uniform((batch, hidden), -1.0, 1.0)
    h_out = cell(x, h)
    tensors[name + ".x"] = f32(x)
    tensors[name + ".h"] = f32(h)
    tensors[name + ".weight_ih"] = f32(cell.weight_ih)
    tensors[name + ".weight_hh"] = f32(cell.weight_hh)
    if bias:
        tensors[name + ".bias_ih"] = f32(cell.bias_ih)
        tensors[name + ".bias_hh"] = f32(cell.bias_hh)
    tensors[name + ".h_out"] = f32(h_out)
    metadata[name + ".kind"] = "gru"


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="safetensors file to write")
    args = parser.parse_args(argv)

    torch.manual_seed(20250)
    torch.set_num_threads(1)
    tensors, metadata = {}, {}
    with torch.no_grad():
        for case in LINEAR_CASES:
            linear_case(*case, tensors, metadata)
        for case in GRU_CASES:
            gru_case(*case, tensors, metadata)
    metadata["cases"] = ",".join(c[0] for c in LINEAR_CASES + GRU_CASES)
    metadata["torch"] = torch.__version__

    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    s2d_safetensors.save(str(out), tensors, metadata)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
