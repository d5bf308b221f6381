#pragma once
// The machine's own limits, measured in the same run as the kernels they are compared with:
// the FP32 FMA peak (independent FMA chains on the widest vectors the CPU has) and the copy
// bandwidth (a buffer far larger than the caches copied once, counting read and write).

namespace s2d::tools::bench {

struct MachineLimits {
  double fma_gflops = 0.0;  // per `threads` threads together
  double copy_gbps = 0.0;   // bytes read + written per second
  int threads = 1;
  const char* fma_target = "";
};

[[nodiscard]] MachineLimits measure_machine_limits(int threads);

}  // namespace s2d::tools::bench
