#pragma once
// `s2d bench kernels`: times every benchmark case on one thread and, with --threads N, on N
// threads at once; measures the machine's FMA peak and copy bandwidth in the same run and
// gives each kernel's share of the limit that binds it; with --peers, times the same
// operations in PyTorch (Debian's python3-torch) and OpenCV, as a user runs them (fresh
// outputs each call) and warm (outputs reused), and prints both ratios. The JSON is one list
// of records: the machine's limits first (machine_fma_peak, machine_copy_bandwidth), then
// one record per case, thread count and peer.

#include <string>
#include <vector>

namespace s2d::tools::bench {

struct BenchOptions {
  int threads = 1;
  bool peers = false;
  bool quick = false;             // smaller shapes, for a smoke run
  std::string variant = "auto";
  std::string json_path;          // "-" for stdout
  std::vector<std::string> only;  // case names to run (all when empty)
};

// Returns the process exit code: 0, or 1 with a message on stderr when a peer or the
// output file failed.
int run_kernel_bench(const BenchOptions& options);

}  // namespace s2d::tools::bench
