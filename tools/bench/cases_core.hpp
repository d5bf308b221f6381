#pragma once
// Benchmark cases of the convolution, warp, attention and pooling kernels at the shapes the
// kernels issue names (the paper's 192 x 576 x 64 BEV map and the real-time 96 x 288).

#include <vector>

#include "bench/bench_case.hpp"
#include "s2d/kernels/kernel_table.hpp"
#include "s2d/platform/arena.hpp"

namespace s2d::tools::bench {

// Inputs live in `arena` and in the returned cases' captures; keep both alive while timing.
[[nodiscard]] std::vector<BenchCase> core_cases(const kernels::KernelTable& table, platform::Arena& arena, bool quick);

}  // namespace s2d::tools::bench
