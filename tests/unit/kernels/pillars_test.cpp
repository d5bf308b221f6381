#include "s2d/kernels/pillars.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "kernel_test_util.hpp"
#include "s2d/kernels/kernel_table.hpp"
#include "s2d/platform/alloc_counter.hpp"
#include "test_paths.hpp"

namespace s2d::kernels {
namespace {

using test::is_poison;
using test::poison_value;
using test::PoisonedMap;
using test::uniform;
using Point = std::array<float, 4>;

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kNan = std::numeric_limits<float>::quiet_NaN();

std::size_t idx(std::int64_t i) { return static_cast<std::size_t>(i); }
double dbl(float f) { return static_cast<double>(f); }

// The buffers of pillars.hpp in vectors, prepared as the runtime prepares its arena buffers.
struct Pillars {
  PillarGrid grid;
  std::vector<std::int32_t> cell_to_pillar, pillar_cell, pillar_count;
  std::vector<float> points;
  PillarBuffers buffers;

  explicit Pillars(const PillarGrid& g) : grid(g) {
    const PillarBufferSizes sizes = pillar_buffer_sizes(g);
    cell_to_pillar.resize(sizes.cell_to_pillar);
    pillar_cell.resize(sizes.pillar_slots);
    pillar_count.resize(sizes.pillar_slots);
    points.resize(sizes.points);
    buffers = {cell_to_pillar, pillar_cell, pillar_count, points};
    prepare_pillar_buffers(buffers);
  }
  Pillars(const Pillars&) = delete;  // the spans point into the vectors
  Pillars& operator=(const Pillars&) = delete;

