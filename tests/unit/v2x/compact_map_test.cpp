#include "s2d/runtime/v2x/compact_map.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace s2d::runtime::v2x {
namespace {

TEST(CompactMap, SparseMapUsesRunLengthAndRoundTrips) {
  std::vector<float> conf(48 * 144, 0.0F);
  conf[10] = 0.5F;
  conf[3000] = 1.0F;
  CompactMap map;
  ASSERT_TRUE(encode_map(conf.data(), 48, 144, 0.5F, map).is_ok());
  EXPECT_EQ(map.encoding, MapEncoding::kRle);
  EXPECT_LT(map.size, 100U);
  std::vector<float> out(conf.size());
  ASSERT_TRUE(decode_map(map, out.data(), out.size()).is_ok());
  for (std::size_t i = 0; i < conf.size(); ++i) ASSERT_NEAR(out[i], conf[i], 0.5F / 255.0F + 1e-6F);
}

TEST(CompactMap, BusyMapFallsBackToRaw) {
  std::vector<float> conf(40 * 40);
  for (std::size_t i = 0; i < conf.size(); ++i) conf[i] = static_cast<float>(i % 7) / 7.0F;
  CompactMap map;
  ASSERT_TRUE(encode_map(conf.data(), 40, 40, 1.0F, map).is_ok());
  EXPECT_EQ(map.encoding, MapEncoding::kRaw);
  EXPECT_EQ(map.size, 1600U);
}

TEST(CompactMap, ClampsAndZeroesNaN) {
  const float in[4] = {-1.0F, 2.0F, std::nanf(""), 0.25F};
  CompactMap map;
  ASSERT_TRUE(encode_map(in, 2, 2, 1.0F, map).is_ok());
  float out[4];
  ASSERT_TRUE(decode_map(map, out, 4).is_ok());
  EXPECT_EQ(out[0], 0.0F);
  EXPECT_EQ(out[1], 1.0F);
  EXPECT_EQ(out[2], 0.0F);
  EXPECT_NEAR(out[3], 0.25F, 0.002F);
}

TEST(CompactMap, RejectsEveryInconsistency) {
  CompactMap map;
  map.rows = 2;
  map.cols = 2;
  map.cell_m = 1.0F;
  map.encoding = MapEncoding::kRle;
  map.bytes = {};
  map.bytes[0] = 3;
  map.size = 2;  // runs sum to 3 of 4
  EXPECT_FALSE(check_map(map).is_ok());
  map.bytes[0] = 5;  // beyond
  EXPECT_FALSE(check_map(map).is_ok());
  map.bytes[0] = 0;  // empty run
  EXPECT_FALSE(check_map(map).is_ok());
  map.bytes[0] = 4;
  EXPECT_TRUE(check_map(map).is_ok());
  map.size = 3;  // odd
  EXPECT_FALSE(check_map(map).is_ok());
  map.encoding = static_cast<MapEncoding>(9);
  EXPECT_FALSE(check_map(map).is_ok());
  map.encoding = MapEncoding::kRaw;
  map.size = 4;
  EXPECT_TRUE(check_map(map).is_ok());
  map.cell_m = std::nanf("");
  EXPECT_FALSE(check_map(map).is_ok());
  map.cell_m = 1.0F;
  map.size = kMaxMapBytes + 1;
  EXPECT_FALSE(check_map(map).is_ok());
  map.size = 4;
  float small[3];
  EXPECT_FALSE(decode_map(map, small, 3).is_ok());
}

TEST(CompactMap, TooLargeForCapacity) {
  std::vector<float> conf(100 * 100);
  for (std::size_t i = 0; i < conf.size(); ++i) conf[i] = static_cast<float>(i % 2);
  CompactMap map;
  EXPECT_EQ(encode_map(conf.data(), 100, 100, 1.0F, map).code(), platform::Errc::kCapacityExceeded);
}

}  // namespace
}  // namespace s2d::runtime::v2x
