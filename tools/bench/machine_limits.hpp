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

// out[i] = sum of inputs[j][i]: vector loads and non-temporal stores, nothing else. Timed as
// a case of its own, it is the floor of any kernel that reads the same maps and writes one
// (the attention core without projections reads N agents' maps and writes one).
void stream_sum(const float* const* inputs, int count, float* out, std::size_t n);

}  // namespace s2d::tools::bench
