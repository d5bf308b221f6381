#pragma once
// Logging that a real-time thread can afford. A thread that attaches gets a channel of its
// own (an SPSC ring of fixed-size records); log() formats into the ring slot with
// vsnprintf and returns, never allocating, locking or writing to a file. A non-real-time
// drain thread empties the channels into the sink. A full channel drops the new record and
// counts it; the drain reports the count, so loss is visible.
//
// A thread that has not attached (tools, init code, helper threads) writes through the
// sink directly under a mutex: correct, but blocking, so never on the cycle path.

#include <array>
#include <atomic>
#include <cstdarg>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>

#include "s2d/platform/clock.hpp"
#include "s2d/platform/spsc_ring.hpp"
#include "s2d/platform/status.hpp"

namespace s2d::platform {

enum class LogLevel : std::uint8_t { kDebug = 0, kInfo, kWarn, kError, kOff };

[[nodiscard]] const char* log_level_name(LogLevel level) noexcept;
// Parses "debug", "info", "warn", "error", "off".
[[nodiscard]] Expected<LogLevel> parse_log_level(const char* text) noexcept;

struct LogRecord {
  std::int64_t t_ns = 0;
  std::uint32_t suppressed = 0;  // similar records dropped by a rate limiter before this one
  LogLevel level = LogLevel::kInfo;
  std::array<char, 16> component{};
  std::array<char, 200> text{};
};

// One per call site: lets a repeated message through at most once per interval and counts
// what it held back, so the next message that passes can say how many were suppressed.
// constexpr-constructible so a function-local static needs no guarded initialisation.
class RateLimiter {
 public:
  constexpr explicit RateLimiter(Duration interval) noexcept : interval_ns_(interval.count()) {}

  // True if a record may be emitted at `now`; then `suppressed` is set to the count held back.
  [[nodiscard]] bool allow(TimePoint now, std::uint32_t& suppressed) noexcept;

 private:
  std::int64_t interval_ns_;
  std::atomic<std::int64_t> last_ns_{INT64_MIN};
  std::atomic<std::uint32_t> held_back_{0};
};

using LogSink = std::function<void(const LogRecord&)>;

// Writes "  12.345678 W [component] text" lines to stderr.
[[nodiscard]] LogSink stderr_sink();
void format_log_line(const LogRecord& record, char* out, std::size_t size) noexcept;

class Logger {
 public:
  static constexpr std::size_t kChannels = 8;
  static constexpr std::size_t kChannelCapacity = 256;

  explicit Logger(LogLevel level = LogLevel::kInfo, LogSink sink = stderr_sink(), const Clock* clock = nullptr);
  Logger(const Logger&) = delete;
  Logger& operator=(const Logger&) = delete;
  ~Logger();

  void set_level(LogLevel level) noexcept { level_.store(level, std::memory_order_relaxed); }
  [[nodiscard]] bool enabled(LogLevel level) const noexcept {
    return level >= level_.load(std::memory_order_relaxed) && level != LogLevel::kOff;
  }
  [[nodiscard]] TimePoint now() const noexcept { return clock_->now(); }

  // Gives the calling thread a channel of its own (call at thread start, not in the cycle).
  [[nodiscard]] Status attach_current_thread() noexcept;
  void detach_current_thread() noexcept;
  [[nodiscard]] bool current_thread_attached() const noexcept;

  void log(LogLevel level, const char* component, const char* format, ...) noexcept
      __attribute__((format(printf, 4, 5)));
  void log_suppressed(std::uint32_t suppressed, LogLevel level, const char* component, const char* format,
                      ...) noexcept __attribute__((format(printf, 5, 6)));

  // Starts the non-real-time thread that empties the channels every `poll` interval.
  void start_drain_thread(Duration poll = std::chrono::milliseconds(20));
  // Stops it after a last full drain.
  void stop_drain_thread();
  // Empties the channels from the calling (non-real-time) thread; returns records written.
  std::size_t drain_now();

  [[nodiscard]] std::uint64_t records_dropped() const noexcept;
  [[nodiscard]] std::uint64_t records_logged() const noexcept;

 private:
  struct Channel {
    SpscRing<LogRecord, kChannelCapacity> ring;
    std::atomic<bool> in_use{false};
    std::uint64_t reported_drops = 0;  // drain side: drops already announced
  };

  void vlog(std::uint32_t suppressed, LogLevel level, const char* component, const char* format,
            va_list args) noexcept;
  void fill(LogRecord& record, std::uint32_t suppressed, LogLevel level, const char* component,
            const char* format, va_list args) const noexcept;
  Channel* current_channel() const noexcept;
  std::size_t drain_locked();

  std::atomic<LogLevel> level_;
  LogSink sink_;
  SteadyClock steady_;
  const Clock* clock_;
  std::array<Channel, kChannels> channels_;
  std::atomic<std::uint64_t> direct_records_{0};
  std::mutex sink_mutex_;              // consumer side of every channel, and the direct path
  std::atomic<bool> drain_running_{false};
  std::thread drain_thread_;
};

}  // namespace s2d::platform

// Formats only when the level is enabled.
#define S2D_LOG(logger, level, component, ...)                           \
  do {                                                                   \
    if ((logger).enabled(level)) (logger).log(level, component, __VA_ARGS__); \
  } while (0)

// Like S2D_LOG, but at most once per `interval` for this call site.
#define S2D_LOG_EVERY(logger, interval, level, component, ...)                              \
  do {                                                                                     \
    static ::s2d::platform::RateLimiter s2d_log_limiter_{interval};                         \
    std::uint32_t s2d_log_suppressed_ = 0;                                                 \
    if ((logger).enabled(level) && s2d_log_limiter_.allow((logger).now(), s2d_log_suppressed_)) \
      (logger).log_suppressed(s2d_log_suppressed_, level, component, __VA_ARGS__);          \
  } while (0)
