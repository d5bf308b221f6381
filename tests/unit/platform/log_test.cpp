#include "s2d/platform/log.hpp"

#include <gtest/gtest.h>

#include <string>
#include <thread>
#include <vector>

namespace s2d::platform {
namespace {

using std::chrono::milliseconds;

struct Captured {
  std::vector<LogRecord> records;
  LogSink sink() {
    return [this](const LogRecord& r) { records.push_back(r); };
  }
  std::string text(std::size_t i) const { return records.at(i).text.data(); }
};

struct AttachedThread {
  explicit AttachedThread(Logger& logger) : logger_(logger) { EXPECT_TRUE(logger.attach_current_thread().is_ok()); }
  ~AttachedThread() { logger_.detach_current_thread(); }
  Logger& logger_;
};

TEST(Logger, AttachedThreadWritesToItsRingUntilDrained) {
  Captured out;
  SimClock clock(TimePoint{milliseconds(1500)});
  Logger logger(LogLevel::kDebug, out.sink(), &clock);
  AttachedThread attached(logger);
  logger.log(LogLevel::kInfo, "sense", "sweep %d: %u points", 7, 20285u);
  logger.log(LogLevel::kWarn, "sense", "second");
  EXPECT_TRUE(out.records.empty());  // nothing reaches the sink from the cycle thread
  EXPECT_EQ(logger.drain_now(), 2u);
  ASSERT_EQ(out.records.size(), 2u);
  EXPECT_EQ(out.text(0), "sweep 7: 20285 points");
  EXPECT_STREQ(out.records[0].component.data(), "sense");
  EXPECT_EQ(out.records[0].t_ns, 1'500'000'000);
  EXPECT_EQ(out.records[1].level, LogLevel::kWarn);
}

TEST(Logger, UnattachedThreadWritesDirectly) {
  Captured out;
  Logger logger(LogLevel::kInfo, out.sink());
  logger.log(LogLevel::kError, "init", "config missing");
  ASSERT_EQ(out.records.size(), 1u);
  EXPECT_EQ(out.text(0), "config missing");
  EXPECT_EQ(logger.records_logged(), 1u);
}

TEST(Logger, LevelFilters) {
  Captured out;
  Logger logger(LogLevel::kWarn, out.sink());
  S2D_LOG(logger, LogLevel::kInfo, "x", "hidden");
  S2D_LOG(logger, LogLevel::kError, "x", "shown");
  logger.set_level(LogLevel::kOff);
  S2D_LOG(logger, LogLevel::kError, "x", "hidden too");
  ASSERT_EQ(out.records.size(), 1u);
  EXPECT_EQ(out.text(0), "shown");
}

TEST(Logger, FullChannelDropsNewestAndReportsTheCount) {
  Captured out;
  Logger logger(LogLevel::kInfo, out.sink());
  AttachedThread attached(logger);
  const std::size_t extra = 10;
  for (std::size_t i = 0; i < Logger::kChannelCapacity + extra; ++i) {
    logger.log(LogLevel::kInfo, "burst", "%zu", i);
  }
  EXPECT_EQ(logger.records_dropped(), extra);
  logger.drain_now();
  ASSERT_EQ(out.records.size(), Logger::kChannelCapacity + 1);
  EXPECT_EQ(out.text(0), "0");
  EXPECT_EQ(out.text(Logger::kChannelCapacity - 1), std::to_string(Logger::kChannelCapacity - 1));
  EXPECT_EQ(out.text(Logger::kChannelCapacity), "10 records dropped: channel full");
  EXPECT_EQ(out.records.back().level, LogLevel::kWarn);
  logger.drain_now();
  EXPECT_EQ(out.records.size(), Logger::kChannelCapacity + 1);  // each drop is reported once
}

TEST(Logger, LongMessagesAndComponentsAreTruncatedNotOverrun) {
  Captured out;
  Logger logger(LogLevel::kInfo, out.sink());
  const std::string long_text(1000, 'a');
  logger.log(LogLevel::kInfo, "a-component-name-longer-than-sixteen", "%s", long_text.c_str());
  ASSERT_EQ(out.records.size(), 1u);
  EXPECT_EQ(out.text(0).size(), out.records[0].text.size() - 1);
  EXPECT_EQ(std::string(out.records[0].component.data()).size(), out.records[0].component.size() - 1);
}

TEST(Logger, ChannelsAreAFixedResource) {
  Logger logger(LogLevel::kInfo, [](const LogRecord&) {});
  std::vector<std::thread> threads;
  std::atomic<int> attached{0};
  std::atomic<int> refused{0};
  std::atomic<bool> release{false};
  for (std::size_t i = 0; i < Logger::kChannels + 2; ++i) {
    threads.emplace_back([&] {
      if (logger.attach_current_thread().is_ok()) {
        attached.fetch_add(1);
      } else {
        refused.fetch_add(1);
      }
      while (!release.load()) std::this_thread::yield();
      logger.detach_current_thread();
    });
  }
  while (attached.load() + refused.load() < static_cast<int>(Logger::kChannels + 2)) std::this_thread::yield();
  release.store(true);
  for (auto& t : threads) t.join();
  EXPECT_EQ(attached.load(), static_cast<int>(Logger::kChannels));
  EXPECT_EQ(refused.load(), 2);
  // Detached channels are free again.
  EXPECT_TRUE(logger.attach_current_thread().is_ok());
  logger.detach_current_thread();
}

TEST(Logger, DrainThreadDeliversEverything) {
  Captured out;
  std::mutex m;
  std::size_t delivered = 0;
  {
    Logger logger(LogLevel::kInfo, [&](const LogRecord&) {
      std::lock_guard lock(m);
      ++delivered;
    });
    logger.start_drain_thread(milliseconds(1));
    AttachedThread attached(logger);
    for (int i = 0; i < 100; ++i) logger.log(LogLevel::kInfo, "t", "%d", i);
    logger.stop_drain_thread();
    EXPECT_EQ(logger.records_dropped(), 0u);
  }
  EXPECT_EQ(delivered, 100u);
}

TEST(RateLimiter, LetsOneThroughPerIntervalAndCountsTheRest) {
  RateLimiter limiter(milliseconds(1000));
  std::uint32_t suppressed = 99;
  EXPECT_TRUE(limiter.allow(TimePoint{milliseconds(0)}, suppressed));
  EXPECT_EQ(suppressed, 0u);
  for (int i = 1; i < 10; ++i) EXPECT_FALSE(limiter.allow(TimePoint{milliseconds(100 * i)}, suppressed));
  EXPECT_TRUE(limiter.allow(TimePoint{milliseconds(1000)}, suppressed));
  EXPECT_EQ(suppressed, 9u);
  EXPECT_FALSE(limiter.allow(TimePoint{milliseconds(1999)}, suppressed));
}

TEST(Logger, RateLimitedMacroReportsSuppressedCount) {
  Captured out;
  SimClock clock;
  Logger logger(LogLevel::kInfo, out.sink(), &clock);
  for (int i = 0; i < 30; ++i) {
    S2D_LOG_EVERY(logger, milliseconds(1000), LogLevel::kWarn, "v2x", "late message from %d", 3);
    clock.advance(milliseconds(100));
  }
  // t = 0, 1.0 and 2.0 s pass; 9 in each interval after the first are held back.
  ASSERT_EQ(out.records.size(), 3u);
  EXPECT_EQ(out.records[0].suppressed, 0u);
  EXPECT_EQ(out.records[1].suppressed, 9u);
  EXPECT_EQ(out.records[2].suppressed, 9u);
  char line[320];
  format_log_line(out.records[1], line, sizeof line);
  EXPECT_STREQ(line, "    1.000000 W [v2x] late message from 3 (+9 similar suppressed)");
}

TEST(LogLevel, ParsesNames) {
  EXPECT_EQ(*parse_log_level("warn"), LogLevel::kWarn);
  EXPECT_EQ(*parse_log_level("debug"), LogLevel::kDebug);
  EXPECT_FALSE(parse_log_level("loud").has_value());
}

}  // namespace
}  // namespace s2d::platform
