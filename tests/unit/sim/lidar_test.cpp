#include "s2d/sim_harness/lidar.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <vector>

#include "s2d/platform/alloc_counter.hpp"

namespace s2d::sim {
namespace {

using runtime::PointXYZI;

constexpr double kDeg = std::numbers::pi / 180.0;

// No noise, no dropout, no intensity rounding: ranges can be compared with hand-computed ones.
LidarSpec exact_spec() {
  LidarSpec s;
  s.range_noise_sigma = 0.0;
  s.dropout_probability = 0.0;
  s.intensity_noise_sigma = 0.0;
  s.intensity_quantum = 0.0;
  return s;
}

Lidar make_lidar(const LidarSpec& spec, std::size_t max_targets = 256) {
  auto l = Lidar::create(spec, max_targets);
  if (!l) ADD_FAILURE() << l.error().message;
  return std::move(l).value();
}

struct Sweep {
  std::vector<PointXYZI> points;
  std::vector<std::int32_t> labels;
  std::vector<std::uint32_t> hits;
  SweepStats stats;
};

Sweep run(Lidar& lidar, const std::vector<LidarTarget>& targets, const LidarPose& pose, const Rng& noise = Rng(1),
          ColumnRange columns = {}) {
  Sweep s;
  s.points.resize(lidar.max_points());
  s.labels.resize(lidar.max_points());
  s.hits.resize(targets.size());
  auto r = lidar.sweep(targets, pose, noise, {s.points, s.labels, s.hits}, columns);
  if (!r) {
    ADD_FAILURE() << r.error().what();
    return s;
  }
  s.stats = *r;
  s.points.resize(s.stats.points);
  s.labels.resize(s.stats.points);
  return s;
}

// An upright box from its footprint centre, heading and size, standing on the ground.
LidarTarget box(std::int32_t id, double x, double y, double yaw, double length, double width, double height,
                Material m = Material::kVehicle) {
  return {{{x, y, yaw}, 0.0, length, width, height}, id, m};
}

double range_of(const PointXYZI& p) {
  const double x = p.x, y = p.y, z = p.z;
  return std::sqrt(x * x + y * y + z * z);
}
double horizontal_of(const PointXYZI& p) { return std::hypot(static_cast<double>(p.x), static_cast<double>(p.y)); }
double azimuth_of(const PointXYZI& p) { return std::atan2(static_cast<double>(p.y), static_cast<double>(p.x)); }
double elevation_of(const PointXYZI& p) { return std::atan2(static_cast<double>(p.z), horizontal_of(p)); }

// The beam whose elevation is nearest to the point's.
int beam_of(const Lidar& lidar, const PointXYZI& p) {
  const double e = elevation_of(p);
  int best = 0;
  for (int b = 1; b < lidar.spec().beams; ++b) {
    if (std::abs(lidar.elevation(b) - e) < std::abs(lidar.elevation(best) - e)) best = b;
  }
  return best;
}

std::size_t count_label(const Sweep& s, std::int32_t id) {
  return static_cast<std::size_t>(std::count(s.labels.begin(), s.labels.end(), id));
}

TEST(Lidar, BeamLayoutFollowsTheSpec) {
  const Lidar lidar = make_lidar(LidarSpec{});
  EXPECT_NEAR(lidar.elevation(0), 2.0 * kDeg, 1e-12);
  EXPECT_NEAR(lidar.elevation(63), -24.8 * kDeg, 1e-12);
  EXPECT_NEAR(lidar.elevation(1) - lidar.elevation(0), -26.8 / 63 * kDeg, 1e-12);
  EXPECT_NEAR(lidar.azimuth(256), std::numbers::pi / 2, 1e-12);
  EXPECT_EQ(lidar.max_points(), 64U * 1024U);
}

TEST(Lidar, WallBroadsideAtTenMetresGivesTheRightRangesAndElevations) {
  Lidar lidar = make_lidar(exact_spec());
  // Front face at x = 10, 40 m wide, 10 m tall.
  const std::vector<LidarTarget> targets = {box(7, 10.25, 0.0, 0.0, 0.5, 40.0, 10.0, Material::kWall)};
  const Sweep s = run(lidar, targets, {{0, 0, 0}, 1.8});
  const double h = 1.8;
  int seen_column0 = 0;
  for (std::size_t i = 0; i < s.points.size(); ++i) {
    const PointXYZI& p = s.points[i];
    if (std::abs(p.y) > 1e-4F || p.x <= 0.0F) continue;  // column 0 only
    const int b = beam_of(lidar, p);
    const double e = lidar.elevation(b);
    ++seen_column0;
    if (s.labels[i] == 7) {
      EXPECT_NEAR(p.x, 10.0, 1e-4);
      EXPECT_NEAR(p.z, 10.0 * std::tan(e), 1e-4);
      EXPECT_NEAR(range_of(p), 10.0 / std::cos(e), 1e-4);
      EXPECT_GE(10.0 * std::tan(e), -h);  // the beam reaches the wall above the ground
    } else {
      ASSERT_EQ(s.labels[i], kGroundId);
      EXPECT_LT(h / std::tan(-e), 10.0);  // the ground comes first for this beam
      EXPECT_NEAR(horizontal_of(p), h / std::tan(-e), 1e-4);
    }
  }
  // Every beam returns in column 0: from the wall up to -10.2 degrees, the ground below.
  EXPECT_EQ(seen_column0, 64);
  // By hand: tan(e) >= -0.18 for e >= -10.20 deg, i.e. beams 0..28 of 2 - 0.4254 k.
  std::size_t wall_in_column0 = 0;
  for (std::size_t i = 0; i < s.points.size(); ++i) {
    if (std::abs(s.points[i].y) <= 1e-4F && s.points[i].x > 0.0F && s.labels[i] == 7) ++wall_in_column0;
  }
  EXPECT_EQ(wall_in_column0, 29U);
}

TEST(Lidar, GroundRingsLieAtHeightOverTanOfTheDepression) {
  Lidar lidar = make_lidar(exact_spec());
  const double h = 1.8;
  const Sweep s = run(lidar, {}, {{3, -2, 0.7}, h});
  // The lowest beam (-24.8 deg) meets the ground at 1.8 / tan(24.8 deg) = 3.8956 m.
  std::size_t lowest = 0;
  for (const PointXYZI& p : s.points) {
    EXPECT_NEAR(p.z, -h, 1e-5);
    if (beam_of(lidar, p) == 63) {
      EXPECT_NEAR(horizontal_of(p), 3.8956, 1e-4);
      ++lowest;
    }
  }
  EXPECT_EQ(lowest, 1024U);
  // Beams at or above the horizon see nothing; below it, the ring is within 100 m from beam 8
  // on (beam 7 at -0.978 deg would meet the ground at 105 m).
  std::size_t expected = 0;
  for (int b = 0; b < 64; ++b) {
    const double e = lidar.elevation(b);
    if (e < 0.0 && h / std::sin(-e) <= 100.0) expected += 1024;
  }
  EXPECT_EQ(expected, 56U * 1024U);
  EXPECT_EQ(s.stats.points, expected);
  EXPECT_EQ(s.stats.ground, expected);
}

TEST(Lidar, RotatedBoxIsHitAtItsNearCorner) {
  Lidar lidar = make_lidar(exact_spec());
  // A square of side 2 sqrt(2) turned 45 degrees at x = 10: its corner points at the sensor, at 8 m.
  const std::vector<LidarTarget> targets = {box(1, 10.0, 0.0, std::numbers::pi / 4, 2.0 * std::sqrt(2.0),
                                                2.0 * std::sqrt(2.0), 2.5)};
  const Sweep s = run(lidar, targets, {{0, 0, 0}, 1.8});
  int column0 = 0;
  for (std::size_t i = 0; i < s.points.size(); ++i) {
    if (s.labels[i] != 1 || std::abs(s.points[i].y) > 1e-4F) continue;
    EXPECT_NEAR(horizontal_of(s.points[i]), 8.0, 1e-4);
    ++column0;
  }
  EXPECT_GT(column0, 10);
}

TEST(Lidar, TopFacesAreHitFromARoadsidePole) {
  Lidar lidar = make_lidar(exact_spec());
  const double h = 5.5;
  const std::vector<LidarTarget> targets = {box(3, 12.0, 0.0, 0.0, 4.5, 1.8, 1.5)};
  const Sweep s = run(lidar, targets, {{0, 0, 0}, h});
  int top = 0;
  for (std::size_t i = 0; i < s.points.size(); ++i) {
    if (s.labels[i] == 3 && std::abs(static_cast<double>(s.points[i].z) + h - 1.5) < 1e-4) ++top;
  }
  EXPECT_GT(top, 20);
}

TEST(Lidar, NearerBoxShadowsTheOneBehindIt) {
  Lidar lidar = make_lidar(exact_spec());
  // A 3 m tall panel (taller than the sensor) 10 m ahead, 4 m wide, and a wide wall behind it.
  const LidarTarget panel = box(1, 10.0, 0.0, 0.0, 0.2, 4.0, 3.0, Material::kWall);
  const LidarTarget wall = box(2, 20.0, 0.0, 0.0, 0.2, 16.0, 3.0, Material::kWall);
  const Sweep s = run(lidar, {panel, wall}, {{0, 0, 0}, 1.8});
  // The panel's shadow spans atan(2 / 9.9) = 11.42 degrees each side; nothing of the wall in it.
  const double shadow = std::atan(2.0 / 9.9);
  std::size_t wall_points = 0;
  for (std::size_t i = 0; i < s.points.size(); ++i) {
    if (s.labels[i] != 2) continue;
    ++wall_points;
    EXPECT_GE(std::abs(azimuth_of(s.points[i])), shadow - 1e-6);
  }
  EXPECT_GT(wall_points, 500U);
  EXPECT_GT(count_label(s, 1), 500U);
  // A small box fully inside the shadow gets nothing; alone, it is seen.
  const LidarTarget hidden = box(3, 20.0, 0.0, 0.0, 4.5, 1.8, 1.5);
  const Sweep behind = run(lidar, {panel, hidden}, {{0, 0, 0}, 1.8});
  EXPECT_EQ(behind.hits[1], 0U);
  EXPECT_EQ(count_label(behind, 3), 0U);
  const Sweep alone = run(lidar, {hidden}, {{0, 0, 0}, 1.8});
  EXPECT_GT(alone.hits[0], 50U);
}

TEST(Lidar, TallBoxBehindAShortOneIsHitAboveIt) {
  Lidar lidar = make_lidar(exact_spec());
  const double h = 1.8;
  // A 1 m wall 10 m ahead (faces at 9.9 and 10.1) and a 4 m wall at 20 m (near face 19.9).
  const LidarTarget low = box(1, 10.0, 0.0, 0.0, 0.2, 30.0, 1.0, Material::kWall);
  const LidarTarget tall = box(2, 20.0, 0.0, 0.0, 0.2, 30.0, 4.0, Material::kBuilding);
  const Sweep s = run(lidar, {low, tall}, {{0, 0, 0}, h});
  ASSERT_GT(s.hits[0], 100U);
  ASSERT_GT(s.hits[1], 100U);
  // A beam over the low wall's far top edge (10.1, z 1.0) comes down to z = 1.8 - 0.8 * 19.9 / 10.1
  // = 0.224 m at the tall wall (straight ahead; sideways both distances grow alike): nothing lower.
  const double lowest = h - 0.8 * 19.9 / 10.1;
  double min_z = 1e9, max_z = -1e9;
  for (std::size_t i = 0; i < s.points.size(); ++i) {
    if (s.labels[i] != 2) continue;
    const double z = static_cast<double>(s.points[i].z) + h;
    min_z = std::min(min_z, z);
    max_z = std::max(max_z, z);
  }
  EXPECT_GE(min_z, lowest - 1e-4);
  EXPECT_LT(min_z, 1.0);  // below the low wall's top: seen over it, not only above its height
  EXPECT_GT(max_z, 2.0);
  // Without the low wall the tall one is seen down to the ground line.
  const Sweep open = run(lidar, {tall}, {{0, 0, 0}, h});
  EXPECT_GT(open.hits[0], s.hits[1]);
}

// The obvious ray caster: every beam against every box as a 3-D slab test in the box frame,
// and the ground; the nearest surface wins. The Lidar must agree with it ray for ray.
struct Reference {
  double range = 0.0;
  std::int32_t label = kGroundId;
  bool found = false;
};
Reference reference_cast(const std::vector<LidarTarget>& targets, const LidarPose& pose, const LidarSpec& spec,
                         double elevation, double azimuth) {
  const double dx = std::cos(elevation) * std::cos(azimuth), dy = std::cos(elevation) * std::sin(azimuth);
  const double dz = std::sin(elevation);
  Reference best{spec.max_range, kGroundId, false};
  if (dz < 0.0 && pose.height / -dz < best.range) best = {pose.height / -dz, kGroundId, true};
  for (const LidarTarget& t : targets) {
    if (t.id == pose.body_id) continue;
    const Vec2 c = pose.pose.to_local(t.box.pose.position());
    const double yaw = t.box.pose.yaw - pose.pose.yaw;
    const Vec2 o = rotate({-c.x, -c.y}, -yaw), u = rotate({dx, dy}, -yaw);
    double lo = -1e300, hi = 1e300;
    const auto axis = [&](double origin, double dir, double a, double b) {
      if (std::abs(dir) < 1e-15) {
        if (origin < a || origin > b) hi = -1e300;
        return;
      }
      const double t1 = (a - origin) / dir, t2 = (b - origin) / dir;
      lo = std::max(lo, std::min(t1, t2));
      hi = std::min(hi, std::max(t1, t2));
    };
    axis(o.x, u.x, -0.5 * t.box.length, 0.5 * t.box.length);
    axis(o.y, u.y, -0.5 * t.box.width, 0.5 * t.box.width);
    axis(0.0, dz, t.box.z_base - pose.height, t.box.z_base + t.box.height - pose.height);
    if (lo > hi || hi < 0.0) continue;
    const double r = std::max(lo, 0.0);
    if (r < best.range) best = {r, t.id, true};
  }
  return best;
}

TEST(Lidar, AgreesWithABruteForceRayCaster) {
  LidarSpec spec = exact_spec();
  spec.azimuth_steps = 720;
  Lidar lidar = make_lidar(spec);
  Rng world(31);
  std::vector<LidarTarget> targets;
  // Rotated boxes of every size, some raised off the ground (a trailer, a sign), half of them
  // overlapping others (a pedestrian at a wall, a car in a hedge: the nearest surface along a
  // ray may then belong to a box entered later).
  while (targets.size() < 120) {
    const double r = world.uniform(2.0, 70.0), a = world.uniform(-std::numbers::pi, std::numbers::pi);
    LidarTarget t = box(static_cast<std::int32_t>(targets.size()) * 3 + 1, r * std::cos(a), r * std::sin(a),
                        world.uniform(-3.2, 3.2), world.uniform(0.3, 12.0), world.uniform(0.3, 6.0),
                        world.uniform(0.4, 15.0), static_cast<Material>(targets.size() % 7));
    if (world.bernoulli(0.2)) t.box.z_base = world.uniform(0.5, 3.0);
    const bool clear = std::none_of(targets.begin(), targets.end(),
                                    [&](const LidarTarget& o) { return footprints_overlap(o.box, t.box); });
    if ((clear || targets.size() % 2 == 1) && !t.box.contains({0.0, 0.0})) targets.push_back(t);
  }
  for (const double height : {1.8, 5.5}) {
    const LidarPose pose{{0.0, 0.0, 0.3}, height};
    const Sweep s = run(lidar, targets, pose);
    std::size_t k = 0, mismatches = 0;
    for (int c = 0; c < spec.azimuth_steps; ++c) {
      for (int b = 0; b < spec.beams; ++b) {
        const Reference ref = reference_cast(targets, pose, spec, lidar.elevation(b), lidar.azimuth(c));
        if (!ref.found || ref.range < spec.min_range) continue;
        ASSERT_LT(k, s.points.size());
        const PointXYZI& p = s.points[k];
        const bool same = s.labels[k] == ref.label && std::abs(range_of(p) - ref.range) < 1e-4 &&
                          std::abs(azimuth_of(p) - wrap_angle(lidar.azimuth(c))) < 1e-5 &&
                          std::abs(elevation_of(p) - lidar.elevation(b)) < 1e-5;
        if (!same && ++mismatches < 5) {
          ADD_FAILURE() << "column " << c << " beam " << b << ": label " << s.labels[k] << " range " << range_of(p)
                        << ", reference " << ref.label << " " << ref.range;
        }
        ++k;
      }
    }
    EXPECT_EQ(k, s.points.size());
    EXPECT_EQ(mismatches, 0U) << "sensor height " << height;
  }
}

TEST(Lidar, OverlappingBoxesGiveTheNearestSurface) {
  Lidar lidar = make_lidar(exact_spec());
  // A 1.5 m box from x = 5 to 15 and a 0.5 m box from 5.5 to 30 through it. Beams from
  // 1.8 m with slopes -0.0433 to -0.0545 (beams 11 and 12) enter the low box before they
  // reach the high box's top (at 0.3 / slope, 6.4 and 5.5 m), but meet the low box's own
  // top only at 1.3 / slope, beyond: the high box is the nearest surface.
  const LidarTarget upper = box(1, 10.0, 0.0, 0.0, 10.0, 3.0, 1.5);
  const LidarTarget lower = box(2, 17.75, 0.0, 0.0, 24.5, 2.0, 0.5);
  const Sweep s = run(lidar, {upper, lower}, {{0, 0, 0}, 1.8});
  ASSERT_GT(s.hits[0], 0U);
  // The low box is hidden everywhere: over the high box's far end (x 15, z 1.5) a sight line
  // meets z 0.5 only beyond x 65.
  EXPECT_EQ(s.hits[1], 0U);
  int checked = 0;
  for (std::size_t i = 0; i < s.points.size(); ++i) {
    const PointXYZI& p = s.points[i];
    const int b = beam_of(lidar, p);
    if (std::abs(p.y) > 1e-4F || p.x < 0.0F || (b != 11 && b != 12)) continue;
    EXPECT_EQ(s.labels[i], 1);
    EXPECT_NEAR(p.x, 0.3 / -std::tan(lidar.elevation(b)), 1e-4);
    ++checked;
  }
  EXPECT_EQ(checked, 2);
}

TEST(Lidar, CountsAddUpAndAgreeWithLabels) {
  Lidar lidar = make_lidar(LidarSpec{});
  Rng world(11);
  std::vector<LidarTarget> targets;
  for (int i = 0; i < 80; ++i) {
    const double r = world.uniform(3.0, 60.0), a = world.uniform(-std::numbers::pi, std::numbers::pi);
    targets.push_back(box(100 + i, r * std::cos(a), r * std::sin(a), world.uniform(-3.0, 3.0), world.uniform(0.5, 8.0),
                          world.uniform(0.5, 3.0), world.uniform(0.5, 6.0), static_cast<Material>(i % 7)));
  }
  const Sweep s = run(lidar, targets, {{0.5, -0.5, 0.3}, 1.8});
  std::size_t sum = 0;
  for (std::size_t i = 0; i < targets.size(); ++i) {
    EXPECT_EQ(s.hits[i], count_label(s, targets[i].id)) << "target " << i;
    sum += s.hits[i];
  }
  EXPECT_EQ(sum + s.stats.ground, s.stats.points);
  EXPECT_EQ(count_label(s, kGroundId), s.stats.ground);
  EXPECT_GT(sum, 1000U);
  for (const PointXYZI& p : s.points) {
    ASSERT_GE(p.intensity, 0.0F);
    ASSERT_LE(p.intensity, 1.0F);
  }
}

TEST(Lidar, RangeLimitAndMinimumRange) {
  Lidar lidar = make_lidar(exact_spec());
  // Broadside walls at 99 m (inside the range for beams near the horizon) and 120 m (outside).
  const LidarTarget near_wall = box(1, 99.1, 0.0, 0.0, 0.2, 20.0, 10.0, Material::kWall);
  const LidarTarget far_wall = box(2, 0.0, 120.0, 0.0, 20.0, 0.2, 10.0, Material::kWall);
  const Sweep s = run(lidar, {near_wall, far_wall}, {{0, 0, 0}, 1.8});
  EXPECT_GT(s.hits[0], 0U);
  EXPECT_EQ(s.hits[1], 0U);
  for (const PointXYZI& p : s.points) EXPECT_LE(range_of(p), 100.0 + 1e-4);
  // A pole 0.6 m from the sensor: its returns are discarded, and it still blocks the beams.
  const LidarTarget pole = box(3, 0.7, 0.0, 0.0, 0.2, 0.2, 3.0, Material::kPole);
  const LidarTarget behind = box(4, 5.0, 0.0, 0.0, 0.2, 0.5, 3.0, Material::kPole);
  const Sweep close = run(lidar, {pole, behind}, {{0, 0, 0}, 1.8});
  EXPECT_EQ(close.hits[0], 0U);
  EXPECT_GT(close.stats.too_close, 0U);
  EXPECT_EQ(close.hits[1], 0U);
  for (const PointXYZI& p : close.points) EXPECT_GE(range_of(p), 1.0);
  const Sweep uncovered = run(lidar, {behind}, {{0, 0, 0}, 1.8});
  EXPECT_GT(uncovered.hits[0], 0U);
}

TEST(Lidar, DropoutRateMatchesTheProbability) {
  LidarSpec spec = exact_spec();
  spec.dropout_probability = 0.2;
  Lidar lidar = make_lidar(spec);
  const Sweep s = run(lidar, {}, {{0, 0, 0}, 1.8}, Rng(5));
  const double returns = 56.0 * 1024.0;
  EXPECT_EQ(static_cast<double>(s.stats.points + s.stats.dropped), returns);
  // sd of the rate: sqrt(0.2 * 0.8 / 57344) = 0.0017; 5 sd.
  EXPECT_NEAR(static_cast<double>(s.stats.dropped) / returns, 0.2, 0.0085);
}

TEST(Lidar, RangeNoiseHasTheConfiguredSigma) {
  LidarSpec spec = exact_spec();
  spec.range_noise_sigma = 0.05;
  Lidar lidar = make_lidar(spec);
  // A wall all around at 10 m (a 20 m square room), seen by every beam above -10 degrees.
  const std::vector<LidarTarget> room = {box(1, 10.1, 0, 0, 0.2, 20.4, 10, Material::kWall),
                                         box(2, -10.1, 0, 0, 0.2, 20.4, 10, Material::kWall),
                                         box(3, 0, 10.1, 0, 20.4, 0.2, 10, Material::kWall),
                                         box(4, 0, -10.1, 0, 20.4, 0.2, 10, Material::kWall)};
  const Sweep s = run(lidar, room, {{0, 0, 0}, 1.8}, Rng(9));
  double sum = 0.0, sq = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < s.points.size(); ++i) {
    if (s.labels[i] < 1) continue;
    const PointXYZI& p = s.points[i];
    const double r = range_of(p);
    // The noise is along the beam, so the direction is exact: the true range is where that
    // direction meets the wall plane.
    const double ax = std::abs(static_cast<double>(p.x)), ay = std::abs(static_cast<double>(p.y));
    const double truth = 10.0 * r / std::max(ax, ay);
    const double err = r - truth;
    sum += err;
    sq += err * err;
    ++n;
  }
  ASSERT_GT(n, 20000U);
  const double mean = sum / static_cast<double>(n);
  const double sd = std::sqrt(sq / static_cast<double>(n) - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.002);  // 5 sd of the mean
  EXPECT_NEAR(sd, 0.05, 0.0015);  // 3 %
}

TEST(Lidar, IntensityFollowsReflectivityIncidenceAndRange) {
  Lidar lidar = make_lidar(exact_spec());
  const LidarSpec& spec = lidar.spec();
  // Ground only: intensity falls from ring to ring outwards (grazing incidence, longer range).
  const Sweep ground = run(lidar, {}, {{0, 0, 0}, 1.8});
  std::vector<double> by_beam(64, -1.0);
  for (const PointXYZI& p : ground.points) by_beam[static_cast<std::size_t>(beam_of(lidar, p))] = p.intensity;
  // Rings whose received power 0.42 sin(-e) / R^2 (R = 1.8 / sin(-e)) is under 3e-5 read 0:
  // R^3 > 0.42 * 1.8 / 3e-5, beyond 29.3 m. Nearer ones are brighter the nearer they are.
  int dark = 0;
  for (int b = 9; b < 64; ++b) {
    const double ground_range = 1.8 / std::sin(-lidar.elevation(b));
    if (ground_range > 29.4) {
      EXPECT_EQ(by_beam[static_cast<std::size_t>(b)], 0.0) << b;
      ++dark;
    } else if (ground_range < 29.2) {
      EXPECT_GT(by_beam[static_cast<std::size_t>(b)], by_beam[static_cast<std::size_t>(b - 1)]) << b;
    }
  }
  EXPECT_GT(dark, 3);
  // By hand for the lowest ring: range 1.8 / sin(24.8 deg) = 4.2906 m, cos(incidence) = sin(24.8 deg).
  const double e = 24.8 * kDeg;
  const double rr = (1.8 / std::sin(e)) / spec.intensity_half_range;
  const double expected = spec.ground_reflectivity * (0.7 + 0.3 * std::sin(e)) / (1.0 + rr * rr * rr * rr);
  EXPECT_NEAR(by_beam[63], expected, 1e-6);
  // Same place, brighter material: brighter points.
  const Sweep veg = run(lidar, {box(1, 10.1, 0, 0, 0.2, 4, 3, Material::kVegetation)}, {{0, 0, 0}, 1.8});
  const Sweep pole = run(lidar, {box(1, 10.1, 0, 0, 0.2, 4, 3, Material::kPole)}, {{0, 0, 0}, 1.8});
  ASSERT_EQ(veg.points.size(), pole.points.size());
  for (std::size_t i = 0; i < veg.points.size(); ++i) {
    if (veg.labels[i] == 1) {
      EXPECT_GT(veg.points[i].intensity, pole.points[i].intensity);
    }
  }
}

TEST(Lidar, IntensityIsRoundedToKittiSteps) {
  Lidar lidar = make_lidar(LidarSpec{});
  const Sweep s = run(lidar, {box(1, 10.1, 0, 0, 0.2, 4, 3)}, {{0, 0, 0}, 1.8});
  for (const PointXYZI& p : s.points) {
    const double steps = static_cast<double>(p.intensity) / 0.01;
    ASSERT_NEAR(steps, std::round(steps), 1e-3);
  }
}

TEST(Lidar, PointsAreInTheSensorFrame) {
  Lidar lidar = make_lidar(exact_spec());
  // The sensor faces north (+y of the world) from (100, 50); a box 10 m ahead and 5 m to its
  // left (west) lies at world (95, 60) and must appear at +x, +y.
  const LidarPose pose{{100.0, 50.0, std::numbers::pi / 2}, 1.8};
  const Sweep s = run(lidar, {box(1, 95.0, 60.0, 0.0, 1.0, 1.0, 2.0, Material::kPedestrian)}, pose);
  ASSERT_GT(s.hits[0], 10U);
  for (std::size_t i = 0; i < s.points.size(); ++i) {
    if (s.labels[i] != 1) continue;
    EXPECT_NEAR(s.points[i].x, 10.0, 0.75);
    EXPECT_NEAR(s.points[i].y, 5.0, 0.75);
    EXPECT_LE(s.points[i].z, 0.2F + 1e-5F);  // top at 2 m, the sensor at 1.8 m
  }
}

TEST(Lidar, TheCarryingBodyIsIgnored) {
  Lidar lidar = make_lidar(exact_spec());
  // The ego's own box around the sensor, its roof 0.3 m under it.
  const std::vector<LidarTarget> targets = {box(5, 0.0, 0.0, 0.0, 4.5, 1.8, 1.5),
                                            box(6, 15.0, 0.0, 0.0, 4.5, 1.8, 1.5)};
  const Sweep blind = run(lidar, targets, {{0, 0, 0}, 1.8});
  EXPECT_GT(blind.stats.too_close, 0U);  // the roof under the sensor
  EXPECT_LT(blind.stats.ground, 30000U);
  const Sweep ignoring = run(lidar, targets, {{0, 0, 0}, 1.8, 5});
  EXPECT_EQ(ignoring.hits[0], 0U);
  EXPECT_EQ(ignoring.stats.too_close, 0U);
  EXPECT_GT(ignoring.hits[1], 50U);
  EXPECT_GT(ignoring.stats.ground, 50000U);
}

std::vector<LidarTarget> busy_scene() {
  Rng world(21);
  std::vector<LidarTarget> targets;
  for (int i = 0; i < 60; ++i) {
    const double r = world.uniform(3.0, 50.0), a = world.uniform(-std::numbers::pi, std::numbers::pi);
    targets.push_back(box(i, r * std::cos(a), r * std::sin(a), world.uniform(-3.0, 3.0), 4.5, 1.8, 1.5));
  }
  return targets;
}

TEST(Lidar, SameStreamSameSweepAndPartsEqualTheWhole) {
  Lidar lidar = make_lidar(LidarSpec{});
  const std::vector<LidarTarget> targets = busy_scene();
  const LidarPose pose{{1.0, 2.0, 0.4}, 1.8};
  const Rng noise = Rng(77).stream("lidar/ego").stream(std::uint64_t{3});
  const Sweep a = run(lidar, targets, pose, noise);
  const Sweep b = run(lidar, targets, pose, noise);
  ASSERT_EQ(a.points.size(), b.points.size());
  EXPECT_EQ(0, std::memcmp(a.points.data(), b.points.data(), a.points.size() * sizeof(PointXYZI)));
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_EQ(a.hits, b.hits);
  // Another stream: other noise.
  const Sweep c = run(lidar, targets, pose, Rng(77).stream("lidar/ego").stream(std::uint64_t{4}));
  EXPECT_NE(0, std::memcmp(a.points.data(), c.points.data(), std::min(a.points.size(), c.points.size()) * sizeof(PointXYZI)));
  // Two halves of the revolution, concatenated, are the whole.
  const Sweep first = run(lidar, targets, pose, noise, {0, 300});
  const Sweep second = run(lidar, targets, pose, noise, {300, -1});
  std::vector<PointXYZI> joined = first.points;
  joined.insert(joined.end(), second.points.begin(), second.points.end());
  ASSERT_EQ(joined.size(), a.points.size());
  EXPECT_EQ(0, std::memcmp(joined.data(), a.points.data(), joined.size() * sizeof(PointXYZI)));
}

TEST(Lidar, ASweepAllocatesNothing) {
  ASSERT_TRUE(platform::counting_active());
  Lidar lidar = make_lidar(LidarSpec{});
  const std::vector<LidarTarget> targets = busy_scene();
  std::vector<PointXYZI> points(lidar.max_points());
  std::vector<std::int32_t> labels(lidar.max_points());
  std::vector<std::uint32_t> hits(targets.size());
  const Rng noise(3);
  const platform::AllocationScope scope;
  for (int frame = 0; frame < 3; ++frame) {
    auto r = lidar.sweep(targets, {{0.1 * frame, 0, 0}, 1.8}, noise.stream(static_cast<std::uint64_t>(frame)),
                         {points, labels, hits});
    ASSERT_TRUE(r);
  }
  EXPECT_EQ(scope.count(), 0U);
}

TEST(Lidar, BadInputIsRejected) {
  LidarSpec bad;
  bad.min_range = 200.0;
  EXPECT_FALSE(Lidar::create(bad, 4));
  Lidar lidar = make_lidar(LidarSpec{}, 2);
  std::vector<PointXYZI> points(lidar.max_points());
  const Rng noise(1);
  const std::vector<LidarTarget> three = {box(0, 5, 0, 0, 1, 1, 1), box(1, 6, 0, 0, 1, 1, 1), box(2, 7, 0, 0, 1, 1, 1)};
  auto r = lidar.sweep(three, {{0, 0, 0}, 1.8}, noise, {points, {}, {}});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code(), platform::Errc::kCapacityExceeded);
  const std::vector<LidarTarget> negative = {box(-3, 5, 0, 0, 1, 1, 1)};
  EXPECT_FALSE(lidar.sweep(negative, {{0, 0, 0}, 1.8}, noise, {points, {}, {}}));
  const std::vector<LidarTarget> flat = {box(0, 5, 0, 0, 1, 1, 0.0)};
  EXPECT_FALSE(lidar.sweep(flat, {{0, 0, 0}, 1.8}, noise, {points, {}, {}}));
  EXPECT_FALSE(lidar.sweep({}, {{0, 0, 0}, -1.0}, noise, {points, {}, {}}));
  EXPECT_FALSE(lidar.sweep({}, {{0, 0, 0}, 1.8}, noise, {points, {}, {}}, {10, 5}));
  std::vector<std::uint32_t> hits(5);
  EXPECT_FALSE(lidar.sweep(negative, {{0, 0, 0}, 1.8}, noise, {points, {}, hits}));
}

TEST(Lidar, TruncationIsCounted) {
  Lidar lidar = make_lidar(exact_spec());
  std::vector<PointXYZI> points(1000);
  auto r = lidar.sweep({}, {{0, 0, 0}, 1.8}, Rng(1), {points, {}, {}});
  ASSERT_TRUE(r);
  EXPECT_EQ(r->points, 1000U);
  EXPECT_EQ(r->truncated, 56U * 1024U - 1000U);
}

}  // namespace
}  // namespace s2d::sim
