// The FMA loop is compiled per target with Highway and dispatched to the best one the CPU
// has: 24 independent accumulators cover the FMA latency x throughput of current cores
// (4 cycles x 2 pipes = 8 needed), so the loop runs at the FMA units' rate.

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "bench/machine_limits.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "bench/machine_limits.hpp"

#ifndef S2D_MACHINE_LIMITS_ONCE
#define S2D_MACHINE_LIMITS_ONCE
#include <hwy/targets.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <vector>

#include "s2d/platform/arena.hpp"
#endif

HWY_BEFORE_NAMESPACE();
namespace s2d::tools::bench {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// Returns the flops done (so the compiler keeps the work) via `sink`.
double FmaLoop(std::int64_t iterations, float* sink) {
  const hn::ScalableTag<float> d;
  constexpr int kChains = 24;
  hn::Vec<decltype(d)> acc[kChains];
  for (int i = 0; i < kChains; ++i) acc[i] = hn::Set(d, static_cast<float>(i) * 1e-3F);
  const auto m = hn::Set(d, 0.999999F);
  const auto c = hn::Set(d, 1e-6F);
  for (std::int64_t k = 0; k < iterations; ++k) {
#pragma GCC unroll 24
    for (int i = 0; i < kChains; ++i) acc[i] = hn::MulAdd(acc[i], m, c);
  }
  auto total = acc[0];
  for (int i = 1; i < kChains; ++i) total = hn::Add(total, acc[i]);
  *sink = hn::GetLane(total);
  return 2.0 * kChains * static_cast<double>(hn::Lanes(d)) * static_cast<double>(iterations);
}

// A STREAM-style copy: vector loads, non-temporal stores (no read for ownership of the
// destination), as the memory-bound kernels write their large outputs.
void StreamCopy(const float* from, float* to, std::size_t n) {
  const hn::ScalableTag<float> d;
  const std::size_t lanes = hn::Lanes(d);
  for (std::size_t i = 0; i + 4 * lanes <= n; i += 4 * lanes) {
    const auto a = hn::Load(d, from + i), b = hn::Load(d, from + i + lanes), c = hn::Load(d, from + i + 2 * lanes),
               e = hn::Load(d, from + i + 3 * lanes);
    hn::Stream(a, d, to + i);
    hn::Stream(b, d, to + i + lanes);
    hn::Stream(c, d, to + i + 2 * lanes);
    hn::Stream(e, d, to + i + 3 * lanes);
  }
}

// out = sum of `count` inputs, streaming: the least any kernel that reads those maps and
// writes one can do, and so the floor of a memory-bound kernel with that access pattern.
void StreamSum(const float* const* inputs, int count, float* out, std::size_t n) {
  const hn::ScalableTag<float> d;
  const std::size_t lanes = hn::Lanes(d);
  for (std::size_t i = 0; i + lanes <= n; i += lanes) {
    auto s = hn::LoadU(d, inputs[0] + i);
    for (int j = 1; j < count; ++j) s = hn::Add(s, hn::LoadU(d, inputs[j] + i));
    hn::Stream(s, d, out + i);
  }
}

// NOLINTNEXTLINE(google-readability-namespace-comments)
}  // namespace HWY_NAMESPACE
}  // namespace s2d::tools::bench
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace s2d::tools::bench {
HWY_EXPORT(FmaLoop);
HWY_EXPORT(StreamCopy);
HWY_EXPORT(StreamSum);

void stream_sum(const float* const* inputs, int count, float* out, std::size_t n) {
  HWY_DYNAMIC_DISPATCH(StreamSum)(inputs, count, out, n);
}

namespace {

using Clock = std::chrono::steady_clock;

// Runs `work(thread)` on `threads` threads started together; returns the wall time.
template <class Work>
double run_threads(int threads, Work work) {
  std::vector<std::thread> pool;
  std::atomic<int> ready{0};
  std::atomic<bool> go{false};
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&, t] {
      ready.fetch_add(1);
      while (!go.load()) {
      }
      work(t);
    });
  }
  while (ready.load() < threads) {
  }
  const auto start = Clock::now();
  go.store(true);
  for (auto& th : pool) th.join();
  return std::chrono::duration<double>(Clock::now() - start).count();
}

double best_of(int repetitions, auto measure) {
  double best = 0.0;
  for (int r = 0; r < repetitions; ++r) best = std::max(best, measure());
  return best;
}

}  // namespace

MachineLimits measure_machine_limits(int threads) {
  MachineLimits limits;
  limits.threads = threads;
  // The best target both compiled here and supported: the one HWY_DYNAMIC_DISPATCH runs.
  const std::int64_t usable = hwy::SupportedTargets() & HWY_TARGETS;
  limits.fma_target = hwy::TargetName(usable & -usable);
  constexpr std::int64_t kIterations = 20'000'000;
  std::vector<float> sinks(static_cast<std::size_t>(threads));
  limits.fma_gflops = best_of(3, [&] {
    std::vector<double> flops(static_cast<std::size_t>(threads));
    const double seconds = run_threads(threads, [&](int t) {
      flops[static_cast<std::size_t>(t)] = HWY_DYNAMIC_DISPATCH(FmaLoop)(kIterations, &sinks[static_cast<std::size_t>(t)]);
    });
    double total = 0.0;
    for (double f : flops) total += f;
    return total / seconds * 1e-9;
  });
  // 256 MiB per thread: far beyond any cache, so this is DRAM bandwidth. The better of
  // libc's memcpy and a streaming vector copy: the limit is what the machine can do.
  // The buffers come from a platform::Arena, as the kernels' maps do, so the limit is
  // measured on the same (huge) pages they run on.
  constexpr std::size_t kBytes = std::size_t{256} << 20;
  constexpr std::size_t kFloats = kBytes / sizeof(float);
  auto arena = platform::Arena::create(2 * kBytes * static_cast<std::size_t>(threads) + 4096);
  if (!arena) {
    std::fprintf(stderr, "bench: %s\n", arena.error().message.c_str());
    std::exit(1);
  }
  std::vector<float*> from, to;
  for (int t = 0; t < threads; ++t) {
    from.push_back(arena->allocate_array<float>(kFloats).data());
    to.push_back(arena->allocate_array<float>(kFloats).data());
    std::memset(from.back(), 1, kBytes);
    std::memset(to.back(), 2, kBytes);
  }
  const auto copy_rate = [&](bool streaming) {
    return best_of(3, [&] {
      const double seconds = run_threads(threads, [&](int t) {
        const auto i = static_cast<std::size_t>(t);
        if (streaming) {
          HWY_DYNAMIC_DISPATCH(StreamCopy)(from[i], to[i], kFloats);
        } else {
          std::memcpy(to[i], from[i], kBytes);
        }
      });
      return 2.0 * static_cast<double>(kBytes) * threads / seconds * 1e-9;
    });
  };
  limits.copy_gbps = std::max(copy_rate(false), copy_rate(true));
  return limits;
}

}  // namespace s2d::tools::bench
#endif
