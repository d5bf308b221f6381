#pragma once
// `s2d bench sil`: the software-in-loop harness's own speed (the LiDAR sweep now; the world
// step as it grows), timed by the same harness as the kernels.

#include <string>

namespace s2d::tools::bench {

struct SilBenchOptions {
  int threads = 1;
  std::string json_path;  // "-" for stdout
};

int run_sil_bench(const SilBenchOptions& options);

}  // namespace s2d::tools::bench
