// refine_boxes(): which fused boxes take a supporter's geometry, and that the geometry comes
// into the ego frame right. Expected boxes are the supporter's own (decode_near on its map)
// moved by hand-written pose algebra, not by the code under test.

#include "s2d/runtime/perception/box_refinement.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <optional>
#include <utility>
#include <vector>

#include "perception_fixtures.hpp"
#include "s2d/kernels/kernel_table.hpp"
#include "s2d/platform/alloc_counter.hpp"

namespace s2d::runtime::perception {
namespace {

const kernels::KernelTable& table() { return kernels::kernel_table(kernels::best_variant()); }

struct Pose {
  double x, y, yaw;
  v2x::Pose2D wire() const { return {x, y, static_cast<float>(yaw), 0.0F}; }
};

// Sensor-frame point of `from` -> world -> sensor frame of `to`.
std::pair<float, float> move(const Pose& from, const Pose& to, float px, float py) {
  const double x = static_cast<double>(px), y = static_cast<double>(py);
  const double wx = from.x + std::cos(from.yaw) * x - std::sin(from.yaw) * y;
  const double wy = from.y + std::sin(from.yaw) * x + std::cos(from.yaw) * y;
  const double dx = wx - to.x, dy = wy - to.y;
  return {static_cast<float>(std::cos(to.yaw) * dx + std::sin(to.yaw) * dy),
          static_cast<float>(-std::sin(to.yaw) * dx + std::cos(to.yaw) * dy)};
}

// Axis difference in [0, pi/2].
double axis_gap(double a, double b) {
  const double d = std::fmod(std::fabs(a - b), std::numbers::pi);
  return std::min(d, std::numbers::pi - d);
}

class BoxRefinement : public ::testing::Test {
 protected:
  void SetUp() override {
    auto arena = platform::Arena::create(arena_bytes_for(p_));
    ASSERT_TRUE(arena.has_value());
    arena_.emplace(std::move(*arena));
    auto model = test::create(p_, test::write_weights(p_), *arena_);
    ASSERT_TRUE(model.has_value()) << model.error().message;
    model_.emplace(std::move(*model));
    for (unsigned seed : {11u, 12u}) {
      const std::vector<float> points = test::sweep(3000, seed);
      ASSERT_TRUE(model_->encode(points, points.size() / 4).is_ok());
      maps_.emplace_back(model_->features().data(), model_->features().data() + model_->features().size());
    }
  }

  kernels::ConstHwc map(std::size_t j) const {
    return kernels::channels_last<const float>(maps_[j].data(), p_.rows(), p_.cols(), p_.feature_channels);
  }
  kernels::ConstHwc uniform(std::vector<float>& storage, float value) const {
    storage.assign(static_cast<std::size_t>(p_.rows() * p_.cols()), value);
    return kernels::channels_last<const float>(storage.data(), p_.rows(), p_.cols(), 1);
  }

  // A fused box at ego-frame (x, y); and the box refinement should make of it with supporter
  // j: that supporter's own box there, moved into the ego frame by hand, with the means of the
  // two centres and of the two scores.
  static kernels::Detection fused_box(float x, float y, float score = 0.6F, std::int32_t cls = 1) {
    kernels::Detection d;
    d.x = x;
    d.y = y;
    d.length = d.width = d.height = 1.0F;
    d.yaw = 0.2F;
    d.score = score;
    d.cls = cls;
    return d;
  }
  std::optional<kernels::Detection> expected(std::size_t j, const Pose& supporter, const kernels::Detection& d) {
    const auto [qx, qy] = move(ego_, supporter, d.x, d.y);
    auto own = model_->decode_near(map(j), qx, qy, d.cls);
    if (!own) return own;
    const auto [ex, ey] = move(supporter, ego_, own->x, own->y);
    own->x = 0.5F * (ex + d.x);
    own->y = 0.5F * (ey + d.y);
    own->score = 0.5F * (own->score + d.score);
    own->yaw = static_cast<float>(static_cast<double>(own->yaw) + supporter.yaw - ego_.yaw);
    return own;
  }

