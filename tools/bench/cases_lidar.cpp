#include "bench/cases_lidar.hpp"

#include <array>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <numbers>
#include <span>
#include <vector>

#include "s2d/sim_harness/geometry.hpp"
#include "s2d/sim_harness/random.hpp"

namespace s2d::tools::bench {

namespace {

using sim::Box3;
using sim::LidarTarget;
using sim::Material;
using sim::Pose2;
using sim::Rng;

// Two crossing roads through the origin, along x and y: two lanes each way (centres at 1.75
// and 5.25 m off the axis), a parking strip to 8.5 m, a sidewalk to 11.5 m, then buildings.
constexpr double kLaneCentres[2] = {1.75, 5.25};
constexpr double kParking = 7.75;
constexpr double kSidewalk = 10.0;
constexpr double kFacade = 12.0;
constexpr double kPi = std::numbers::pi;

// A place `along` metres out on arm `arm` (0: +x, 1: +y, 2: -x, 3: -y), `across` metres to the
// arm's left, heading outwards.
Pose2 on_arm(int arm, double along, double across, double yaw_offset = 0.0) {
  const double heading = arm * kPi / 2;
  const Pose2 frame{0.0, 0.0, heading};
  const sim::Vec2 p = frame.to_parent({along, across});
  return {p.x, p.y, heading + yaw_offset};
}

LidarTarget target(std::int32_t id, Pose2 pose, double length, double width, double height, Material m) {
  return {Box3{pose, 0.0, length, width, height}, id, m};
}

bool overlaps_any(const std::vector<LidarTarget>& placed, const Box3& b) {
  for (const LidarTarget& t : placed) {
    if (sim::footprints_overlap(t.box, b)) return true;
  }
  return false;
}

// 100 static boxes: 48 buildings, 12 walls, 6 hedges, 12 poles, 22 parked vehicles.
void add_static(Rng& rng, std::vector<LidarTarget>& out) {
  std::int32_t id = 1000;
  for (int arm = 0; arm < 4; ++arm) {
    for (const double side : {-1.0, 1.0}) {
      double along = kFacade + rng.uniform(0.0, 3.0);
      for (int k = 0; k < 6; ++k) {
        const double length = rng.uniform(10.0, 22.0), depth = rng.uniform(8.0, 16.0);
        const Pose2 p = on_arm(arm, along + 0.5 * length, side * (kFacade + 0.5 * depth));
        out.push_back(target(id++, p, length, depth, rng.uniform(5.0, 18.0), Material::kBuilding));
        along += length + rng.uniform(1.0, 6.0);
      }
    }
  }
  for (int k = 0; k < 18; ++k) {  // walls and hedges at the back of the sidewalk
    const bool hedge = k >= 12;
    const int arm = rng.integer(0, 3);
    const double side = rng.bernoulli(0.5) ? 1.0 : -1.0;
    const double length = rng.uniform(5.0, 15.0);
    const Pose2 p = on_arm(arm, rng.uniform(kFacade + 5.0, 100.0), side * (kFacade - 0.4));
    out.push_back(target(id++, p, length, hedge ? 1.0 : 0.3, hedge ? rng.uniform(1.0, 2.0) : rng.uniform(1.2, 2.5),
                         hedge ? Material::kVegetation : Material::kWall));
  }
  for (int k = 0; k < 12; ++k) {  // poles at the kerb
    const Pose2 p = on_arm(k % 4, rng.uniform(9.0, 80.0), (k % 8 < 4 ? 1.0 : -1.0) * (kSidewalk - 1.2));
    out.push_back(target(id++, p, 0.3, 0.3, rng.uniform(4.0, 8.0), Material::kPole));
  }
  for (int k = 0; k < 22;) {  // parked cars, vans and trucks in the parking strips
    const int arm = rng.integer(0, 3);
    const double side = rng.bernoulli(0.5) ? 1.0 : -1.0;
    const bool truck = rng.bernoulli(0.15);
    const double length = truck ? 8.0 : rng.uniform(4.0, 5.2);
    const LidarTarget t = target(id, on_arm(arm, rng.uniform(14.0, 90.0), side * kParking), length, truck ? 2.5 : 1.8,
                                 truck ? 3.2 : rng.uniform(1.4, 2.1), Material::kVehicle);
    if (overlaps_any(out, t.box)) continue;
    out.push_back(t);
    ++id;
    ++k;
  }
}

// 60 actors: the ego (id 0) and 39 more vehicles in the lanes, 8 bicycles at the lane edge,
// 12 pedestrians on the sidewalks and crossings.
void add_actors(Rng& rng, std::vector<LidarTarget>& out) {
  out.push_back(target(0, on_arm(2, 14.0, kLaneCentres[0], kPi), 4.6, 1.85, 1.5, Material::kVehicle));
  std::int32_t id = 1;
  const auto place = [&](const LidarTarget& t) {
    if (overlaps_any(out, t.box)) return false;
    out.push_back(t);
    ++id;
    return true;
  };
  while (id < 40) {
    const int arm = rng.integer(0, 3);
    const double side = rng.bernoulli(0.5) ? 1.0 : -1.0;  // left of the arm: inbound traffic
    const double lane = kLaneCentres[static_cast<std::size_t>(rng.integer(0, 1))];
    const bool big = rng.bernoulli(0.15);
    const Pose2 p = on_arm(arm, rng.uniform(9.0, 90.0), side * lane, side > 0 ? kPi : 0.0);
    place(target(id, p, big ? 6.5 : 4.5, big ? 2.2 : 1.8, big ? 2.8 : 1.5, Material::kVehicle));
  }
  while (id < 48) {
    const double side = rng.bernoulli(0.5) ? 1.0 : -1.0;
    const Pose2 p = on_arm(rng.integer(0, 3), rng.uniform(10.0, 70.0), side * 6.6, side > 0 ? kPi : 0.0);
    place(target(id, p, 1.8, 0.6, 1.7, Material::kBicycle));
  }
  while (id < 60) {
    const bool crossing = rng.bernoulli(0.3);
    const double side = rng.bernoulli(0.5) ? 1.0 : -1.0;
    const double along = crossing ? rng.uniform(9.0, 11.0) : rng.uniform(10.0, 60.0);
    const double across = crossing ? rng.uniform(-8.0, 8.0) : side * rng.uniform(8.8, 11.2);
    place(target(id, on_arm(rng.integer(0, 3), along, across, rng.uniform(-kPi, kPi)), 0.6, 0.6, 1.75,
                 Material::kPedestrian));
  }
}

constexpr int kMaxParts = 64;

struct LidarCase {
  LidarBenchScene scene;
  std::vector<sim::Lidar> lidars;  // one per part: a Lidar's scratch is its own
  std::vector<runtime::PointXYZI> points;
  std::vector<std::int32_t> labels;
  std::vector<std::uint32_t> hits;  // per part, one row of targets each
  Rng noise = Rng(2025).stream("bench/lidar");

