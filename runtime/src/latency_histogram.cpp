#include "s2d/runtime/latency_histogram.hpp"

#include <algorithm>
#include <bit>
#include <cmath>

namespace s2d::runtime {

std::size_t LatencyHistogram::bucket_of(std::uint64_t ns) noexcept {
  if (ns < kSubBuckets) return static_cast<std::size_t>(ns);
  if ((ns >> kMaxValueBits) != 0) return kBuckets - 1;  // beyond the range: the last bucket
  const int msb = 63 - std::countl_zero(ns);
  const int shift = msb - kSubBucketBits;
  const std::uint64_t sub = (ns >> shift) - kSubBuckets;  // in [0, 32)
  return kSubBuckets * static_cast<std::size_t>(shift + 1) + static_cast<std::size_t>(sub);
}

std::uint64_t LatencyHistogram::bucket_lower_bound(std::size_t bucket) noexcept {
  if (bucket < kSubBuckets) return bucket;
  const std::size_t shift = bucket / kSubBuckets - 1;
  const std::size_t sub = bucket % kSubBuckets;
  return static_cast<std::uint64_t>(kSubBuckets + sub) << shift;
}

void LatencyHistogram::record(platform::Duration value) noexcept {
  const std::int64_t ns = std::max<std::int64_t>(0, value.count());
  counts_[bucket_of(static_cast<std::uint64_t>(ns))] += 1;
  count_ += 1;
  sum_ns_ += ns;
  min_ns_ = std::min(min_ns_, ns);
  max_ns_ = std::max(max_ns_, ns);
}

void LatencyHistogram::merge(const LatencyHistogram& other) noexcept {
  for (std::size_t i = 0; i < kBuckets; ++i) counts_[i] += other.counts_[i];
  count_ += other.count_;
  sum_ns_ += other.sum_ns_;
  min_ns_ = std::min(min_ns_, other.min_ns_);
  max_ns_ = std::max(max_ns_, other.max_ns_);
}

platform::Duration LatencyHistogram::mean() const noexcept {
  return platform::Duration{count_ == 0 ? 0 : sum_ns_ / static_cast<std::int64_t>(count_)};
}

platform::Duration LatencyHistogram::percentile(double q) const noexcept {
  if (count_ == 0) return platform::Duration{0};
  const double clamped = std::clamp(q, 0.0, 1.0);
  const auto rank = std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::ceil(clamped * static_cast<double>(count_))));
  std::uint64_t seen = 0;
  for (std::size_t b = 0; b < kBuckets; ++b) {
    seen += counts_[b];
    if (seen >= rank) {
      const std::uint64_t lower = bucket_lower_bound(b);
      const std::uint64_t upper = b + 1 < kBuckets ? bucket_lower_bound(b + 1) : lower;
      const auto mid = static_cast<std::int64_t>(lower + (upper - lower) / 2);
      return platform::Duration{std::clamp(mid, min_ns_, max_ns_)};
    }
  }
  return max();
}

}  // namespace s2d::runtime
