// Two-thread stress of the lock-free hand-over types. Run under ThreadSanitizer in CI (the
// `tsan` preset): a missing or wrong memory order shows up there as a data race report,
// and here as a lost, duplicated, reordered or torn element.

#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

#include "s2d/platform/log.hpp"
#include "s2d/platform/mailbox.hpp"
#include "s2d/platform/spsc_ring.hpp"

namespace s2d::platform {
namespace {

#if defined(__SANITIZE_THREAD__)
constexpr std::uint64_t kItems = 200'000;
#else
constexpr std::uint64_t kItems = 2'000'000;
#endif

// Every field derives from the sequence number, so a torn copy is detectable.
struct Sample {
  std::uint64_t sequence = 0;
  std::array<std::uint64_t, 7> derived{};
  void fill(std::uint64_t s) noexcept {
    sequence = s;
    for (std::size_t i = 0; i < derived.size(); ++i) derived[i] = s * (i + 3) ^ 0x9E3779B97F4A7C15ULL;
  }
  [[nodiscard]] bool consistent() const noexcept {
    for (std::size_t i = 0; i < derived.size(); ++i) {
      if (derived[i] != (sequence * (i + 3) ^ 0x9E3779B97F4A7C15ULL)) return false;
    }
    return true;
  }
};

TEST(SpscRingStress, EveryElementArrivesOnceInOrderAndWhole) {
  auto ring = std::make_unique<SpscRing<Sample, 64>>();
  std::thread producer([&] {
    for (std::uint64_t s = 0; s < kItems;) {
      if (ring->emplace_with([s](Sample& slot) noexcept { slot.fill(s); })) {
        ++s;
      } else {
        std::this_thread::yield();
      }
    }
  });
  std::uint64_t expected = 0;
  std::uint64_t torn = 0;
  while (expected < kItems) {
    const bool got = ring->consume_with([&](Sample& slot) noexcept {
      if (slot.sequence != expected || !slot.consistent()) ++torn;
      ++expected;
    });
    if (!got) std::this_thread::yield();
  }
  producer.join();
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(ring->pushed(), kItems);
  EXPECT_EQ(ring->popped(), kItems);
  EXPECT_EQ(ring->size_approx(), 0u);
  // Overflows are refused pushes that the producer retried; they lose nothing here.
}

TEST(MailboxStress, ReaderOnlySeesWholeValuesInIncreasingOrder) {
  auto box = std::make_unique<Mailbox<Sample>>();
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (std::uint64_t s = 1; s <= kItems; ++s) box->write_with([s](Sample& slot) noexcept { slot.fill(s); });
    done.store(true, std::memory_order_release);
  });
  std::uint64_t last = 0;
  std::uint64_t torn = 0;
  std::uint64_t backwards = 0;
  const auto check = [&] {
    const Sample& v = box->value();
    if (!v.consistent()) ++torn;
    if (v.sequence <= last) ++backwards;
    last = v.sequence;
  };
  while (!done.load(std::memory_order_acquire)) {
    if (box->refresh()) check();
  }
  if (box->refresh()) check();
  writer.join();
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(backwards, 0u);
  EXPECT_EQ(last, kItems);  // the final value is never lost
  // Each write is either read or overwritten by the next one: nothing vanishes uncounted.
  EXPECT_EQ(box->reads() + box->overwritten(), box->writes());
  EXPECT_EQ(box->writes(), kItems);
}

TEST(LoggerStress, ConcurrentProducersAndDrainLoseNothingUncounted) {
  std::atomic<std::uint64_t> delivered{0};
  constexpr int kThreads = 4;
  constexpr int kPerThread = 20'000;
  Logger logger(LogLevel::kInfo, [&](const LogRecord& r) {
    if (r.component[0] == 'w') delivered.fetch_add(1, std::memory_order_relaxed);
  });
  logger.start_drain_thread(std::chrono::microseconds(200));
  std::vector<std::thread> workers;
  for (int t = 0; t < kThreads; ++t) {
    workers.emplace_back([&, t] {
      ASSERT_TRUE(logger.attach_current_thread().is_ok());
      for (int i = 0; i < kPerThread; ++i) logger.log(LogLevel::kInfo, "worker", "thread %d record %d", t, i);
      logger.detach_current_thread();
    });
  }
  for (auto& w : workers) w.join();
  logger.stop_drain_thread();
  EXPECT_EQ(delivered.load() + logger.records_dropped(), static_cast<std::uint64_t>(kThreads) * kPerThread);
}

}  // namespace
}  // namespace s2d::platform
