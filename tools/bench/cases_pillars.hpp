#pragma once
// The PointPillars encoder as a bench case: one LiDAR sweep through group_points, the pillar
// net of a kernel table and scatter_pillars into the paper's grid (x in [-36, 36), y in
// [-12, 12), z in [-3, 1), 0.125 m: a 192 x 576 x 64 canvas), the whole encode per run.
// tools/bench/peer_pillars.py writes the sweep (--points-out) and times the PyTorch peer on
// exactly the same points under the same case name.

#include <string>
#include <vector>

#include "bench/bench_case.hpp"
#include "s2d/kernels/kernel_table.hpp"

namespace s2d::tools::bench {

// Case "pillars_paper" over the sweep in `points_file` (float32 x, y, z, intensity records,
// the KITTI layout). Every buffer comes from one arena taken here, so runs allocate nothing.
// Grouping is a serial scatter, so for parts > 1 only the pillar net is split over pillars:
// part 0 groups, every part runs its share of the pillars, part 0 scatters, with spin
// barriers between the stages. All `parts` calls of a run must therefore run at the same
// time, as the harness's multi-thread runs do.
// Throws std::runtime_error when the file cannot be read or is not a sweep.
[[nodiscard]] std::vector<BenchCase> pillar_cases(const s2d::kernels::KernelTable& table, const std::string& points_file);

}  // namespace s2d::tools::bench
