// Where2Comm's exchange (collaboration.hpp): the pose warp between two agents' grids, the
// request map, cell selection under threshold and byte budget, int8 packing and the
// receiver's dense view. Expected values are worked out by hand in the comments.

#include "s2d/runtime/perception/collaboration.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "s2d/kernels/kernel_table.hpp"
#include "s2d/platform/alloc_counter.hpp"
#include "s2d/runtime/v2x/validation.hpp"

namespace s2d::runtime::perception {
namespace {

// Pixel (c, r) of `to` -> pixel of `from` by the matrix.
std::array<double, 2> apply(const std::array<float, 6>& f, double c, double r) {
  std::array<double, 6> m{};
  for (std::size_t i = 0; i < 6; ++i) m[i] = static_cast<double>(f[i]);
  return {m[0] * c + m[1] * r + m[2], m[3] * c + m[4] * r + m[5]};
}

// The same by the long way round: pixel centre -> metres -> world -> the other agent's
// metres -> pixel.
std::array<double, 2> by_hand(const PerceptionProfile& p, const v2x::Pose2D& to, const v2x::Pose2D& from, double c,
                              double r) {
  const double s = p.grid.cell, x0 = p.grid.x_min, y0 = p.grid.y_min;
  const double to_yaw = to.yaw_rad, from_yaw = from.yaw_rad;
  const double x = x0 + (c + 0.5) * s, y = y0 + (r + 0.5) * s;
  const double wx = to.x_m + std::cos(to_yaw) * x - std::sin(to_yaw) * y;
  const double wy = to.y_m + std::sin(to_yaw) * x + std::cos(to_yaw) * y;
  const double dx = wx - from.x_m, dy = wy - from.y_m;
  const double fx = std::cos(from_yaw) * dx + std::sin(from_yaw) * dy;
  const double fy = -std::sin(from_yaw) * dx + std::cos(from_yaw) * dy;
  return {(fx - x0) / s - 0.5, (fy - y0) / s - 0.5};
}

TEST(WarpMatrix, SamePoseIsTheIdentity) {
  const v2x::Pose2D pose{512.25, -73.5, 0.7F, 0.0F};
  const auto m = warp_matrix(default_profile(), pose, pose);
  EXPECT_NEAR(m[0], 1.0F, 1e-6F);
  EXPECT_NEAR(m[1], 0.0F, 1e-6F);
  EXPECT_NEAR(m[2], 0.0F, 1e-3F);
  EXPECT_NEAR(m[3], 0.0F, 1e-6F);
  EXPECT_NEAR(m[4], 1.0F, 1e-6F);
  EXPECT_NEAR(m[5], 0.0F, 1e-3F);
}

TEST(WarpMatrix, OneMetreAheadIsFourCellsAlong) {
  // `to` stands 1 m ahead of `from` (both facing +x): the ground under to's pixel c is
  // from's pixel c + 1 m / 0.25 m.
  const v2x::Pose2D from{10.0, 20.0, 0.0F, 0.0F}, to{11.0, 20.0, 0.0F, 0.0F};
  const auto m = warp_matrix(default_profile(), to, from);
  const auto at = apply(m, 100.0, 30.0);
  EXPECT_NEAR(at[0], 104.0, 1e-4);
  EXPECT_NEAR(at[1], 30.0, 1e-4);
}

TEST(WarpMatrix, QuarterTurnMapsAPixelWhereTheLongWayRoundSays) {
  // `to` faces +y (yaw 90 deg), `from` faces +x, same place: to's forward axis is from's
  // left axis. to's pixel (160, 48) is 4.125 m ahead of it (x = -36 + 160.5 * 0.25) and
  // 0.125 m to its left (y = -12 + 48.5 * 0.25), i.e. from's (-0.125, 4.125): from's pixel
  // ((-0.125 + 36) / 0.25 - 0.5, (4.125 + 12) / 0.25 - 0.5) = (143, 64).
  const v2x::Pose2D from{0.0, 0.0, 0.0F, 0.0F}, to{0.0, 0.0, static_cast<float>(std::numbers::pi / 2), 0.0F};
  const auto at = apply(warp_matrix(default_profile(), to, from), 160.0, 48.0);
  EXPECT_NEAR(at[0], 143.0, 1e-3);
  EXPECT_NEAR(at[1], 64.0, 1e-3);
}

TEST(WarpMatrix, AgreesWithTheLongWayRoundForAnyPoses) {
  const PerceptionProfile& p = default_profile();
  const v2x::Pose2D a{1203.7, -455.2, 2.9F, 0.0F}, b{1190.1, -448.8, -0.4F, 0.0F};
  for (const auto& [c, r] : {std::pair{0.0, 0.0}, {287.0, 95.0}, {13.0, 77.0}, {200.0, 5.0}}) {
    const auto fast = apply(warp_matrix(p, a, b), c, r);
    const auto slow = by_hand(p, a, b, c, r);
    EXPECT_NEAR(fast[0], slow[0], 2e-3) << c << "," << r;
    EXPECT_NEAR(fast[1], slow[1], 2e-3) << c << "," << r;
  }
}

TEST(WarpMatrix, ThereAndBackIsTheIdentityInside) {
  // Warping a map from b's grid into a's and back restores it where both grids overlap.
  const PerceptionProfile& p = default_profile();
  const auto& k = kernels::kernel_table(kernels::Variant::kScalar);
  const int h = p.rows(), w = p.cols();
  const v2x::Pose2D a{50.0, 10.0, 0.3F, 0.0F}, b{53.0, 11.0, 0.25F, 0.0F};
  std::vector<float> src(static_cast<std::size_t>(h * w)), there(src.size()), back(src.size());
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      src[static_cast<std::size_t>(r * w + c)] = 0.01F * static_cast<float>(c) + 0.1F * static_cast<float>(r);
  const auto view = [&](std::vector<float>& v) { return kernels::Hwc::contiguous(v.data(), {h, w, 1}); };
  k.affine_warp({view(src), warp_matrix(p, a, b), view(there), 0, h});
  k.affine_warp({view(there), warp_matrix(p, b, a), view(back), 0, h});
  // A pixel 20 cells from every edge of both grids is inside after the 3 m / 3 deg offset.
  for (int r = 30; r < h - 30; ++r)
    for (int c = 40; c < w - 40; ++c) {
      const auto i = static_cast<std::size_t>(r * w + c);
      ASSERT_NEAR(back[i], src[i], 1e-3F) << r << "," << c;
    }
}

TEST(RequestMap, IsOneMinusConfidence) {
  std::vector<float> conf{0.0F, 0.25F, 1.0F, 0.5F}, req(4, -1.0F);
  ASSERT_TRUE(request_map(kernels::ConstHwc::contiguous(conf.data(), {2, 2, 1}),
                          kernels::Hwc::contiguous(req.data(), {2, 2, 1}))
                  .is_ok());
  EXPECT_EQ(req, (std::vector<float>{1.0F, 0.75F, 0.0F, 0.5F}));
  EXPECT_FALSE(request_map(kernels::ConstHwc::contiguous(conf.data(), {2, 2, 1}),
                           kernels::Hwc::contiguous(req.data(), {1, 4, 1}))
                   .is_ok());
}

TEST(Budget, CellsWithinBudgetIsTheLargestThatFits) {
  for (int d : {1, 32, 64}) {
    for (std::size_t budget : {std::size_t{0}, std::size_t{100}, std::size_t{125000}, std::size_t{1} << 20}) {
      const std::size_t n = cells_within_budget(budget, d);
      if (n > 0) {
        EXPECT_LE(v2x::feature_wire_bytes(n, static_cast<std::size_t>(d)), budget);
      }
      EXPECT_GT(v2x::feature_wire_bytes(n + 1, static_cast<std::size_t>(d)), budget) << d << " " << budget;
    }
  }
}

// A 3 x 4 grid with D = 2: feature of cell i is (i, -2 i); the sender's confidence and the
// requester's R are set per test.
struct Exchange {
  static constexpr int kH = 3, kW = 4, kD = 2, kCells = kH * kW;
  std::vector<float> features = std::vector<float>(kCells * kD);
  std::vector<float> conf = std::vector<float>(kCells, 0.0F);
  std::vector<float> request = std::vector<float>(kCells, 1.0F);
  std::vector<ScoredCell> scratch = std::vector<ScoredCell>(kCells);
  std::vector<std::uint32_t> cells = std::vector<std::uint32_t>(kCells);
  std::vector<std::int8_t> values = std::vector<std::int8_t>(kCells * kD);
  std::vector<float> scales = std::vector<float>(kD);
  SparseFeatures message{cells, values, scales, 0, 0};
  std::vector<v2x::FeatureMessage> wire = std::vector<v2x::FeatureMessage>(2);