  PillarStats group(const std::vector<Point>& pts) {
    return group_points(grid, {pts.front().data(), pts.size() * 4}, pts.size(), buffers);
  }
  [[nodiscard]] Point point(int pillar, int slot) const {
    const float* p = points.data() + (pillar * grid.max_points_per_pillar + slot) * 4;
    return {p[0], p[1], p[2], p[3]};
  }
  [[nodiscard]] bool cell_map_clean() const {
    return std::all_of(cell_to_pillar.begin(), cell_to_pillar.end(), [](std::int32_t v) { return v == -1; });
  }
};

// A 4 m x 2 m x 2 m grid of 0.5 m cells: 8 columns, 4 rows, centre_z = 0. Every value the
// hand-computed cases use is a short binary fraction, so the expectations are exact.
PillarGrid small_grid(int max_points = 4, int max_pillars = 16) {
  PillarGrid g;
  g.x_min = -2.0F;
  g.x_max = 2.0F;
  g.y_min = -1.0F;
  g.y_max = 1.0F;
  g.z_min = -1.0F;
  g.z_max = 1.0F;
  g.cell = 0.5F;
  g.max_points_per_pillar = max_points;
  g.max_pillars = max_pillars;
  return g;
}

float below(float v) { return std::nextafter(v, -kInf); }

void expect_stats(const PillarStats& s, std::uint32_t pillars, std::uint32_t kept, std::uint32_t outside,
                  std::uint32_t full, std::uint32_t no_pillar) {
  EXPECT_EQ(s.pillars, pillars);
  EXPECT_EQ(s.points_kept, kept);
  EXPECT_EQ(s.points_outside, outside);
  EXPECT_EQ(s.points_pillar_full, full);
  EXPECT_EQ(s.points_no_pillar, no_pillar);
}

TEST(PillarGrid, ColumnsAlongXRowsAlongY) {
  const PillarGrid paper;  // the defaults: the paper's 72 m x 24 m at 0.125 m
  EXPECT_EQ(paper.cols(), 576);
  EXPECT_EQ(paper.rows(), 192);
  EXPECT_TRUE(paper.valid());
  PillarGrid kitti{0.0F, 70.4F, -40.0F, 40.0F, -3.0F, 1.0F, 0.16F, 32, 16000};
  EXPECT_EQ(kitti.cols(), 440);
  EXPECT_EQ(kitti.rows(), 500);
  const PillarBufferSizes s = pillar_buffer_sizes(kitti);
  EXPECT_EQ(s.cell_to_pillar, 440u * 500u);
  EXPECT_EQ(s.pillar_slots, 16000u);
  EXPECT_EQ(s.points, 16000u * 32u * 4u);
}

TEST(PillarGrid, InvalidGridsAreNamed) {
  const PillarGrid good = small_grid();
  EXPECT_TRUE(good.valid());
  auto with = [&](auto change) {
    PillarGrid g = good;
    change(g);
    return g.valid();
  };
  EXPECT_FALSE(with([](PillarGrid& g) { g.x_max = g.x_min; }));
  EXPECT_FALSE(with([](PillarGrid& g) { g.z_max = -2.0F; }));
  EXPECT_FALSE(with([](PillarGrid& g) { g.y_min = kNan; }));
  EXPECT_FALSE(with([](PillarGrid& g) { g.cell = 0.0F; }));
  EXPECT_FALSE(with([](PillarGrid& g) { g.cell = 10.0F; }));  // rounds to zero columns
  EXPECT_FALSE(with([](PillarGrid& g) { g.max_points_per_pillar = 0; }));
  EXPECT_FALSE(with([](PillarGrid& g) { g.max_pillars = 0; }));
  EXPECT_FALSE(with([](PillarGrid& g) { g.cell = 1e-6F; }));  // 4e6 x 2e6 cells overflow int32
}

TEST(PillarGrouping, CellBoundariesBelongToTheUpperCell) {
  Pillars p(small_grid());
  const std::vector<Point> pts = {
      {-2.0F, -1.0F, 0.0F, 0.1F},         // the grid's corner: column 0, row 0
      {-1.5F, -1.0F, 0.0F, 0.2F},         // on the line x = -1.5: column 1
      {below(-1.5F), -0.5F, 0.0F, 0.3F},  // just below it: column 0; on y = -0.5: row 1
      {0.25F, 0.75F, -1.0F, 0.4F},        // column 4, row 3; z = z_min is inside
      {below(2.0F), below(1.0F), below(1.0F), 0.5F},  // the last cell, just inside every max edge
  };
  expect_stats(p.group(pts), 5, 5, 0, 0, 0);
  // cell = row * 8 + col, pillars in order of first appearance.
  EXPECT_EQ(p.pillar_cell[0], 0);
  EXPECT_EQ(p.pillar_cell[1], 1);
  EXPECT_EQ(p.pillar_cell[2], 8);
  EXPECT_EQ(p.pillar_cell[3], 3 * 8 + 4);
  EXPECT_EQ(p.pillar_cell[4], 3 * 8 + 7);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(p.pillar_count[idx(i)], 1);
    EXPECT_EQ(p.point(i, 0), pts[idx(i)]);
  }
  EXPECT_TRUE(p.cell_map_clean());
}

TEST(PillarGrouping, MaxEdgesAndOutsidePointsAreDropped) {
  Pillars p(small_grid());
  const std::vector<Point> pts = {
      {2.0F, 0.0F, 0.0F, 0.0F},            // x = x_max
      {0.0F, 1.0F, 0.0F, 0.0F},            // y = y_max
      {0.0F, 0.0F, 1.0F, 0.0F},            // z = z_max
      {below(-2.0F), 0.0F, 0.0F, 0.0F},    // just below x_min
      {0.0F, below(-1.0F), 0.0F, 0.0F},    // just below y_min
      {0.0F, 0.0F, below(-1.0F), 0.0F},    // just below z_min
      {100.0F, -100.0F, 0.0F, 0.0F},
      {0.1F, 0.1F, 0.1F, 0.5F},            // the one inside
  };
  expect_stats(p.group(pts), 1, 1, 7, 0, 0);
  EXPECT_EQ(p.pillar_cell[0], 2 * 8 + 4);
  EXPECT_TRUE(p.cell_map_clean());
}

TEST(PillarGrouping, NonFinitePointsCountAsOutside) {
  Pillars p(small_grid());
  const std::vector<Point> pts = {
      {kNan, 0.0F, 0.0F, 0.0F}, {0.0F, kNan, 0.0F, 0.0F},  {0.0F, 0.0F, kNan, 0.0F}, {0.0F, 0.0F, 0.0F, kNan},
      {kInf, 0.0F, 0.0F, 0.0F}, {0.0F, -kInf, 0.0F, 0.0F}, {0.0F, 0.0F, kInf, 0.0F}, {0.0F, 0.0F, 0.0F, kInf},
      {0.0F, 0.0F, 0.0F, 1.0F},
  };
  expect_stats(p.group(pts), 1, 1, 8, 0, 0);
  EXPECT_EQ(p.point(0, 0), pts.back());
}

TEST(PillarGrouping, AFullPillarKeepsItsFirstPoints) {
  Pillars p(small_grid(3));
  std::vector<Point> pts;
  for (int i = 0; i < 5; ++i) {
    pts.push_back({0.1F, 0.1F, 0.0F, static_cast<float>(i)});    // cell 20, points 0..4
    pts.push_back({-1.9F, 0.6F, 0.0F, static_cast<float>(10 + i)});  // cell 24, points 10..14
  }
  expect_stats(p.group(pts), 2, 6, 0, 4, 0);
  EXPECT_EQ(p.pillar_cell[0], 20);
  EXPECT_EQ(p.pillar_cell[1], 24);
  EXPECT_EQ(p.pillar_count[0], 3);
  EXPECT_EQ(p.pillar_count[1], 3);
  for (int slot = 0; slot < 3; ++slot) {
    EXPECT_EQ(p.point(0, slot)[3], static_cast<float>(slot));
    EXPECT_EQ(p.point(1, slot)[3], static_cast<float>(10 + slot));
  }
}

TEST(PillarGrouping, PointsBeyondMaxPillarsAreCountedAndTheRestKept) {
  Pillars p(small_grid(4, 2));
  const std::vector<Point> pts = {
      {-1.9F, -0.9F, 0.0F, 0.0F},  // A: cell 0, pillar 0
      {1.9F, 0.9F, 0.0F, 1.0F},    // B: cell 31, pillar 1
      {0.1F, 0.1F, 0.0F, 2.0F},    // C: a third pillar does not fit
      {-1.8F, -0.8F, 0.0F, 3.0F},  // A again: kept
      {0.2F, 0.2F, 0.0F, 4.0F},    // C again: still no pillar
      {1.8F, 0.8F, 0.0F, 5.0F},    // B again: kept
  };
  expect_stats(p.group(pts), 2, 4, 0, 0, 2);
  EXPECT_EQ(p.pillar_cell[0], 0);
  EXPECT_EQ(p.pillar_cell[1], 31);
  EXPECT_EQ(p.point(0, 1)[3], 3.0F);
  EXPECT_EQ(p.point(1, 1)[3], 5.0F);
  EXPECT_TRUE(p.cell_map_clean());
}

TEST(PillarGrouping, EachFrameStartsFromAnEmptyGrid) {
  Pillars p(small_grid());
  expect_stats(p.group({{0.1F, 0.1F, 0.0F, 0.0F}, {1.1F, 0.1F, 0.0F, 0.0F}}), 2, 2, 0, 0, 0);
  expect_stats(p.group({{1.1F, 0.2F, 0.0F, 7.0F}}), 1, 1, 0, 0, 0);
  EXPECT_EQ(p.pillar_cell[0], 2 * 8 + 6);
  EXPECT_EQ(p.pillar_count[0], 1);
  EXPECT_EQ(p.point(0, 0)[3], 7.0F);
  EXPECT_TRUE(p.cell_map_clean());
}

// A mixed scene: uniform points over a box a little larger than the grid (some outside),
// dense clusters that overflow their pillars, a few non-finite points.
std::vector<Point> scene(const PillarGrid& g, std::size_t count, std::uint32_t seed) {
  std::mt19937 rng(seed);
  const float margin = 2.0F * g.cell;
  std::uniform_real_distribution<float> ux(g.x_min - margin, g.x_max + margin), uy(g.y_min - margin, g.y_max + margin),
      uz(g.z_min - 0.2F, g.z_max + 0.2F), ui(0.0F, 1.0F), jitter(-0.3F * g.cell, 0.3F * g.cell);
  std::vector<Point> pts;
  while (pts.size() < count) {
    const Point p{ux(rng), uy(rng), uz(rng), ui(rng)};
    pts.push_back(p);
    if (pts.size() % 50 == 0) {  // a cluster around the last point
      for (int k = 0; k < 40 && pts.size() < count; ++k) pts.push_back({p[0] + jitter(rng), p[1] + jitter(rng), p[2], ui(rng)});
    }
    if (pts.size() % 997 == 0) pts.push_back({kNan, p[1], p[2], p[3]});
  }
  pts.resize(count);
  return pts;
}

// An independent grouping: a map from cell to points, double-precision cell indices.
TEST(PillarGrouping, AgreesWithAMapBasedGrouping) {
  PillarGrid g = small_grid(6, 40);
  g.cell = 0.25F;
  Pillars p(g);
  const auto pts = scene(g, 3000, 5);
  const PillarStats s = p.group(pts);

  std::map<int, std::vector<Point>> cells;
  std::vector<int> order;
  PillarStats expected;
  for (const Point& q : pts) {
    const bool finite = std::isfinite(q[0]) && std::isfinite(q[1]) && std::isfinite(q[2]) && std::isfinite(q[3]);
    if (!finite || q[0] < g.x_min || q[0] >= g.x_max || q[1] < g.y_min || q[1] >= g.y_max || q[2] < g.z_min ||
        q[2] >= g.z_max) {
      ++expected.points_outside;
      continue;
    }
    const int col = static_cast<int>(std::floor((dbl(q[0]) - dbl(g.x_min)) / dbl(g.cell)));
    const int row = static_cast<int>(std::floor((dbl(q[1]) - dbl(g.y_min)) / dbl(g.cell)));
    const int cell = row * g.cols() + col;
    if (cells.count(cell) == 0) {
      if (static_cast<int>(order.size()) == g.max_pillars) {
        ++expected.points_no_pillar;
        continue;
      }
      order.push_back(cell);
    }
    auto& list = cells[cell];
    if (static_cast<int>(list.size()) == g.max_points_per_pillar) {
      ++expected.points_pillar_full;
      continue;
    }
    list.push_back(q);
    ++expected.points_kept;
  }
  expect_stats(s, static_cast<std::uint32_t>(order.size()), expected.points_kept, expected.points_outside,
               expected.points_pillar_full, expected.points_no_pillar);
  EXPECT_GT(s.points_pillar_full, 0u);
  EXPECT_GT(s.points_no_pillar, 0u);
  EXPECT_EQ(s.points_kept + s.points_outside + s.points_pillar_full + s.points_no_pillar, pts.size());
  for (std::size_t i = 0; i < order.size(); ++i) {
    ASSERT_EQ(p.pillar_cell[i], order[i]);
    const auto& list = cells[order[i]];
    ASSERT_EQ(p.pillar_count[i], static_cast<int>(list.size()));
    for (std::size_t k = 0; k < list.size(); ++k) EXPECT_EQ(p.point(static_cast<int>(i), static_cast<int>(k)), list[k]);
  }
  EXPECT_TRUE(p.cell_map_clean());
}

void run_net(const KernelTable& k, const Pillars& p, const std::vector<float>& weight, const std::vector<float>& bias,
             int channels, int begin, int end, std::span<float> features) {
  PillarNetArgs args;
  args.grid = &p.grid;
  args.buffers = &p.buffers;
  args.weight = weight;
  args.bias = bias;
  args.channels = channels;
  args.pillar_begin = begin;
  args.pillar_end = end;
  args.features = features;
  k.pillar_net(args);
}

std::vector<const KernelTable*> all_tables() {
  std::vector<const KernelTable*> out;
  for (Variant v : supported_variants()) out.push_back(&kernel_table(v));
  return out;
}

// Weights +-1 per feature (channel 2j reads feature j, channel 2j+1 its negation) and bias
// 256, so channel 2j shows 256 + max over slots of feature j and channel 2j+1 shows 256 -
// its minimum: the decoration becomes visible through the net, exactly (short binary
// fractions near 256 are exact in float).
TEST(PillarDecoration, TenFeaturesAsDocumented) {
  Pillars p(small_grid(2));
  const std::vector<Point> pts = {
      {0.25F, 0.125F, -0.5F, 0.5F},    // pillar A: cell (row 2, col 4), centre (0.25, 0.25, 0)
      {-1.75F, -0.875F, 0.5F, 0.25F},  // pillar B: cell (0, 0), centre (-1.75, -0.75, 0)
      {0.375F, 0.25F, 0.25F, 0.75F},   // A's second point: A is full, B has an empty slot
  };
  expect_stats(p.group(pts), 2, 3, 0, 0, 0);
  // Worked by hand. A: mean (0.3125, 0.1875, -0.125). B: its one point is its mean.
  //                       x       y       z     i     x-mx     y-my     z-mz    x-cx    y-cy    z-cz
  const float a1[10] = {0.25F,  0.125F, -0.5F, 0.5F,  -0.0625F, -0.0625F, -0.375F, 0.0F,   -0.125F, -0.5F};
  const float a2[10] = {0.375F, 0.25F,  0.25F, 0.75F, 0.0625F,  0.0625F,  0.375F,  0.125F, 0.0F,    0.25F};
  const float b1[10] = {-1.75F, -0.875F, 0.5F, 0.25F, 0.0F,     0.0F,     0.0F,    0.0F,   -0.125F, 0.5F};
  const float zero[10] = {};

  const int channels = 2 * kPillarFeatures;
  std::vector<float> weight(static_cast<std::size_t>(channels * kPillarFeatures), 0.0F);
  for (int j = 0; j < kPillarFeatures; ++j) {
    weight[idx((2 * j) * kPillarFeatures + j)] = 1.0F;
    weight[idx((2 * j + 1) * kPillarFeatures + j)] = -1.0F;
  }
  const std::vector<float> bias(static_cast<std::size_t>(channels), 256.0F);
  for (const KernelTable* k : all_tables()) {
    std::vector<float> out(static_cast<std::size_t>(2 * channels), poison_value());
    run_net(*k, p, weight, bias, channels, 0, 2, out);
    for (int j = 0; j < kPillarFeatures; ++j) {
      const auto uj = idx(j);
      EXPECT_EQ(out[idx(2 * j)], 256.0F + std::max(a1[uj], a2[uj])) << variant_name(k->variant) << " A feature " << j;
      EXPECT_EQ(out[idx(2 * j + 1)], 256.0F - std::min(a1[uj], a2[uj])) << variant_name(k->variant) << " A feature " << j;
      EXPECT_EQ(out[idx(channels + 2 * j)], 256.0F + std::max(b1[uj], zero[uj])) << variant_name(k->variant) << " B " << j;
      EXPECT_EQ(out[idx(channels + 2 * j + 1)], 256.0F - std::min(b1[uj], zero[uj])) << variant_name(k->variant) << " B " << j;
    }
  }
}

TEST(PillarDecoration, EmptySlotsGiveReluOfTheBias) {
  Pillars p(small_grid(4));
  expect_stats(p.group({{0.1F, 0.1F, 0.1F, 0.1F}}), 1, 1, 0, 0, 0);
  const std::vector<float> weight(4 * kPillarFeatures, 0.0F);  // every point gives exactly b
  const std::vector<float> bias = {-1.5F, 0.0F, 2.5F, 0.75F};
  for (const KernelTable* k : all_tables()) {
    std::vector<float> out(4, poison_value());
    run_net(*k, p, weight, bias, 4, 0, 1, out);
    EXPECT_EQ(out, (std::vector<float>{0.0F, 0.0F, 2.5F, 0.75F})) << variant_name(k->variant);
  }
}

struct Layer {
  std::vector<float> weight, gamma, beta, mean, var;  // Linear(10, C, bias=False), BatchNorm1d
  std::vector<float> folded_weight, folded_bias;
};

Layer random_layer(int channels, std::uint32_t seed) {
  const auto c = static_cast<std::size_t>(channels);
  Layer l{uniform(c * kPillarFeatures, seed, -0.3F, 0.3F), uniform(c, seed + 1, 0.5F, 1.5F), uniform(c, seed + 2, -0.5F, 0.5F),
          uniform(c, seed + 3, -1.0F, 1.0F), uniform(c, seed + 4, 0.2F, 2.0F), {}, {}};
  // What the weights loader does: scale = gamma / sqrt(var + eps), b = beta - mean * scale.
  for (std::size_t o = 0; o < c; ++o) {
    const float scale = l.gamma[o] / std::sqrt(l.var[o] + 1e-3F);
    for (std::size_t j = 0; j < kPillarFeatures; ++j) l.folded_weight.push_back(l.weight[o * kPillarFeatures + j] * scale);
    l.folded_bias.push_back(l.beta[o] - l.mean[o] * scale);
  }
  return l;
}

// PyTorch's PillarVFE + PFNLayer, in double: decorate into a zero-padded [P][max][10] tensor,
// mask the empty slots to zero, Linear, BatchNorm1d (eval, eps 1e-3), ReLU, max over slots.
std::vector<double> textbook_pfn(const Pillars& p, int pillars, const Layer& l, int channels) {
  const PillarGrid& g = p.grid;
  const int max = g.max_points_per_pillar;
  std::vector<double> out;
  for (int q = 0; q < pillars; ++q) {
    const int n = p.pillar_count[idx(q)];
    const int cell = p.pillar_cell[idx(q)];
    const double centre[3] = {dbl(g.x_min) + (cell % g.cols() + 0.5) * dbl(g.cell), dbl(g.y_min) + (cell / g.cols() + 0.5) * dbl(g.cell),
                              (dbl(g.z_min) + dbl(g.z_max)) / 2.0};
    double mean[3] = {0, 0, 0};
    for (int k = 0; k < n; ++k)
      for (int a = 0; a < 3; ++a) mean[a] += dbl(p.point(q, k)[idx(a)]) / n;
    std::vector<std::array<double, kPillarFeatures>> f(static_cast<std::size_t>(max));
    for (int k = 0; k < max; ++k) {
      const Point pt = p.point(q, std::min(k, n - 1));  // padding reads some point; the mask zeroes it
      const double mask = k < n ? 1.0 : 0.0;
      for (int a = 0; a < 3; ++a) {
        f[idx(k)][idx(a)] = mask * dbl(pt[idx(a)]);
        f[idx(k)][idx(4 + a)] = mask * (dbl(pt[idx(a)]) - mean[a]);
        f[idx(k)][idx(7 + a)] = mask * (dbl(pt[idx(a)]) - centre[a]);
      }
      f[idx(k)][3] = mask * dbl(pt[3]);
    }
    for (int c = 0; c < channels; ++c) {
      const auto uc = idx(c);
      double best = -1e300;
      for (int k = 0; k < max; ++k) {
        double y = 0.0;
        for (int j = 0; j < kPillarFeatures; ++j) y += static_cast<double>(l.weight[uc * kPillarFeatures + idx(j)]) * f[idx(k)][idx(j)];
        y = (y - dbl(l.mean[uc])) / std::sqrt(dbl(l.var[uc]) + 1e-3) * dbl(l.gamma[uc]) + dbl(l.beta[uc]);
        best = std::max(best, std::max(y, 0.0));
      }
      out.push_back(best);
    }
  }
  return out;
}

PillarGrid test_grid(int max_points) {
  return {-6.0F, 6.0F, -4.0F, 4.0F, -3.0F, 1.0F, 0.25F, max_points, 2000};
}

// Coordinates up to ~7 m, weights up to 0.3 scaled by <= 3.4: the products are below ~10,
// so float rounding of the 10-term sums stays below ~1e-5; 5e-5 absolute leaves room.
TEST(PillarNetReference, MatchesTheTextbookPfnWithBatchNorm) {
  for (int max_points : {1, 8, 32}) {
    Pillars p(test_grid(max_points));
    const PillarStats s = p.group(scene(p.grid, 6000, 9));
    ASSERT_GT(s.pillars, 100u);
    for (int channels : {64, 24, 5}) {
      const Layer l = random_layer(channels, 40);
      const auto expected = textbook_pfn(p, static_cast<int>(s.pillars), l, channels);
      std::vector<float> out(expected.size() + 64, poison_value());
      run_net(kernel_table(Variant::kScalar), p, l.folded_weight, l.folded_bias, channels, 0, static_cast<int>(s.pillars),
              out);
      double worst = 0.0;
      for (std::size_t i = 0; i < expected.size(); ++i) worst = std::max(worst, std::abs(dbl(out[i]) - expected[i]));
      EXPECT_LT(worst, 5e-5) << "max_points " << max_points << " channels " << channels;
      EXPECT_TRUE(std::all_of(out.begin() + static_cast<std::ptrdiff_t>(expected.size()), out.end(), is_poison));
    }
  }
}

class PillarNetSimd : public ::testing::TestWithParam<Variant> {};

// Compares features of pillars [0, n): the worst |a - b| / (atol + rtol |b|).
double worst_ratio(std::span<const float> a, std::span<const float> b, double atol, double rtol) {
  double worst = 0.0;
  for (std::size_t i = 0; i < b.size(); ++i) {
    const double r = std::abs(dbl(a[i]) - dbl(b[i])) / (atol + rtol * std::abs(dbl(b[i])));
    worst = std::isnan(r) ? 1e30 : std::max(worst, r);
  }
  return worst;
}

TEST_P(PillarNetSimd, MatchesTheScalarReference) {
  const KernelTable& simd = kernel_table(GetParam());
  const KernelTable& scalar = kernel_table(Variant::kScalar);
  for (int max_points : {1, 3, 32}) {
    Pillars p(test_grid(max_points));
    const PillarStats s = p.group(scene(p.grid, 8000, 17));
    const int n = static_cast<int>(s.pillars);
    const auto counts = std::span(p.pillar_count).first(s.pillars);
    ASSERT_NE(std::find(counts.begin(), counts.end(), 1), counts.end()) << "a pillar with one point";
    ASSERT_NE(std::find(counts.begin(), counts.end(), max_points), counts.end()) << "a full pillar";
    for (int channels : {64, 24, 40, 16, 8, 1, 3, 65, 256}) {
      const Layer l = random_layer(channels, static_cast<std::uint32_t>(channels));
      const std::size_t size = static_cast<std::size_t>(n) * static_cast<std::size_t>(channels);
      std::vector<float> expected(size + 64, poison_value()), actual(size + 64, poison_value());
      run_net(scalar, p, l.folded_weight, l.folded_bias, channels, 0, n, expected);
      run_net(simd, p, l.folded_weight, l.folded_bias, channels, 0, n, actual);
      // The folded form rounds differently (see pillars_simd.cpp); same tolerance as above.
      EXPECT_LE(worst_ratio(std::span(actual).first(size), std::span(expected).first(size), 5e-5, 1e-5), 1.0)
          << "max_points " << max_points << " channels " << channels;
      EXPECT_EQ(std::count_if(actual.begin(), actual.begin() + static_cast<std::ptrdiff_t>(size), is_poison), 0);
      EXPECT_TRUE(std::all_of(actual.begin() + static_cast<std::ptrdiff_t>(size), actual.end(), is_poison));
    }
  }
}

TEST_P(PillarNetSimd, PillarRangesWriteOnlyTheirRowsAndCompose) {
  const KernelTable& simd = kernel_table(GetParam());
  Pillars p(test_grid(32));
  const int n = static_cast<int>(p.group(scene(p.grid, 4000, 3)).pillars);
  for (int channels : {64, 40}) {
    const Layer l = random_layer(channels, 7);
    const auto c = static_cast<std::size_t>(channels);
    std::vector<float> whole(static_cast<std::size_t>(n) * c, poison_value());
    run_net(simd, p, l.folded_weight, l.folded_bias, channels, 0, n, whole);
    std::vector<float> parts(whole.size(), poison_value());
    const int cut1 = n / 3, cut2 = n / 3 + 1;
    run_net(simd, p, l.folded_weight, l.folded_bias, channels, cut1, cut2, parts);
    for (std::size_t i = 0; i < parts.size(); ++i) {
      const bool mine = i >= idx(cut1) * c && i < idx(cut2) * c;
      ASSERT_EQ(is_poison(parts[i]), !mine) << i;
    }
    run_net(simd, p, l.folded_weight, l.folded_bias, channels, 0, cut1, parts);
    run_net(simd, p, l.folded_weight, l.folded_bias, channels, cut2, n, parts);
    EXPECT_EQ(std::memcmp(parts.data(), whole.data(), whole.size() * sizeof(float)), 0);
  }
}

INSTANTIATE_TEST_SUITE_P(Variants, PillarNetSimd, ::testing::ValuesIn(test::simd_variants()), test::variant_param_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(PillarNetSimd);

TEST(PillarKernelTables, EveryVariantHasThePillarNet) {
  for (const KernelTable* k : all_tables()) EXPECT_NE(k->pillar_net, nullptr) << variant_name(k->variant);
}

// Features recognisable per pillar and channel: 1000 pillar + channel + 1 (never zero).
std::vector<float> marked_features(int pillars, int channels) {
  std::vector<float> f;
  for (int q = 0; q < pillars; ++q)
    for (int c = 0; c < channels; ++c) f.push_back(static_cast<float>(1000 * q + c + 1));
  return f;
}

TEST(PillarScatter, WritesEachPillarIntoItsCell) {
  Pillars p(small_grid());
  const std::vector<Point> pts = {{0.1F, 0.1F, 0.0F, 0.0F}, {-1.9F, -0.9F, 0.0F, 0.0F}, {1.9F, 0.6F, 0.0F, 0.0F}};
  ASSERT_EQ(p.group(pts).pillars, 3u);
  const int channels = 5;
  PoisonedMap canvas(p.grid.rows(), p.grid.cols(), channels);
  canvas.fill(std::vector<float>(idx(p.grid.rows() * p.grid.cols() * channels), 0.0F));
  std::vector<std::int32_t> written(idx(p.grid.max_pillars), -7);
  ScatterState state{written, 0};
  const auto f = marked_features(3, channels);
  scatter_pillars(p.buffers, f, 3, canvas.view(), state);
  EXPECT_EQ(state.written_count, 3);
  const std::array<std::pair<int, int>, 3> cells = {{{2, 4}, {0, 0}, {3, 7}}};  // (row, col) by hand
  const ConstHwc v = canvas.cview();
  for (int row = 0; row < p.grid.rows(); ++row)
    for (int col = 0; col < p.grid.cols(); ++col)
      for (int c = 0; c < channels; ++c) {
        float want = 0.0F;
        for (int q = 0; q < 3; ++q)
          if (cells[idx(q)] == std::pair{row, col}) want = f[idx(q * channels + c)];
        EXPECT_EQ(v(row, col, c), want) << row << "," << col << "," << c;
      }
  EXPECT_EQ(canvas.poison_damage(), 0u);
}

TEST(PillarScatter, ClearsOnlyTheCellsThePreviousCallWrote) {
  Pillars p(small_grid());
  const int channels = 3;
  PoisonedMap canvas(p.grid.rows(), p.grid.cols(), channels);
  canvas.fill(std::vector<float>(idx(p.grid.rows() * p.grid.cols() * channels), 0.0F));
  std::vector<std::int32_t> written(idx(p.grid.max_pillars));
  ScatterState state{written, 0};

  // Frame 1: cells (0,0), (1,1), (2,2). Frame 2: cells (1,1), (3,3).
  ASSERT_EQ(p.group({{-1.9F, -0.9F, 0.0F, 0.0F}, {-1.4F, -0.4F, 0.0F, 0.0F}, {-0.9F, 0.1F, 0.0F, 0.0F}}).pillars, 3u);
  scatter_pillars(p.buffers, marked_features(3, channels), 3, canvas.view(), state);
  // A canary in a cell neither frame writes: a scatter that cleared more than the previous
  // cells (say the whole canvas) would zero it.
  Hwc v = canvas.view();
  for (int c = 0; c < channels; ++c) v(3, 0, c) = 7.0F;

  ASSERT_EQ(p.group({{-1.4F, -0.4F, 0.0F, 0.0F}, {-0.4F, 0.6F, 0.0F, 0.0F}}).pillars, 2u);
  const auto f2 = marked_features(2, channels);
  scatter_pillars(p.buffers, f2, 2, canvas.view(), state);
  EXPECT_EQ(state.written_count, 2);
  for (int row = 0; row < p.grid.rows(); ++row)
    for (int col = 0; col < p.grid.cols(); ++col)
      for (int c = 0; c < channels; ++c) {
        float want = 0.0F;
        if (row == 1 && col == 1) want = f2[idx(c)];
        if (row == 3 && col == 3) want = f2[idx(channels + c)];
        if (row == 3 && col == 0) want = 7.0F;
        EXPECT_EQ(v(row, col, c), want) << row << "," << col << "," << c;
      }
  EXPECT_EQ(canvas.poison_damage(), 0u);

  // An empty frame clears the last one and writes nothing.
  scatter_pillars(p.buffers, {}, 0, canvas.view(), state);
  EXPECT_EQ(v(1, 1, 0), 0.0F);
  EXPECT_EQ(v(3, 3, 2), 0.0F);
  EXPECT_EQ(v(3, 0, 1), 7.0F);
}

// The whole encoder on one frame, through the given table.
struct Encoder {
  Pillars pillars;
  Layer layer;
  int channels;
  std::vector<float> features;
  std::vector<float> canvas;
  std::vector<std::int32_t> written;
  ScatterState state;

  Encoder(const PillarGrid& g, int c)
      : pillars(g), layer(random_layer(c, 77)), channels(c),
        features(static_cast<std::size_t>(g.max_pillars) * static_cast<std::size_t>(c)),
        canvas(static_cast<std::size_t>(g.rows()) * static_cast<std::size_t>(g.cols()) * static_cast<std::size_t>(c)),
        written(static_cast<std::size_t>(g.max_pillars)), state{written, 0} {}
  Encoder(const Encoder&) = delete;
  Encoder& operator=(const Encoder&) = delete;

  [[nodiscard]] Hwc canvas_view() { return channels_last(canvas.data(), pillars.grid.rows(), pillars.grid.cols(), channels); }

  PillarStats encode(const KernelTable& k, std::span<const float> xyzi) noexcept {
    const PillarStats s = group_points(pillars.grid, xyzi, xyzi.size() / 4, pillars.buffers);
    PillarNetArgs args;
    args.grid = &pillars.grid;
    args.buffers = &pillars.buffers;
    args.weight = layer.folded_weight;
    args.bias = layer.folded_bias;
    args.channels = channels;
    args.pillar_end = static_cast<int>(s.pillars);
    args.features = features;
    k.pillar_net(args);
    scatter_pillars(pillars.buffers, features, static_cast<int>(s.pillars), canvas_view(), state);
    return s;
  }
};

TEST(PillarEncoder, MakesNoHeapAllocations) {
  ASSERT_TRUE(platform::counting_active()) << "the allocation hooks are not linked: the count below would be vacuous";
  for (const KernelTable* k : all_tables()) {
    Encoder e(test_grid(32), 64);
    std::vector<float> xyzi;
    for (const Point& q : scene(e.pillars.grid, 20000, 1)) xyzi.insert(xyzi.end(), q.begin(), q.end());
    (void)e.encode(*k, xyzi);  // warm-up, as the cycle's first frames
    const platform::AllocationScope scope;
    PillarStats s;
    for (int frame = 0; frame < 3; ++frame) s = e.encode(*k, xyzi);
    EXPECT_EQ(scope.count(), 0u) << variant_name(k->variant);
    EXPECT_GT(s.pillars, 0u);
  }
}

std::vector<float> read_scan(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::vector<float> xyzi(static_cast<std::size_t>(std::filesystem::file_size(file)) / sizeof(float));
  in.read(reinterpret_cast<char*>(xyzi.data()), static_cast<std::streamsize>(xyzi.size() * sizeof(float)));
  EXPECT_TRUE(in.good()) << file;
  return xyzi;
}

// The two real HDL-64E scans beside the project (../shared/data/real_lidar/README.md) through
// grouping, the pillar net of every variant and the scatter, in KITTI's PointPillars grid.
TEST(PillarsSharedData, RealKittiScansEncode) {
  const auto dir = s2d::test::shared_data_dir() / "real_lidar";
  if (!std::filesystem::exists(dir / "kitti_000000.bin")) GTEST_SKIP() << "shared data not found at " << dir;
  const PillarGrid kitti{0.0F, 70.4F, -40.0F, 40.0F, -3.0F, 1.0F, 0.16F, 32, 16000};
  ASSERT_TRUE(kitti.valid());
  const int channels = 64;
  const auto uc = static_cast<std::size_t>(channels);
  // One encoder and canvas for every variant and both scans in turn, so each encode also
  // clears what a different frame left on the canvas.
  Encoder e(kitti, channels);
  const auto tables = all_tables();  // the scalar reference last
  for (const char* name : {"kitti_000000.bin", "kitti_000008.bin"}) {
    const auto xyzi = read_scan(dir / name);
    ASSERT_EQ(xyzi.size() % 4, 0u);
    const std::size_t n = xyzi.size() / 4;
    std::vector<std::vector<float>> features_of;
    for (const KernelTable* k : tables) {
      const PillarStats s = e.encode(*k, xyzi);
      SCOPED_TRACE(std::string(name) + " " + variant_name(k->variant));
      EXPECT_EQ(s.points_kept + s.points_outside + s.points_pillar_full + s.points_no_pillar, n);
      EXPECT_GT(s.pillars, 2000u);  // real scans: thousands of occupied cells (3385 and 3945)
      EXPECT_GT(s.points_kept, n / 2);
      EXPECT_EQ(s.points_no_pillar, 0u);
      long long kept = 0;
      for (std::uint32_t q = 0; q < s.pillars; ++q) {
        const int count = e.pillars.pillar_count[q];
        ASSERT_GE(count, 1);
        ASSERT_LE(count, 32);
        kept += count;
        // Every kept point lies in its pillar's cell.
        const int cell = e.pillars.pillar_cell[q];
        const double x0 = dbl(kitti.x_min) + (cell % kitti.cols()) * dbl(kitti.cell);
        const double y0 = dbl(kitti.y_min) + (cell / kitti.cols()) * dbl(kitti.cell);
        for (int slot = 0; slot < count; ++slot) {
          const Point pt = e.pillars.point(static_cast<int>(q), slot);
          ASSERT_GE(dbl(pt[0]), x0 - 1e-5);
          ASSERT_LT(dbl(pt[0]), x0 + dbl(kitti.cell) + 1e-5);
          ASSERT_GE(dbl(pt[1]), y0 - 1e-5);
          ASSERT_LT(dbl(pt[1]), y0 + dbl(kitti.cell) + 1e-5);
        }
      }
      EXPECT_EQ(kept, s.points_kept);
      const auto features = std::span(e.features).first(std::size_t{s.pillars} * uc);
      EXPECT_TRUE(std::all_of(features.begin(), features.end(), [](float f) { return std::isfinite(f) && f >= 0.0F; }));
      // Each pillar's features are in its cell, and (all features being >= 0) equal sums
      // mean nothing of an earlier frame is left anywhere else on the canvas.
      const Hwc view = e.canvas_view();
      for (std::uint32_t q = 0; q < s.pillars; ++q) {
        const int cell = e.pillars.pillar_cell[q];
        ASSERT_EQ(std::memcmp(&view(cell / kitti.cols(), cell % kitti.cols(), 0), &features[std::size_t{q} * uc],
                              uc * sizeof(float)),
                  0);
      }
      double canvas_sum = 0.0, feature_sum = 0.0;
      for (float v : e.canvas) canvas_sum += dbl(v);
      for (float v : features) feature_sum += dbl(v);
      EXPECT_NEAR(canvas_sum, feature_sum, 1e-6 * feature_sum);
      features_of.emplace_back(features.begin(), features.end());
    }
    // Coordinates up to 70 m: float rounding of the products stays near 1e-5.
    for (std::size_t t = 0; t + 1 < tables.size(); ++t) {
      ASSERT_EQ(features_of[t].size(), features_of.back().size());
      EXPECT_LE(worst_ratio(features_of[t], features_of.back(), 2e-4, 1e-5), 1.0)
          << name << " " << variant_name(tables[t]->variant) << " against the scalar reference";
    }
  }
}

}  // namespace
}  // namespace s2d::kernels
