#pragma once
// The SIL world as a bench case: one 0.05 s step of the dense-intersection scenario (the
// busiest: queues on every arm, traffic sources, walkers, right of way), without LiDAR, so
// the figure is the world's own cost. 0.05 s divided by it is how much faster than real
// time the world steps. The step is sequential: the case runs on one thread only.

#include <vector>

#include "bench/bench_case.hpp"

namespace s2d::tools::bench {

// Case "world_step_dense_intersection".
[[nodiscard]] std::vector<BenchCase> world_cases();

}  // namespace s2d::tools::bench