  Exchange() {
    for (int i = 0; i < kCells; ++i) {
      features[static_cast<std::size_t>(2 * i)] = static_cast<float>(i);
      features[static_cast<std::size_t>(2 * i + 1)] = -2.0F * static_cast<float>(i);
    }
  }
  SelectionArgs args(bool with_request, std::size_t max_cells, float threshold = kWhere2CommThreshold) {
    return {kernels::ConstHwc::contiguous(features.data(), {kH, kW, kD}),
            kernels::ConstHwc::contiguous(conf.data(), {kH, kW, 1}),
            with_request ? kernels::ConstHwc::contiguous(request.data(), {kH, kW, 1}) : kernels::ConstHwc{},
            threshold,
            max_cells,
            scratch};
  }
  // Packs the selection and scatters it back, as sender and receiver do.
  void round_trip(std::vector<float>& dense, std::vector<float>& dense_conf) {
    const MessageHeader header{7, 1, 100, 5'000'000'000, kH, kW};
    auto n = pack_messages(message, header, wire);
    ASSERT_TRUE(n.has_value());
    ASSERT_EQ(*n, 1U);
    const auto f = kernels::Hwc::contiguous(dense.data(), {kH, kW, kD});
    const auto c = kernels::Hwc::contiguous(dense_conf.data(), {kH, kW, 1});
    clear_received(f, c);
    ASSERT_TRUE(scatter_message(wire[0], kernels::ConstHwc::contiguous(conf.data(), {kH, kW, 1}), f, c).is_ok());
  }
  std::vector<std::uint32_t> sent() const {
    return {cells.begin(), cells.begin() + static_cast<std::ptrdiff_t>(message.count)};
  }
};

TEST(SelectCells, SendsWhereRequestTimesConfidenceReachesTheThreshold) {
  Exchange x;
  x.conf[1] = 0.5F;  // R 1: score 0.5, sent
  x.conf[5] = 0.9F;
  x.request[5] = 0.0F;  // the requester sees cell 5 itself: score 0
  x.conf[7] = 0.02F;
  x.request[7] = 0.4F;  // 0.008 < 0.01
  x.conf[10] = 0.02F;   // 0.02 >= 0.01
  ASSERT_TRUE(select_cells(x.args(true, Exchange::kCells), x.message).is_ok());
  EXPECT_EQ(x.sent(), (std::vector<std::uint32_t>{1, 10}));
}

TEST(SelectCells, TheBudgetKeepsTheHighestScoresAndTiesGoToTheLowerCell) {
  Exchange x;
  for (int i = 0; i < Exchange::kCells; ++i) x.conf[static_cast<std::size_t>(i)] = 0.5F;
  x.conf[9] = 0.8F;
  x.conf[2] = 0.7F;
  ASSERT_TRUE(select_cells(x.args(true, 4), x.message).is_ok());
  // 9 and 2 by score, then the two lowest cells of the tied rest; sent in cell order.
  EXPECT_EQ(x.sent(), (std::vector<std::uint32_t>{0, 1, 2, 9}));
  ASSERT_TRUE(select_cells(x.args(true, 0), x.message).is_ok());
  EXPECT_EQ(x.message.count, 0U);
}

TEST(SelectCells, WithoutARequestEveryCellGoesAndPackingRoundTrips) {
  Exchange x;  // confidence 0 everywhere: ideal communication still sends every cell
  ASSERT_TRUE(select_cells(x.args(false, Exchange::kCells), x.message).is_ok());
  ASSERT_EQ(x.message.count, static_cast<std::size_t>(Exchange::kCells));
  // Channel 0 spans 0..11 and channel 1 0..-22: scales 11/127 and 22/127.
  EXPECT_FLOAT_EQ(x.scales[0], 11.0F / 127.0F);
  EXPECT_FLOAT_EQ(x.scales[1], 22.0F / 127.0F);
  std::vector<float> dense(Exchange::kCells * Exchange::kD, -1.0F), dense_conf(Exchange::kCells, -1.0F);
  x.round_trip(dense, dense_conf);
  EXPECT_EQ(x.wire[0].sender, 7U);
  EXPECT_EQ(x.wire[0].requester, 1U);
  EXPECT_EQ(x.wire[0].sequence, 100U);
  EXPECT_EQ(x.wire[0].cell_count, static_cast<std::uint32_t>(Exchange::kCells));
  for (std::size_t i = 0; i < dense.size(); ++i) EXPECT_NEAR(dense[i], x.features[i], 0.5F * x.scales[i % 2] + 1e-6F);
  for (float c : dense_conf) EXPECT_EQ(c, 0.0F);
}

TEST(SelectCells, AChannelThatIsZeroEverywhereStillHasAPositiveScale) {
  Exchange x;
  for (int i = 0; i < Exchange::kCells; ++i) x.features[static_cast<std::size_t>(2 * i + 1)] = 0.0F;
  ASSERT_TRUE(select_cells(x.args(false, Exchange::kCells), x.message).is_ok());
  EXPECT_GT(x.scales[1], 0.0F);
  for (std::size_t i = 0; i < x.message.count; ++i) EXPECT_EQ(x.values[2 * i + 1], 0);
}

TEST(PackMessages, SplitsIntoMessagesOfAtMostTheirCapacityAndPassesValidation) {
  // Every cell of the default grid (27648) with D = 32 needs 4 messages of <= 8192 cells.
  const PerceptionProfile& p = default_profile();
  const int h = p.rows(), w = p.cols(), d = p.feature_channels;
  const auto cells = static_cast<std::size_t>(h * w);
  std::vector<float> features(cells * static_cast<std::size_t>(d), 0.5F), conf(cells, 0.3F);
  std::vector<ScoredCell> scratch(cells);
  std::vector<std::uint32_t> idx(cells);
  std::vector<std::int8_t> values(cells * static_cast<std::size_t>(d));
  std::vector<float> scales(static_cast<std::size_t>(d));
  SparseFeatures sel{idx, values, scales, 0, 0};
  ASSERT_TRUE(select_cells({kernels::ConstHwc::contiguous(features.data(), {h, w, d}),
                            kernels::ConstHwc::contiguous(conf.data(), {h, w, 1}),
                            {},
                            kWhere2CommThreshold,
                            cells,
                            scratch},
                           sel)
                  .is_ok());
  ASSERT_EQ(messages_for(cells), 4U);
  std::vector<v2x::FeatureMessage> wire(4);
  const MessageHeader header{9, 2, 0, 1'000'000'000, static_cast<std::uint16_t>(h), static_cast<std::uint16_t>(w)};
  EXPECT_FALSE(pack_messages(sel, header, std::span(wire).first(3)).has_value());
  auto n = pack_messages(sel, header, wire);
  ASSERT_TRUE(n.has_value());
  ASSERT_EQ(*n, 4U);
  std::size_t total = 0;
  v2x::ValidatorParams vp;
  vp.self_id = 2;
  vp.grid_rows = static_cast<std::uint16_t>(h);
  vp.grid_cols = static_cast<std::uint16_t>(w);
  vp.channels = static_cast<std::uint16_t>(d);
  v2x::Validator validator(vp);
  const platform::TimePoint now{std::chrono::nanoseconds(1'050'000'000)};
  for (const v2x::FeatureMessage& m : wire) {
    EXPECT_LE(m.cell_count, v2x::kMaxFeatureCells);
    EXPECT_EQ(validator.check(m, now).code(), platform::Errc::kOk) << m.sequence;
    total += m.cell_count;
  }
  EXPECT_EQ(total, cells);
  EXPECT_EQ(wire[3].sequence, 3U);
  // An empty selection is one empty message.
  sel.count = 0;
  auto empty = pack_messages(sel, header, wire);
  ASSERT_TRUE(empty.has_value());
  EXPECT_EQ(*empty, 1U);
  EXPECT_EQ(wire[0].cell_count, 0U);
}

TEST(ScatterMessage, UnsentCellsAreZeroAndCarryNoWeight) {
  Exchange x;
  x.conf[4] = 0.6F;
  x.conf[11] = 0.3F;
  ASSERT_TRUE(select_cells(x.args(true, Exchange::kCells), x.message).is_ok());
  std::vector<float> dense(Exchange::kCells * Exchange::kD, -1.0F), dense_conf(Exchange::kCells, -1.0F);
  {
    ASSERT_TRUE(platform::counting_active());
    const platform::AllocationScope scope;
    x.round_trip(dense, dense_conf);
    EXPECT_EQ(scope.count(), 0U);
  }
  for (int i = 0; i < Exchange::kCells; ++i) {
    const auto u = static_cast<std::size_t>(i);
    const bool sent = i == 4 || i == 11;
    EXPECT_EQ(dense_conf[u], sent ? x.conf[u] : 0.0F) << i;
    if (!sent) {
      EXPECT_EQ(dense[2 * u], 0.0F) << i;
    }
  }
  EXPECT_NEAR(dense[8], 4.0F, 0.5F * x.scales[0]);
  EXPECT_NEAR(dense[23], -22.0F, 0.5F * x.scales[1]);
}

TEST(ScatterMessage, RefusesACellOutsideTheGridOrAnotherGrid) {
  Exchange x;
  x.conf[3] = 1.0F;
  ASSERT_TRUE(select_cells(x.args(true, Exchange::kCells), x.message).is_ok());
  std::vector<float> dense(Exchange::kCells * Exchange::kD), dense_conf(Exchange::kCells);
  x.round_trip(dense, dense_conf);
  const auto f = kernels::Hwc::contiguous(dense.data(), {3, 4, 2});
  const auto c = kernels::Hwc::contiguous(dense_conf.data(), {3, 4, 1});
  const auto sender_conf = kernels::ConstHwc::contiguous(x.conf.data(), {3, 4, 1});
  x.wire[0].cell_indices[0] = 12;
  EXPECT_EQ(scatter_message(x.wire[0], sender_conf, f, c).code(), platform::Errc::kOutOfRange);
  x.wire[0].cell_indices[0] = 3;
  x.wire[0].grid_cols = 5;
  EXPECT_EQ(scatter_message(x.wire[0], sender_conf, f, c).code(), platform::Errc::kInvalidArgument);
}

TEST(SelectCells, RefusesShortBuffersAndMismatchedMaps) {
  Exchange x;
  SelectionArgs a = x.args(true, 4);
  a.scratch = a.scratch.first(5);
  EXPECT_FALSE(select_cells(a, x.message).is_ok());
  SelectionArgs b = x.args(true, 4);
  b.confidence = kernels::ConstHwc::contiguous(x.conf.data(), {4, 3, 1});
  EXPECT_FALSE(select_cells(b, x.message).is_ok());
}

}  // namespace
}  // namespace s2d::runtime::perception
