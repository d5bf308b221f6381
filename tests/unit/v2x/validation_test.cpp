#include "s2d/runtime/v2x/validation.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "v2x_test_util.hpp"

namespace s2d::runtime::v2x {
namespace {

using std::chrono::milliseconds;
using test::ns;

constexpr std::uint32_t kSelf = 1;
const std::int64_t kNow = ns(milliseconds(50'000));
const platform::TimePoint kNowTp{platform::Duration{kNow}};

ValidatorParams params() {
  ValidatorParams p;
  p.self_id = kSelf;
  return p;
}

TEST(Validator, AcceptsWellFormedMessages) {
  Validator v(params());
  EXPECT_TRUE(v.check(test::make_bsm(2, 1, kNow - ns(milliseconds(5))), kNowTp).is_ok());
  auto f = test::make_features(2, kSelf, 1, kNow - ns(milliseconds(150)));
  EXPECT_TRUE(v.check(*f, kNowTp).is_ok());
  EXPECT_EQ(v.accepted(), 2U);
  EXPECT_EQ(v.rejected_total(), 0U);
}

TEST(Validator, FeatureShapeIndexAndValueChecks) {
  Validator v(params());
  std::uint32_t seq = 1;
  auto fresh = [&] { return test::make_features(2, kSelf, seq++, kNow - ns(milliseconds(100))); };
  auto expect = [&](FeatureMessage& m, Reject r) {
    const std::uint64_t before = v.rejected(r);
    EXPECT_FALSE(v.check(m, kNowTp).is_ok()) << reject_name(r);
    EXPECT_EQ(v.rejected(r), before + 1) << reject_name(r);
  };
  { auto m = fresh(); m->grid_rows = 100; expect(*m, Reject::kShape); }
  { auto m = fresh(); m->channels = 32; expect(*m, Reject::kShape); }
  { auto m = fresh(); m->cell_count = kMaxFeatureCells + 1; expect(*m, Reject::kShape); }
  { auto m = fresh(); m->quantisation = static_cast<Quantisation>(3); expect(*m, Reject::kShape); }
  { auto m = fresh(); m->cell_indices[3] = 192 * 576; expect(*m, Reject::kIndex); }
  { auto m = fresh(); m->cell_indices[4] = m->cell_indices[3]; expect(*m, Reject::kIndex); }
  { auto m = fresh(); m->scales[5] = std::nanf(""); expect(*m, Reject::kNonFinite); }
  { auto m = fresh(); m->scales[5] = 0.0F; expect(*m, Reject::kValueRange); }
  { auto m = fresh(); m->values[17] = -128; expect(*m, Reject::kValueRange); }
  { auto m = fresh(); m->steps = 7; expect(*m, Reject::kValueRange); }
  { auto m = fresh(); m->predicted_for_ns += 1; expect(*m, Reject::kValueRange); }
  { auto m = fresh(); m->requester = 9; expect(*m, Reject::kNotAddressed); }
  { auto m = fresh(); m->sender = kSelf; expect(*m, Reject::kNotAddressed); }
  EXPECT_EQ(v.accepted(), 0U);
}

TEST(Validator, Freshness) {
  Validator v(params());
  auto stale = test::make_features(2, kSelf, 1, kNow - ns(milliseconds(701)));
  EXPECT_EQ(v.check(*stale, kNowTp).code(), platform::Errc::kStale);
  EXPECT_EQ(v.rejected(Reject::kStale), 1U);
  auto future = test::make_features(2, kSelf, 2, kNow + ns(milliseconds(11)));
  EXPECT_FALSE(v.check(*future, kNowTp).is_ok());
  EXPECT_EQ(v.rejected(Reject::kFuture), 1U);
  // Within the skew is fine.
  auto skewed = test::make_features(2, kSelf, 3, kNow + ns(milliseconds(9)));
  EXPECT_TRUE(v.check(*skewed, kNowTp).is_ok());
  EXPECT_FALSE(v.check(test::make_bsm(2, 1, kNow - ns(milliseconds(201))), kNowTp).is_ok());
}

// Times come off the wire: at the ends of the int64 range they are rejected, not overflowed
// (UBSan in the asan preset reports an overflow; fuzz_features_cdr found the first).
TEST(Validator, TimesAtTheEndsOfTheRangeAreRejectedNotOverflowed) {
  Validator v(params());
  const std::int64_t late = INT64_MAX - 5;
  auto m = test::make_features(2, kSelf, 1, kNow);
  m->generation_ns = late;
  m->predicted_for_ns = INT64_MIN + 2 * ns(milliseconds(100)) - 6;  // what a wrapped sum would give
  EXPECT_FALSE(v.check(*m, platform::TimePoint{platform::Duration{late}}).is_ok());
  EXPECT_EQ(v.rejected(Reject::kValueRange), 1U);
  auto early = test::make_features(2, kSelf, 2, kNow);
  early->generation_ns = INT64_MIN;
  EXPECT_EQ(v.check(*early, kNowTp).code(), platform::Errc::kStale);
  auto bsm = test::make_bsm(2, 1, INT64_MIN);
  EXPECT_FALSE(v.check(bsm, kNowTp).is_ok());
  EXPECT_EQ(v.rejected(Reject::kStale), 2U);
  EXPECT_EQ(v.accepted(), 0U);
}

TEST(Validator, DuplicatesReplaysAndReordering) {
  Validator v(params());
  const std::int64_t g = kNow - ns(milliseconds(50));
  for (std::uint32_t s : {10U, 12U, 11U}) {
    EXPECT_TRUE(v.check(*test::make_features(2, kSelf, s, g), kNowTp).is_ok()) << s;
  }
  EXPECT_FALSE(v.check(*test::make_features(2, kSelf, 11, g), kNowTp).is_ok());
  EXPECT_EQ(v.rejected(Reject::kDuplicate), 1U);
  EXPECT_TRUE(v.check(*test::make_features(2, kSelf, 100, g), kNowTp).is_ok());
  EXPECT_FALSE(v.check(*test::make_features(2, kSelf, 12, g), kNowTp).is_ok());
  EXPECT_EQ(v.rejected(Reject::kReplay), 1U);
  // Another sender's window is its own.
  EXPECT_TRUE(v.check(*test::make_features(3, kSelf, 12, g), kNowTp).is_ok());
  // A restarted sender (fresh generation time, sequence from zero) is let back in.
  EXPECT_TRUE(v.check(*test::make_features(2, kSelf, 0, g + ns(milliseconds(100))),
                      platform::TimePoint{platform::Duration{g + ns(milliseconds(110))}})
                  .is_ok());
}

TEST(Validator, BsmMapsRequestAndPose) {
  Validator v(params());
  std::uint32_t seq = 1;
  const std::int64_t g = kNow - ns(milliseconds(5));
  auto expect = [&](Bsm b, Reject r) {
    EXPECT_FALSE(v.check(b, kNowTp).is_ok()) << reject_name(r);
    EXPECT_EQ(v.rejected(r), 1U) << reject_name(r);
  };
  { Bsm b = test::make_bsm(2, seq++, g); b.confidence.size += 1; expect(b, Reject::kMap); }
  { Bsm b = test::make_bsm(3, seq++, g); b.pose.x_m = std::nan(""); expect(b, Reject::kNonFinite); }
  { Bsm b = test::make_bsm(4, seq++, g); b.pose.speed_mps = 150.0F; expect(b, Reject::kPose); }
  { Bsm b = test::make_bsm(5, seq++, g); b.focus_radius_m = -1.0F; expect(b, Reject::kValueRange); }
  { Bsm b = test::make_bsm(6, seq++, g); b.request_kind = static_cast<RequestKind>(8); expect(b, Reject::kShape); }
  { Bsm b = test::make_bsm(kSelf, seq++, g); expect(b, Reject::kNotAddressed); }
}

TEST(Validator, PoseJumpBeyondWhatAVehicleCanDrive) {
  Validator v(params());
  Bsm a = test::make_bsm(2, 1, kNow - ns(milliseconds(100)));
  ASSERT_TRUE(v.check(a, kNowTp).is_ok());
  Bsm b = test::make_bsm(2, 2, kNow);
  b.pose.x_m += 5.0;  // 50 m/s for 0.1 s: plausible
  EXPECT_TRUE(v.check(b, kNowTp).is_ok());
  Bsm c = test::make_bsm(2, 3, kNow + ns(milliseconds(5)));
  c.pose.x_m += 200.0;  // 200 m in 5 ms: not
  EXPECT_FALSE(v.check(c, kNowTp).is_ok());
  EXPECT_EQ(v.rejected(Reject::kPose), 1U);
}

TEST(Validator, TooManySendersIsCountedNotCrashed) {
  Validator v(params());
  for (std::uint32_t s = 100; s < 100 + Validator::kMaxSenders; ++s) {
    ASSERT_TRUE(v.check(test::make_bsm(s, 1, kNow), kNowTp).is_ok());
  }
  EXPECT_FALSE(v.check(test::make_bsm(999, 1, kNow), kNowTp).is_ok());
  EXPECT_EQ(v.rejected(Reject::kTooManySenders), 1U);
}

TEST(Validator, RejectionsAreLoggedRateLimited) {
  std::size_t lines = 0;
  platform::Logger logger(platform::LogLevel::kInfo, [&](const platform::LogRecord&) { ++lines; });
  Validator v(params(), &logger);
  for (int i = 0; i < 100; ++i) (void)v.check(test::make_bsm(kSelf, 1, kNow), kNowTp);
  logger.drain_now();
  EXPECT_EQ(v.rejected(Reject::kNotAddressed), 100U);
  EXPECT_GE(lines, 1U);
  EXPECT_LE(lines, 2U);
}

}  // namespace
}  // namespace s2d::runtime::v2x
