#include "s2d/runtime/latency_histogram.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

namespace s2d::runtime {
namespace {

using platform::Duration;

TEST(LatencyHistogram, EmptyReportsZero) {
  const LatencyHistogram h;
  EXPECT_EQ(h.count(), 0u);
  EXPECT_EQ(h.percentile(0.5), Duration{0});
  EXPECT_EQ(h.max(), Duration{0});
  EXPECT_EQ(h.min(), Duration{0});
}

TEST(LatencyHistogram, BucketsAreContiguousAndMonotonic) {
  std::uint64_t previous_lower = 0;
  for (std::size_t b = 1; b < LatencyHistogram::kBuckets; ++b) {
    const std::uint64_t lower = LatencyHistogram::bucket_lower_bound(b);
    ASSERT_GT(lower, previous_lower) << b;
    ASSERT_EQ(LatencyHistogram::bucket_of(lower), b);
    ASSERT_EQ(LatencyHistogram::bucket_of(lower - 1), b - 1);
    previous_lower = lower;
  }
  EXPECT_EQ(LatencyHistogram::bucket_of(std::uint64_t{1} << 45), LatencyHistogram::kBuckets - 1);
}

TEST(LatencyHistogram, SmallValuesAreExact) {
  LatencyHistogram h;
  for (int v = 1; v <= 10; ++v) h.record(Duration{v});
  EXPECT_EQ(h.percentile(0.5), Duration{5});
  EXPECT_EQ(h.percentile(1.0), Duration{10});
  EXPECT_EQ(h.min(), Duration{1});
  EXPECT_EQ(h.mean(), Duration{5});
}

TEST(LatencyHistogram, PercentilesWithinBucketResolution) {
  std::mt19937_64 rng(42);
  std::lognormal_distribution<double> dist(13.0, 1.0);  // around 0.4 ms, long tail
  LatencyHistogram h;
  std::vector<std::int64_t> values;
  for (int i = 0; i < 20000; ++i) {
    const auto v = static_cast<std::int64_t>(dist(rng));
    values.push_back(v);
    h.record(Duration{v});
  }
  std::sort(values.begin(), values.end());
  for (double q : {0.5, 0.9, 0.99, 0.999}) {
    const auto exact = static_cast<double>(values[static_cast<std::size_t>(q * static_cast<double>(values.size())) - 1]);
    const auto approx = static_cast<double>(h.percentile(q).count());
    EXPECT_NEAR(approx, exact, exact / 32.0 + 1.0) << q;
  }
  EXPECT_EQ(h.max(), Duration{values.back()});
  EXPECT_EQ(h.min(), Duration{values.front()});
}

TEST(LatencyHistogram, MergeEqualsRecordingEverything) {
  LatencyHistogram a;
  LatencyHistogram b;
  LatencyHistogram all;
  for (int i = 0; i < 1000; ++i) {
    const Duration v{i * 997 % 100000};
    (i % 2 == 0 ? a : b).record(v);
    all.record(v);
  }
  a.merge(b);
  EXPECT_EQ(a.count(), all.count());
  EXPECT_EQ(a.percentile(0.99), all.percentile(0.99));
  EXPECT_EQ(a.max(), all.max());
  EXPECT_EQ(a.mean(), all.mean());
}

TEST(LatencyHistogram, NegativeDurationsCountAsZero) {
  LatencyHistogram h;
  h.record(Duration{-5});
  EXPECT_EQ(h.max(), Duration{0});
  EXPECT_EQ(h.count(), 1u);
}

}  // namespace
}  // namespace s2d::runtime
