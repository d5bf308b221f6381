#pragma once
// The alternative the convolution kernel was chosen over: im2col into a pre-allocated
// buffer, then Eigen's GEMM (Eigen 3.4 from Debian), timed by the same harness at the same
// shape, so the decision in docs/architecture.md can be re-measured on any machine.

#include <vector>

#include "bench/bench_case.hpp"

namespace s2d::tools::bench {

// Empty when this CPU lacks AVX-512 (the file is compiled for x86-64-v4, where Eigen's
// packet math is widest) or on other architectures.
[[nodiscard]] std::vector<BenchCase> eigen_cases(bool quick);

}  // namespace s2d::tools::bench