  void run(int part, int parts) noexcept {
    if (parts > kMaxParts) {
      std::fprintf(stderr, "lidar_64x1024_60actors: at most %d parts\n", kMaxParts);
      std::abort();
    }
    sim::Lidar& lidar = lidars[static_cast<std::size_t>(part)];
    const auto [begin, end] = share(lidar.spec().azimuth_steps, part, parts);
    // A part's returns fit into its columns' share of the buffers: at most one per beam and column.
    const auto beams = static_cast<std::size_t>(lidar.spec().beams);
    const std::size_t first = beams * static_cast<std::size_t>(begin);
    const std::size_t count = beams * static_cast<std::size_t>(end - begin);
    const std::size_t n = scene.targets.size();
    const sim::LidarOutput out{std::span(points).subspan(first, count), std::span(labels).subspan(first, count),
                               std::span(hits).subspan(static_cast<std::size_t>(part) * n, n)};
    if (!lidar.sweep(scene.targets, scene.ego, noise, out, {begin, end})) std::abort();
  }
};

}  // namespace

LidarBenchScene lidar_bench_scene(std::uint64_t seed) {
  Rng rng = Rng(seed).stream("bench/lidar_scene");
  LidarBenchScene s;
  add_actors(rng, s.targets);
  add_static(rng, s.targets);
  const Box3& ego = s.targets.front().box;
  s.ego = {ego.pose, 1.8, 0};
  return s;
}

std::vector<BenchCase> lidar_cases() {
  auto c = std::make_shared<LidarCase>();
  c->scene = lidar_bench_scene(7);
  const sim::LidarSpec spec;  // the HDL-64E-like defaults
  for (int i = 0; i < kMaxParts; ++i) {
    auto lidar = sim::Lidar::create(spec, c->scene.targets.size());
    if (!lidar) {
      std::fprintf(stderr, "lidar_64x1024_60actors: %s\n", lidar.error().message.c_str());
      std::abort();
    }
    c->lidars.push_back(std::move(*lidar));
  }
  c->points.resize(c->lidars.front().max_points());
  c->labels.resize(c->lidars.front().max_points());
  c->hits.resize(c->scene.targets.size() * kMaxParts);
  BenchCase bc;
  bc.name = "lidar_64x1024_60actors";
  bc.shape = "64x1024, 60 actors + 100 static";
  bc.flops = 0.0;  // branchy scalar ray casting: no FMA roofline applies
  bc.limit = "fma";
  bc.run = [c](int part, int parts) { c->run(part, parts); };
  return {bc};
}

}  // namespace s2d::tools::bench
