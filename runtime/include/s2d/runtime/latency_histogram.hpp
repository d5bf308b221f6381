#pragma once
// Fixed-size latency histogram for the cycle path: recording is a few integer operations
// and never allocates, so every stage of every cycle can be recorded for the whole run.
// Log-linear buckets (HDR-histogram style): values below 32 ns are exact, above that each
// power of two is split into 32 buckets, so a percentile is within 1/32 (3.1 %) of the
// true value up to 2^40 ns (18 minutes). Min, max, count and sum are exact.

#include <array>
#include <cstdint>

#include "s2d/platform/clock.hpp"

namespace s2d::runtime {

class LatencyHistogram {
 public:
  static constexpr int kSubBucketBits = 5;
  static constexpr int kMaxValueBits = 40;
  static constexpr std::size_t kSubBuckets = std::size_t{1} << kSubBucketBits;
  static constexpr std::size_t kBuckets = kSubBuckets * (kMaxValueBits - kSubBucketBits + 1);

  void record(platform::Duration value) noexcept;
  void merge(const LatencyHistogram& other) noexcept;
  void reset() noexcept { *this = LatencyHistogram(); }

  [[nodiscard]] std::uint64_t count() const noexcept { return count_; }
  [[nodiscard]] platform::Duration min() const noexcept { return platform::Duration{count_ ? min_ns_ : 0}; }
  [[nodiscard]] platform::Duration max() const noexcept { return platform::Duration{max_ns_}; }
  [[nodiscard]] platform::Duration mean() const noexcept;
  // q in [0, 1]: the smallest recorded value v such that at least q of all values are <= v,
  // to within the bucket resolution (the bucket's midpoint, clamped to [min, max]).
  [[nodiscard]] platform::Duration percentile(double q) const noexcept;

  // Exposed for tests of the bucket layout.
  [[nodiscard]] static std::size_t bucket_of(std::uint64_t ns) noexcept;
  [[nodiscard]] static std::uint64_t bucket_lower_bound(std::size_t bucket) noexcept;

 private:
  std::array<std::uint32_t, kBuckets> counts_{};
  std::uint64_t count_ = 0;
  std::int64_t min_ns_ = INT64_MAX;
  std::int64_t max_ns_ = 0;
  std::int64_t sum_ns_ = 0;
};

}  // namespace s2d::runtime
