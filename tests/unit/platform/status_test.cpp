#include "s2d/platform/status.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <string>

namespace s2d::platform {
namespace {

Expected<int> parse_positive(int v) {
  if (v <= 0) return unexpected(Status(Errc::kOutOfRange, "must be positive"));
  return v;
}

TEST(Status, DefaultIsOk) {
  const Status s;
  EXPECT_TRUE(s.is_ok());
  EXPECT_EQ(s.code(), Errc::kOk);
  EXPECT_TRUE(Status::ok().is_ok());
}

TEST(Status, CarriesCodeAndStaticMessage) {
  const Status s(Errc::kStale, "sweep older than 200 ms");
  EXPECT_FALSE(s.is_ok());
  EXPECT_EQ(s.code(), Errc::kStale);
  EXPECT_STREQ(s.what(), "sweep older than 200 ms");
  EXPECT_STREQ(errc_name(s.code()), "stale");
}

TEST(Status, EveryCodeHasAName) {
  for (int c = 0; c <= static_cast<int>(Errc::kInternal); ++c) {
    EXPECT_STRNE(errc_name(static_cast<Errc>(c)), "unknown") << c;
  }
}

TEST(Expected, HoldsValueOrError) {
  const auto good = parse_positive(3);
  ASSERT_TRUE(good.has_value());
  EXPECT_EQ(*good, 3);
  const auto bad = parse_positive(-1);
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code(), Errc::kOutOfRange);
}

TEST(Expected, MovesOnlyTypes) {
  Expected<std::unique_ptr<int>, InitError> e(std::make_unique<int>(7));
  ASSERT_TRUE(e);
  std::unique_ptr<int> taken = std::move(e).value();
  EXPECT_EQ(*taken, 7);
  Expected<std::unique_ptr<int>, InitError> err = unexpected(InitError{"file missing"});
  EXPECT_EQ(err.error().message, "file missing");
}

Expected<void, InitError> check_name(const std::string& name) {
  if (name.empty()) return unexpected(InitError{"name must not be empty"});
  return {};
}

TEST(Expected, VoidHoldsSuccessOrError) {
  EXPECT_TRUE(check_name("sense").has_value());
  const auto bad = check_name("");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().message, "name must not be empty");
}

TEST(ExpectedDeathTest, ValueOfErrorStopsTheProcess) {
  const auto bad = parse_positive(0);
  EXPECT_DEATH((void)bad.value(), "contract violation");
}

TEST(ExpectedDeathTest, ErrorOfValueStopsTheProcess) {
  const auto good = parse_positive(1);
  EXPECT_DEATH((void)good.error(), "contract violation");
}

}  // namespace
}  // namespace s2d::platform
