#pragma once
// `s2d bench perception`: the perception graph (runtime/perception/) of one frame on one
// thread, encoder + decoder, and the fusion of the ego with 4 supporters, per profile; the
// PyTorch mirror (tools/train/bench_perception.py) timed on the same sweep and the same
// weights in the same run, and the ratio. Weights are random (untrained) for every profile
// here: the figures are speed, not detection quality.

#include <string>
#include <vector>

namespace s2d::tools::bench {

struct PerceptionBenchOptions {
  std::vector<std::string> profiles{"default", "paper"};
  bool peer = true;        // time the PyTorch mirror too
  std::string variant = "auto";
  std::string json_path;   // "-" for stdout (the table then goes to stderr)
};

int run_perception_bench(const PerceptionBenchOptions& options);

}  // namespace s2d::tools::bench
