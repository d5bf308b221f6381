#pragma once
// The SIL LiDAR as a bench case: one 64 x 1024 sweep of the ego's roof LiDAR at a town
// intersection with 60 actors (the ego among them) and 100 static occluders, with per-target
// hit counts and per-point labels, as the harness asks for them. The bound is 10 ms
// a sweep on one core.

#include <cstdint>
#include <vector>

#include "bench/bench_case.hpp"
#include "s2d/sim_harness/lidar.hpp"

namespace s2d::tools::bench {

// The case's scene: the same seed gives the same boxes. Ids 0..59 are the actors (0 is the
// ego, which carries the sensor), 1000.. the static boxes.
struct LidarBenchScene {
  std::vector<s2d::sim::LidarTarget> targets;
  s2d::sim::LidarPose ego;  // the roof sensor, body_id 0
};
[[nodiscard]] LidarBenchScene lidar_bench_scene(std::uint64_t seed);

// Case "lidar_64x1024_60actors". Ray casting is branchy scalar geometry with no roofline, so
// the record carries no flops or bytes (limit "fma", flops 0, as the NMS case). run(i, n)
// sweeps the i-th of n shares of the azimuth steps with a Lidar of its own (up to 64 parts);
// the parts together are the whole sweep, point for point.
[[nodiscard]] std::vector<BenchCase> lidar_cases();

}  // namespace s2d::tools::bench