  PerceptionProfile p_ = test::tiny_profile();
  std::optional<platform::Arena> arena_;
  std::optional<PerceptionModel> model_;
  std::vector<std::vector<float>> maps_;
  Pose ego_{100.0, 50.0, 0.3};
  // 1.5 m to the ego's side, turned by 1.1 rad: not a quarter turn, whose sign an axis
  // (defined up to pi) could not tell.
  Pose turned_{100.0 + 1.5 * std::cos(0.3 + std::numbers::pi / 2), 50.0 + 1.5 * std::sin(0.3 + std::numbers::pi / 2),
               0.3 + 1.1};
};

TEST_F(BoxRefinement, ABoxASupporterSeesBetterTakesItsHeadingAndSizeAndTheMeansOfCentresAndScores) {
  std::vector<kernels::Detection> boxes{fused_box(0.6F, 0.4F, 0.6F, 1)};
  const auto want = expected(0, turned_, boxes[0]);
  ASSERT_TRUE(want.has_value());
  std::vector<float> ego_conf, sup_conf;
  const ReceivedView views[] = {{map(0), uniform(sup_conf, 0.5F), turned_.wire()}};
  std::vector<std::int32_t> kept(boxes.size());
  auto r = refine_boxes(*model_, table(), {boxes, uniform(ego_conf, 0.2F), ego_.wire(), views, kept});
  ASSERT_TRUE(r.has_value()) << r.error().what();
  EXPECT_EQ(r->refined, 1u);
  ASSERT_EQ(r->count, 1u);
  EXPECT_NEAR(boxes[0].x, want->x, 1e-4F);
  EXPECT_NEAR(boxes[0].y, want->y, 1e-4F);
  EXPECT_LT(axis_gap(static_cast<double>(boxes[0].yaw), static_cast<double>(want->yaw)), 1e-4);
  EXPECT_LE(std::fabs(static_cast<double>(boxes[0].yaw)), std::numbers::pi / 2 + 1e-6) << "an axis, in [-pi/2, pi/2)";
  EXPECT_FLOAT_EQ(boxes[0].length, want->length);
  EXPECT_FLOAT_EQ(boxes[0].z, want->z);
  EXPECT_FLOAT_EQ(boxes[0].score, want->score) << "the mean of the fused score and the supporter's";
  EXPECT_EQ(boxes[0].cls, 1);
}

TEST_F(BoxRefinement, BoxesTheEgoSeesAtLeastAsWellStayAsFused) {
  std::vector<kernels::Detection> boxes{fused_box(0.6F, 0.4F)};
  const kernels::Detection before = boxes[0];
  std::vector<float> ego_conf, sup_conf;
  const ReceivedView views[] = {{map(0), uniform(sup_conf, 0.5F), turned_.wire()}};
  std::vector<std::int32_t> kept(boxes.size());
  auto r = refine_boxes(*model_, table(), {boxes, uniform(ego_conf, 0.5F), ego_.wire(), views, kept});
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->refined, 0u);
  ASSERT_EQ(r->count, 1u);
  EXPECT_EQ(boxes[0].x, before.x);
  EXPECT_EQ(boxes[0].y, before.y);
  EXPECT_EQ(boxes[0].yaw, before.yaw);
}

TEST_F(BoxRefinement, TheMostConfidentSupporterGivesTheBox) {
  const Pose ahead{ego_.x + 0.5 * std::cos(ego_.yaw), ego_.y + 0.5 * std::sin(ego_.yaw), ego_.yaw - 0.4};
  for (const bool second_sees_better : {false, true}) {
    std::vector<kernels::Detection> boxes{fused_box(-0.4F, 0.2F)};
    const auto want = second_sees_better ? expected(1, ahead, boxes[0]) : expected(0, turned_, boxes[0]);
    ASSERT_TRUE(want.has_value());
    std::vector<float> ego_conf, low, high;
    const ReceivedView views[] = {
        {map(0), uniform(second_sees_better ? low : high, second_sees_better ? 0.4F : 0.7F), turned_.wire()},
        {map(1), uniform(second_sees_better ? high : low, second_sees_better ? 0.7F : 0.4F), ahead.wire()}};
    std::vector<std::int32_t> kept(boxes.size());
    auto r = refine_boxes(*model_, table(), {boxes, uniform(ego_conf, 0.1F), ego_.wire(), views, kept});
    ASSERT_TRUE(r.has_value());
    EXPECT_NEAR(boxes[0].x, want->x, 1e-4F) << "second supporter sees better: " << second_sees_better;
    EXPECT_NEAR(boxes[0].y, want->y, 1e-4F) << "second supporter sees better: " << second_sees_better;
  }
}

// Two fused boxes a cell apart that the supporter sees as one road user become one box.
TEST_F(BoxRefinement, FusedBoxesMovedOntoOneSupporterBoxAreOneAfterNms) {
  std::vector<kernels::Detection> boxes{fused_box(0.6F, 0.4F, 0.7F), fused_box(0.6F, 0.4F + 0.5F * p_.grid.cell, 0.5F)};
  std::vector<float> ego_conf, sup_conf;
  const ReceivedView views[] = {{map(0), uniform(sup_conf, 0.5F), turned_.wire()}};
  std::vector<std::int32_t> kept(boxes.size());
  const auto a = expected(0, turned_, boxes[0]), b = expected(0, turned_, boxes[1]);
  ASSERT_TRUE(a && b);
  ASSERT_NEAR(a->x, b->x, 1e-5F) << "the two fused boxes should fall on one supporter cell";
  auto r = refine_boxes(*model_, table(), {boxes, uniform(ego_conf, 0.2F), ego_.wire(), views, kept});
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->refined, 2u);
  ASSERT_EQ(r->count, 1u);
  EXPECT_FLOAT_EQ(boxes[0].score, a->score) << "the better-scored one stays";
}

