#pragma once
// One timed operation of `s2d bench kernels`. A case prepares its inputs once (outside the
// timing) and exposes `run(part, parts)`, which does part `part` of `parts` equal shares of
// the work (rows, pillars, boxes): the harness times run(0, 1) on one thread, and run(i, n)
// on n threads at once for the multi-thread figure.

#include <functional>
#include <string>

namespace s2d::tools::bench {

struct BenchCase {
  std::string name;    // e.g. "conv3x3_64_64"; the peer scripts report under the same name
  std::string shape;   // e.g. "96x288x64"
  double flops = 0.0;  // useful floating-point operations per run (0 if not compute-bound)
  double bytes = 0.0;  // bytes that must move to/from memory per run (0 if not meaningful)
  const char* limit = "fma";  // the machine limit that binds: "fma" or "bandwidth"
  std::function<void(int part, int parts)> run;
};

// The share [begin, end) of `count` items for part `part` of `parts`.
inline std::pair<int, int> share(int count, int part, int parts) {
  const int begin = static_cast<int>(static_cast<long long>(count) * part / parts);
  const int end = static_cast<int>(static_cast<long long>(count) * (part + 1) / parts);
  return {begin, end};
}

}  // namespace s2d::tools::bench
