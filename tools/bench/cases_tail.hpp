#pragma once
// Benchmark cases of the perception tail: top-k over the class heatmap, rotated-box NMS,
// and the Where2Comm confidence map (channel-max sigmoid + 5 x 5 Gaussian), at the paper's
// geometry (192 x 576 cells, 3 classes).

#include <vector>

#include "bench/bench_case.hpp"
#include "s2d/kernels/kernel_table.hpp"

namespace s2d::tools::bench {

// The cases run the kernels of `table`, which must outlive them.
[[nodiscard]] std::vector<BenchCase> tail_cases(const s2d::kernels::KernelTable& table);

}  // namespace s2d::tools::bench