// The scores move, so the boxes are sorted again before NMS: a box the ego sees (kept as
// fused, 0.5) ends below one only the supporter sees well (0.45 fused, lifted by the
// supporter's own score).
TEST_F(BoxRefinement, BoxesAreBestFirstAgainAfterTheirScoresMove) {
  std::vector<kernels::Detection> boxes{fused_box(-3.0F, -1.5F, 0.5F), fused_box(0.6F, 0.4F, 0.45F)};
  const auto lifted = expected(0, turned_, boxes[1]);
  ASSERT_TRUE(lifted.has_value());
  ASSERT_GT(lifted->score, 0.5F) << "random weights: the supporter's own score here should be above 0.55";
  std::vector<float> ego_conf, sup_conf;
  ego_conf.assign(static_cast<std::size_t>(p_.rows() * p_.cols()), 0.2F);
  const auto ego_cell = [&](float x, float y) {
    return static_cast<std::size_t>(static_cast<std::int64_t>((y - p_.grid.y_min) / p_.grid.cell) * p_.cols() +
                                    static_cast<std::int64_t>((x - p_.grid.x_min) / p_.grid.cell));
  };
  ego_conf[ego_cell(-3.0F, -1.5F)] = 0.9F;  // the ego sees the first box better than the supporter
  const ReceivedView views[] = {{map(0), uniform(sup_conf, 0.5F), turned_.wire()}};
  std::vector<std::int32_t> kept(boxes.size());
  const auto ego = kernels::channels_last<const float>(ego_conf.data(), p_.rows(), p_.cols(), 1);
  auto r = refine_boxes(*model_, table(), {boxes, ego, ego_.wire(), views, kept});
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->refined, 1u);
  ASSERT_EQ(r->count, 2u);
  EXPECT_FLOAT_EQ(boxes[0].score, lifted->score);
  EXPECT_FLOAT_EQ(boxes[1].score, 0.5F);
}

TEST_F(BoxRefinement, AllocatesNothingAndRefusesWrongMapsAndShortScratch) {
  ASSERT_TRUE(platform::counting_active());
  std::vector<kernels::Detection> boxes{fused_box(0.6F, 0.4F), fused_box(-2.0F, -1.0F, 0.3F, 2)};
  std::vector<float> ego_conf, sup_conf;
  const kernels::ConstHwc ego = uniform(ego_conf, 0.2F), sup = uniform(sup_conf, 0.5F);
  const ReceivedView views[] = {{map(0), sup, turned_.wire()}};
  std::vector<std::int32_t> kept(boxes.size());
  {
    const platform::AllocationScope scope;
    ASSERT_TRUE(refine_boxes(*model_, table(), {boxes, ego, ego_.wire(), views, kept}).has_value());
    EXPECT_EQ(scope.count(), 0u);
  }
  const ReceivedView wrong[] = {{sup, sup, turned_.wire()}};  // a confidence map as features
  EXPECT_EQ(refine_boxes(*model_, table(), {boxes, ego, ego_.wire(), wrong, kept}).error().code(),
            platform::Errc::kInvalidArgument);
  EXPECT_EQ(refine_boxes(*model_, table(), {boxes, map(0), ego_.wire(), views, kept}).error().code(),
            platform::Errc::kInvalidArgument);
  EXPECT_EQ(refine_boxes(*model_, table(), {boxes, ego, ego_.wire(), views, std::span(kept).first(1)}).error().code(),
            platform::Errc::kInvalidArgument);
}

}  // namespace
}  // namespace s2d::runtime::perception
