#include "s2d/kernels/detection.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "kernel_test_util.hpp"
#include "s2d/kernels/kernel_table.hpp"
#include "s2d/platform/alloc_counter.hpp"

namespace s2d::kernels {
namespace {

using test::PoisonedMap;
using test::uniform;

constexpr float kPi = std::numbers::pi_v<float>;

Detection box(float x, float y, float length, float width, float yaw = 0.0F, int cls = 0, float score = 0.5F) {
  Detection d;
  d.x = x;
  d.y = y;
  d.length = length;
  d.width = width;
  d.height = 1.5F;
  d.yaw = yaw;
  d.cls = cls;
  d.score = score;
  return d;
}

// ---------------------------------------------------------------------------------------
// bev_iou

TEST(BevIou, AxisAlignedOverlappingSquares) {
  EXPECT_NEAR(bev_iou(box(0, 0, 2, 2), box(1, 0, 2, 2)), 1.0 / 3.0, 1e-6);  // 2 / (4 + 4 - 2)
  EXPECT_NEAR(bev_iou(box(0, 0, 2, 2), box(1, 1, 2, 2)), 1.0 / 7.0, 1e-6);  // 1 / (4 + 4 - 1)
  EXPECT_NEAR(bev_iou(box(10, -5, 4, 2), box(11, -5, 4, 2)), 6.0 / 10.0, 1e-6);
}

TEST(BevIou, SquareRotatedBy45Degrees) {
  // The intersection is a regular octagon of area 2 (sqrt 2 - 1), so IoU = 1 / sqrt 2.
  EXPECT_NEAR(bev_iou(box(0, 0, 1, 1), box(0, 0, 1, 1, kPi / 4)), 1.0 / std::sqrt(2.0), 1e-6);
  EXPECT_NEAR(bev_iou(box(3, 7, 1, 1, kPi / 4), box(3, 7, 1, 1)), 1.0 / std::sqrt(2.0), 1e-6);
}

TEST(BevIou, IdenticalBoxesGiveOne) {
  for (const Detection& b : {box(0, 0, 4.5F, 1.8F), box(30.25F, -11.5F, 4.5F, 1.8F, 1.234F),
                             box(-35.9F, 11.9F, 0.6F, 0.6F, -2.9F), box(1, 1, 1e-3F, 1e-3F, 0.3F)}) {
    EXPECT_FLOAT_EQ(bev_iou(b, b), 1.0F) << b.x << " " << b.yaw;
  }
  // A yaw differing by pi is the same rectangle.
  EXPECT_NEAR(bev_iou(box(2, 3, 4, 2, 0.4F), box(2, 3, 4, 2, 0.4F + kPi)), 1.0, 1e-5);
}

TEST(BevIou, DisjointAndTouchingBoxesGiveZero) {
  EXPECT_EQ(bev_iou(box(0, 0, 2, 2), box(10, 0, 2, 2)), 0.0F);
  EXPECT_EQ(bev_iou(box(0, 0, 2, 2, 0.3F), box(0, 2.9F, 2, 2, -0.3F)), 0.0F);
  // Bounding rectangles overlap, the boxes do not: the clipping itself must give 0.
  EXPECT_NEAR(bev_iou(box(0, 0, 4, 0.5F, kPi / 4), box(1.5F, -1.5F, 4, 0.5F, kPi / 4)), 0.0, 1e-6);
  EXPECT_NEAR(bev_iou(box(0, 0, 2, 2), box(2, 0, 2, 2)), 0.0, 1e-7);   // sharing an edge
  EXPECT_NEAR(bev_iou(box(0, 0, 2, 2), box(2, 2, 2, 2)), 0.0, 1e-7);   // sharing a corner
  EXPECT_NEAR(bev_iou(box(0, 0, 2, 2), box(1 + std::sqrt(2.0F), 0, 2, 2, kPi / 4)), 0.0, 1e-6);  // corner on an edge
}

TEST(BevIou, ContainedBox) {
  EXPECT_NEAR(bev_iou(box(0, 0, 4, 4), box(0, 0, 2, 2)), 0.25, 1e-6);
  EXPECT_NEAR(bev_iou(box(0, 0, 2, 2, kPi / 6), box(0, 0, 4, 4)), 0.25, 1e-6);
  EXPECT_NEAR(bev_iou(box(0, 0, 4, 4), box(0.5F, -0.5F, 1, 2, 1.0F)), 2.0 / 16.0, 1e-6);
  // Nested with a shared edge.
  EXPECT_NEAR(bev_iou(box(0, 0, 4, 2), box(1, 0, 2, 2)), 0.5, 1e-6);
}

TEST(BevIou, DegenerateAndNonFiniteBoxesGiveZero) {
  const Detection good = box(0, 0, 2, 2);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  for (const Detection& bad : {box(0, 0, 0, 2), box(0, 0, 2, 0), box(0, 0, -2, 2), box(nan, 0, 2, 2), box(0, 0, 2, 2, nan),
                               box(0, 0, inf, 2), box(inf, 0, 2, 2), box(0, 0, 2, 2, inf), box(0, 0, nan, 2)}) {
    EXPECT_EQ(bev_iou(good, bad), 0.0F);
    EXPECT_EQ(bev_iou(bad, good), 0.0F);
    EXPECT_EQ(bev_iou(bad, bad), 0.0F);
  }
}

// An independent estimate: the fraction of a fine grid over both boxes that lies in each.
double sampled_iou(const Detection& a, const Detection& b) {
  struct Rect {
    double x, y, hl, hw, c, s;
  };
  const auto rect = [](const Detection& d) {
    const double yaw = static_cast<double>(d.yaw);
    return Rect{d.x, d.y, 0.5 * static_cast<double>(d.length), 0.5 * static_cast<double>(d.width), std::cos(yaw), std::sin(yaw)};
  };
  const auto inside = [](const Rect& r, double x, double y) {
    const double u = r.c * (x - r.x) + r.s * (y - r.y), v = -r.s * (x - r.x) + r.c * (y - r.y);
    return std::abs(u) <= r.hl && std::abs(v) <= r.hw;
  };
  const Rect ra = rect(a), rb = rect(b);
  const double reach = std::hypot(std::max(ra.hl, rb.hl), std::max(ra.hw, rb.hw));
  const double x0 = std::min(ra.x, rb.x) - reach, x1 = std::max(ra.x, rb.x) + reach;
  const double y0 = std::min(ra.y, rb.y) - reach, y1 = std::max(ra.y, rb.y) + reach;
  constexpr int kSteps = 600;
  long both = 0, either = 0;
  for (int i = 0; i < kSteps; ++i)
    for (int j = 0; j < kSteps; ++j) {
      const double x = x0 + (i + 0.5) * (x1 - x0) / kSteps, y = y0 + (j + 0.5) * (y1 - y0) / kSteps;
      const bool ia = inside(ra, x, y), ib = inside(rb, x, y);
      both += (ia && ib) ? 1 : 0;
      either += (ia || ib) ? 1 : 0;
    }
  return either == 0 ? 0.0 : static_cast<double>(both) / static_cast<double>(either);
}

Detection random_box(std::mt19937& rng, float spread, int classes = 3) {
  std::uniform_real_distribution<float> pos(-spread, spread), len(1.0F, 5.0F), wid(0.5F, 2.5F), yaw(-kPi, kPi);
  std::uniform_int_distribution<int> cls(0, classes - 1);
  const float x = pos(rng), y = pos(rng), l = len(rng), w = wid(rng), t = yaw(rng);
  return box(x, y, l, w, t, cls(rng));
}

TEST(BevIou, AgreesWithSamplingAndIsSymmetricAndInvariant) {
  std::mt19937 rng(7);
  for (int k = 0; k < 40; ++k) {
    const Detection a = random_box(rng, 1.5F), b = random_box(rng, 1.5F);
    const float iou = bev_iou(a, b);
    EXPECT_NEAR(iou, bev_iou(b, a), 1e-6);
    if (k < 12) {
      EXPECT_NEAR(iou, sampled_iou(a, b), 0.01) << k;
    }
    // Rotating and translating the pair together changes nothing.
    const float t = 0.7F, c = std::cos(t), s = std::sin(t);
    const auto moved = [&](Detection d) {
      const float x = d.x, y = d.y;
      d.x = c * x - s * y + 20.0F;
      d.y = s * x + c * y - 7.0F;
      d.yaw += t;
      return d;
    };
    EXPECT_NEAR(bev_iou(moved(a), moved(b)), iou, 2e-5) << k;
  }
}

TEST(BevIou, AxisAlignedBoxesMatchTheIntervalFormula) {
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> pos(-3, 3), size(0.2F, 4);
  for (int k = 0; k < 200; ++k) {
    const Detection a = box(pos(rng), pos(rng), size(rng), size(rng));
    Detection b = box(pos(rng), pos(rng), size(rng), size(rng));
    const auto overlap = [](double c0, double h0, double c1, double h1) {
      return std::max(0.0, std::min(c0 + h0, c1 + h1) - std::max(c0 - h0, c1 - h1));
    };
    const auto dbl = [](float v) { return static_cast<double>(v); };
    const double inter = overlap(a.x, dbl(a.length) / 2.0, b.x, dbl(b.length) / 2.0) *
                         overlap(a.y, dbl(a.width) / 2.0, b.y, dbl(b.width) / 2.0);
    const double expected = inter / (dbl(a.length) * dbl(a.width) + dbl(b.length) * dbl(b.width) - inter);
    EXPECT_NEAR(bev_iou(a, b), expected, 1e-6);
    // A quarter turn swaps length and width.
    std::swap(b.length, b.width);
    b.yaw = kPi / 2;
    EXPECT_NEAR(bev_iou(a, b), expected, 1e-5);
  }
}

// ---------------------------------------------------------------------------------------
// decode_boxes

TEST(DecodeBoxes, HandMadeRegressionMap) {
  // 2 x 3 cells, 2 classes: 16 channels per cell.
  const int h = 2, w = 3, c = 16;
  std::vector<float> map(static_cast<std::size_t>(h * w * c), 0.0F);
  const auto at = [&](int row, int col, int ch) -> float& { return map[static_cast<std::size_t>((row * w + col) * c + ch)]; };
  // Class 1 at row 1, column 2.
  const float r1[8] = {0.25F, -0.5F, 1.5F, std::log(4.0F), std::log(2.0F), std::log(1.5F), 1.0F, 0.0F};
  for (int k = 0; k < 8; ++k) at(1, 2, 8 + k) = r1[k];
  // Class 0 at row 0, column 0: 2 yaw = -3 pi / 4 from an unnormalised (sin, cos).
  const float r0[8] = {0.0F, 0.0F, -0.2F, 0.0F, 0.0F, 0.0F, -2.0F, -2.0F};
  for (int k = 0; k < 8; ++k) at(0, 0, k) = r0[k];

  const std::vector<Candidate> candidates = {{0.9F, 1 * w + 2, 1}, {0.4F, 0, 0}};
  const BoxGeometry g{-10.0F, 5.0F, 0.5F};
  std::vector<Detection> out(3, box(-99, -99, -99, -99));
  decode_boxes(candidates, channels_last(map.data(), h, w, c), g, std::span(out).first(2));
  EXPECT_FLOAT_EQ(out[0].x, -10.0F + (2 + 0.5F + 0.25F) * 0.5F);
  EXPECT_FLOAT_EQ(out[0].y, 5.0F + (1 + 0.5F - 0.5F) * 0.5F);
  EXPECT_FLOAT_EQ(out[0].z, 1.5F);
  EXPECT_FLOAT_EQ(out[0].length, 4.0F);
  EXPECT_FLOAT_EQ(out[0].width, 2.0F);
  EXPECT_FLOAT_EQ(out[0].height, 1.5F);
  EXPECT_FLOAT_EQ(out[0].yaw, kPi / 4);  // 2 yaw = pi / 2
  EXPECT_FLOAT_EQ(out[0].score, 0.9F);
  EXPECT_EQ(out[0].cls, 1);
  EXPECT_FLOAT_EQ(out[1].x, -10.0F + 0.5F * 0.5F);
  EXPECT_FLOAT_EQ(out[1].y, 5.0F + 0.5F * 0.5F);
  EXPECT_FLOAT_EQ(out[1].length, 1.0F);
  EXPECT_FLOAT_EQ(out[1].yaw, -3 * kPi / 8);
  EXPECT_EQ(out[1].cls, 0);
  EXPECT_EQ(out[2].x, -99.0F);  // beyond the output given: untouched

  // A shorter output decodes only what fits.
  std::vector<Detection> one(1);
  decode_boxes(candidates, channels_last(map.data(), h, w, c), g, one);
  EXPECT_EQ(one[0].cls, 1);
}

// ---------------------------------------------------------------------------------------
// top-k

float logit(double p) { return static_cast<float>(std::log(p / (1.0 - p))); }

std::vector<Candidate> run_top_k(const KernelTable& k, ConstHwc logits, float min_score, std::size_t capacity,
                                 std::size_t* count_out = nullptr) {
  std::vector<Candidate> out(capacity + 4, Candidate{-7.0F, -7, -7});
  TopKArgs args;
  args.logits = logits;
  args.min_score = min_score;
  args.out = std::span(out).first(capacity);
  const std::size_t count = k.top_k(args);
  for (std::size_t i = capacity; i < out.size(); ++i) EXPECT_EQ(out[i].cell, -7) << "wrote past the output";
  if (count_out != nullptr) *count_out = count;
  out.resize(count);
  return out;
}

class TopK : public ::testing::TestWithParam<Variant> {};

TEST_P(TopK, OrderTiesAndThreshold) {
  // 2 x 3 cells x 2 classes.
  const std::vector<float> logits = {
      logit(0.30), logit(0.95),   logit(0.50), -100.0F,  // cell 0, cell 1
      logit(0.95), logit(0.05),   logit(0.70), logit(0.95),  // cell 2, cell 3
      logit(0.099), logit(0.50),  std::numeric_limits<float>::quiet_NaN(), logit(0.2)};  // cell 4, cell 5
  const ConstHwc map = channels_last(logits.data(), 2, 3, 2);
  const KernelTable& k = kernel_table(GetParam());
  const auto all = run_top_k(k, map, 0.1F, 20);
  // Ties (0.95 three times, 0.5 twice) in ascending (cell, class); 0.05, 0.099, -100 and
  // NaN below the threshold.
  const std::vector<std::pair<int, int>> expected = {{0, 1}, {2, 0}, {3, 1}, {3, 0}, {1, 0}, {4, 1}, {0, 0}, {5, 1}};
  ASSERT_EQ(all.size(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(all[i].cell, expected[i].first) << i;
    EXPECT_EQ(all[i].cls, expected[i].second) << i;
    EXPECT_FLOAT_EQ(all[i].score, 1.0F / (1.0F + std::exp(-logits[static_cast<std::size_t>(all[i].cell * 2 + all[i].cls)])));
    if (i > 0) {
      EXPECT_GE(all[i - 1].score, all[i].score);
    }
  }
  // k smaller than the survivors: the best k, same order.
  const auto three = run_top_k(k, map, 0.1F, 3);
  ASSERT_EQ(three.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(three[i].cell, all[i].cell);
  // A higher threshold; nothing at all; an empty output.
  EXPECT_EQ(run_top_k(k, map, 0.6F, 20).size(), 4u);
  EXPECT_EQ(run_top_k(k, map, 0.99F, 20).size(), 0u);
  EXPECT_EQ(run_top_k(k, map, 0.1F, 0).size(), 0u);
  // min_score 0 takes every finite logit, including sigmoid(-100) = 0.
  EXPECT_EQ(run_top_k(k, map, 0.0F, 20).size(), 11u);
}

TEST_P(TopK, MatchesTheReferenceOnRandomMapsExactly) {
  const KernelTable& simd = kernel_table(GetParam());
  const KernelTable& scalar = kernel_table(Variant::kScalar);
  struct Shape {
    int h, w, c;
  };
  std::uint32_t seed = 50;
  for (const Shape s : {Shape{192, 576, 3}, Shape{1, 1, 3}, Shape{1, 37, 3}, Shape{29, 1, 3}, Shape{13, 17, 1}, Shape{7, 9, 5}}) {
    // Heatmap-like: mostly background, some peaks, many exact ties (quantised logits).
    auto values = uniform(static_cast<std::size_t>(s.h * s.w * s.c), seed++, -8.0F, 3.0F);
    for (float& v : values) v = std::round(v * 8.0F) / 8.0F;
    for (const float min_score : {0.1F, 0.3F, 0.0F, 0.9F}) {
      for (const std::size_t k : {std::size_t{500}, std::size_t{7}, std::size_t{1}}) {
        PoisonedMap strided(s.h, s.w, s.c);  // pixels not adjacent: the generic path
        strided.fill(values);
        const ConstHwc flat = channels_last(values.data(), s.h, s.w, s.c);
        const auto expected = run_top_k(scalar, flat, min_score, k);
        for (const ConstHwc& view : {flat, strided.cview()}) {
          const auto actual = run_top_k(simd, view, min_score, k);
          ASSERT_EQ(actual.size(), expected.size()) << s.h << "x" << s.w << "x" << s.c << " min " << min_score << " k " << k;
          for (std::size_t i = 0; i < actual.size(); ++i) {
            EXPECT_EQ(actual[i].cell, expected[i].cell);
            EXPECT_EQ(actual[i].cls, expected[i].cls);
            EXPECT_EQ(actual[i].score, expected[i].score);
          }
        }
      }
    }
  }
}

// The logit prefilter must never drop a logit whose sigmoid reaches the threshold: logits
// a few ulps around logit(min_score), for thresholds from tiny to almost 1.
TEST_P(TopK, LogitPrefilterIsExactAtTheThreshold) {
  const KernelTable& simd = kernel_table(GetParam());
  const KernelTable& scalar = kernel_table(Variant::kScalar);
  for (const float m : {1e-20F, 1e-6F, 0.05F, 0.1F, 0.5F, 0.7F, 0.99F, 0.999999F, 0.99999994F, 1.0F}) {
    std::vector<float> values;
    const float center = m < 1.0F ? logit(m) : 17.0F;
    float down = center, up = center;
    for (int i = 0; i < 200; ++i) {
      values.push_back(down);
      values.push_back(up);
      down = std::nextafter(down, -1e9F);
      up = std::nextafter(up, 1e9F);
    }
    for (float v : {-1e-3F, 1e-3F, 0.1F, -0.1F, 1.0F, -1.0F}) values.push_back(center + v);
    values.resize(values.size() / 3 * 3);
    const auto w = static_cast<int>(values.size() / 3);
    const ConstHwc map = channels_last(values.data(), 1, w, 3);
    const auto expected = run_top_k(scalar, map, m, values.size());
    const auto actual = run_top_k(simd, map, m, values.size());
    ASSERT_EQ(actual.size(), expected.size()) << "min_score " << m;
    for (std::size_t i = 0; i < actual.size(); ++i) EXPECT_EQ(actual[i].cell * 3 + actual[i].cls, expected[i].cell * 3 + expected[i].cls);
  }
}

INSTANTIATE_TEST_SUITE_P(Variants, TopK, ::testing::ValuesIn(supported_variants()), test::variant_param_name);

// ---------------------------------------------------------------------------------------
// NMS

std::vector<std::int32_t> run_nms(const KernelTable& k, const std::vector<Detection>& boxes, float threshold,
                                  std::size_t capacity) {
  std::vector<std::int32_t> kept(capacity + 4, -7);
  NmsArgs args;
  args.boxes = boxes;
  args.iou_threshold = threshold;
  args.kept = std::span(kept).first(capacity);
  const std::size_t count = k.nms(args);
  for (std::size_t i = count; i < kept.size(); ++i) EXPECT_EQ(kept[i], -7) << "wrote past the kept boxes";
  kept.resize(count);
  return kept;
}

class Nms : public ::testing::TestWithParam<Variant> {};

TEST_P(Nms, KeepsAndDropsByThresholdWithinAClassOnly) {
  const KernelTable& k = kernel_table(GetParam());
  // IoU(0, 1) = 1/3; box 2 is box 0 in another class; box 3 is disjoint.
  const std::vector<Detection> boxes = {box(0, 0, 2, 2, 0, 0, 0.9F), box(1, 0, 2, 2, 0, 0, 0.8F), box(0, 0, 2, 2, 0, 1, 0.7F),
                                        box(9, 9, 2, 2, 0, 0, 0.6F)};
  EXPECT_EQ(run_nms(k, boxes, 0.3F, 8), (std::vector<std::int32_t>{0, 2, 3}));
  EXPECT_EQ(run_nms(k, boxes, 0.34F, 8), (std::vector<std::int32_t>{0, 1, 2, 3}));
  EXPECT_EQ(run_nms(k, boxes, 1.0F / 3.0F + 1e-4F, 8), (std::vector<std::int32_t>{0, 1, 2, 3}));
  // Identical boxes (IoU 1) are dropped at any threshold below 1, never at 1.
  const std::vector<Detection> same = {box(0, 0, 2, 2, 0.3F), box(0, 0, 2, 2, 0.3F)};
  EXPECT_EQ(run_nms(k, same, 0.99F, 2), (std::vector<std::int32_t>{0}));
  EXPECT_EQ(run_nms(k, same, 1.0F, 2), (std::vector<std::int32_t>{0, 1}));
  // A negative threshold drops every later box of the class, overlapping or not.
  EXPECT_EQ(run_nms(k, boxes, -1.0F, 8), (std::vector<std::int32_t>{0, 2}));
  EXPECT_TRUE(run_nms(k, {}, 0.1F, 4).empty());
}

TEST_P(Nms, OnlyKeptBoxesSuppress) {
  // 0 overlaps 1 (dropped); 1 overlaps 2 but 0 does not, so 2 stays.
  const std::vector<Detection> chain = {box(0, 0, 2, 2, 0, 0, 0.9F), box(1.2F, 0, 2, 2, 0, 0, 0.8F), box(2.4F, 0, 2, 2, 0, 0, 0.7F)};
  EXPECT_EQ(run_nms(kernel_table(GetParam()), chain, 0.2F, 3), (std::vector<std::int32_t>{0, 2}));
}

TEST_P(Nms, CapacityAndBoxLimit) {
  const KernelTable& k = kernel_table(GetParam());
  std::vector<Detection> far;
  for (int i = 0; i < 600; ++i) far.push_back(box(static_cast<float>(i) * 3.0F, 0, 2, 2));
  EXPECT_EQ(run_nms(k, far, 0.1F, 600).size(), kMaxNmsBoxes);  // boxes beyond the limit are never kept
  const auto five = run_nms(k, far, 0.1F, 5);
  EXPECT_EQ(five, (std::vector<std::int32_t>{0, 1, 2, 3, 4}));
}

// Random scenes: clusters of overlapping boxes, duplicates, and pairs placed right at the
// edge of the bounding-rectangle pretest, at many thresholds.
std::vector<Detection> random_scene(std::uint32_t seed, int count) {
  std::mt19937 rng(seed);
  std::vector<Detection> boxes;
  std::uniform_real_distribution<float> unit(0.0F, 1.0F);
  while (static_cast<int>(boxes.size()) < count) {
    Detection b = random_box(rng, 12.0F);
    // Axis-aligned boxes are their own bounds, so bounds that barely overlap mean boxes
    // that barely overlap: an IoU just above 0 that a loose pretest would miss.
    if (unit(rng) < 0.3F) b.yaw = 0.0F;
    const float pick = unit(rng);
    if (pick < 0.1F && !boxes.empty()) {
      b = boxes[static_cast<std::size_t>(rng() % boxes.size())];  // duplicate
    } else if (pick < 0.3F && !boxes.empty()) {
      // Axis-aligned bounds touching within a relative -1e-6 .. +1e-3 of the pretest pad.
      const Detection& a = boxes[static_cast<std::size_t>(rng() % boxes.size())];
      b.cls = a.cls;
      if (a.yaw == 0.0F) b.yaw = 0.0F;
      const auto half_x = [](const Detection& d) {
        const double yaw = static_cast<double>(d.yaw);
        return 0.5 * (static_cast<double>(d.length) * std::abs(std::cos(yaw)) + static_cast<double>(d.width) * std::abs(std::sin(yaw)));
      };
      const double rel[] = {-1e-6, 0.0, 1e-6, 2.4e-4, 2.45e-4, 1e-3};
      b.x = static_cast<float>(static_cast<double>(a.x) + (half_x(a) + half_x(b)) * (1.0 + rel[rng() % 6]));
      b.y = a.y + 0.3F * unit(rng);
    } else if (pick < 0.6F && !boxes.empty()) {
      const Detection& a = boxes[static_cast<std::size_t>(rng() % boxes.size())];
      b.x = a.x + unit(rng) - 0.5F;
      b.y = a.y + unit(rng) - 0.5F;
    }
    b.score = unit(rng);
    boxes.push_back(b);
  }
  std::stable_sort(boxes.begin(), boxes.end(), [](const Detection& a, const Detection& b) { return a.score > b.score; });
  return boxes;
}

TEST_P(Nms, MatchesTheReferenceExactly) {
  const KernelTable& simd = kernel_table(GetParam());
  const KernelTable& scalar = kernel_table(Variant::kScalar);
  std::uint32_t seed = 90;
  for (const int count : {1, 2, 15, 17, 100, 500, 512, 700}) {
    const auto boxes = random_scene(seed++, count);
    for (const float threshold : {0.0F, 0.01F, 0.1F, 0.3F, 0.5F, 0.7F, 1.0F, -0.5F, std::numeric_limits<float>::quiet_NaN()}) {
      for (const std::size_t capacity : {boxes.size(), std::size_t{10}}) {
        const auto expected = run_nms(scalar, boxes, threshold, capacity);
        EXPECT_EQ(run_nms(simd, boxes, threshold, capacity), expected) << count << " boxes, threshold " << threshold;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Variants, Nms, ::testing::ValuesIn(supported_variants()), test::variant_param_name);

// ---------------------------------------------------------------------------------------

TEST(DetectionKernels, CallsDoNotAllocate) {
  ASSERT_TRUE(platform::counting_active()) << "the allocation hooks are not linked: the counts below would be vacuous";
  auto logits = uniform(64 * 96 * 3, 3, -6.0F, 2.0F);
  const auto regression = uniform(64 * 96 * 24, 4, -0.5F, 0.5F);
  const auto boxes = random_scene(5, 500);
  std::vector<Candidate> candidates(500);
  std::vector<Detection> decoded(500);
  std::vector<std::int32_t> kept(500);
  for (Variant v : supported_variants()) {
    const KernelTable& k = kernel_table(v);
    TopKArgs top{channels_last<const float>(logits.data(), 64, 96, 3), 0.1F, candidates};
    NmsArgs nms{boxes, 0.1F, kept};
    const platform::AllocationScope scope;
    const std::size_t found = k.top_k(top);
    decode_boxes(std::span(candidates).first(found), channels_last<const float>(regression.data(), 64, 96, 24), BoxGeometry{},
                 decoded);
    const std::size_t survivors = k.nms(nms);
    const float iou = bev_iou(boxes[0], boxes[1]);
    const std::uint64_t allocations = scope.count();
    EXPECT_EQ(allocations, 0u) << variant_name(v);
    EXPECT_GT(found, 0u);
    EXPECT_GT(survivors, 0u);
    EXPECT_GE(iou, 0.0F);
  }
}

}  // namespace
}  // namespace s2d::kernels
