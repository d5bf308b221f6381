#include "s2d/platform/log.hpp"

#include <cstdio>
#include <cstring>

namespace s2d::platform {

namespace {

// The channel this thread writes to, and the logger it belongs to. Plain pointers in static
// TLS: reading them costs a few instructions and never allocates.
struct ThreadChannel {
  const void* owner = nullptr;
  void* channel = nullptr;
};
thread_local ThreadChannel tl_channel;

char level_letter(LogLevel level) noexcept {
  switch (level) {
    case LogLevel::kDebug: return 'D';
    case LogLevel::kInfo: return 'I';
    case LogLevel::kWarn: return 'W';
    case LogLevel::kError: return 'E';
    case LogLevel::kOff: return '-';
  }
  return '?';
}

template <std::size_t N>
void copy_truncated(std::array<char, N>& out, const char* text) noexcept {
  std::size_t i = 0;
  if (text != nullptr) {
    for (; i + 1 < N && text[i] != '\0'; ++i) out[i] = text[i];
  }
  out[i] = '\0';
}

}  // namespace

const char* log_level_name(LogLevel level) noexcept {
  switch (level) {
    case LogLevel::kDebug: return "debug";
    case LogLevel::kInfo: return "info";
    case LogLevel::kWarn: return "warn";
    case LogLevel::kError: return "error";
    case LogLevel::kOff: return "off";
  }
  return "unknown";
}

Expected<LogLevel> parse_log_level(const char* text) noexcept {
  for (LogLevel level : {LogLevel::kDebug, LogLevel::kInfo, LogLevel::kWarn, LogLevel::kError, LogLevel::kOff}) {
    if (std::strcmp(text, log_level_name(level)) == 0) return level;
  }
  return unexpected(Status(Errc::kInvalidArgument, "log level must be one of debug, info, warn, error, off"));
}

bool RateLimiter::allow(TimePoint now, std::uint32_t& suppressed) noexcept {
  const std::int64_t now_ns = now.time_since_epoch().count();
  // relaxed throughout: the limiter orders nothing but itself; a race between two threads
  // at the same call site lets exactly one of them through (the compare-exchange).
  std::int64_t last = last_ns_.load(std::memory_order_relaxed);
  const bool quiet_long_enough = last == INT64_MIN || now_ns - last >= interval_ns_;
  if (!quiet_long_enough || !last_ns_.compare_exchange_strong(last, now_ns, std::memory_order_relaxed)) {
    held_back_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  suppressed = held_back_.exchange(0, std::memory_order_relaxed);
  return true;
}

void format_log_line(const LogRecord& record, char* out, std::size_t size) noexcept {
  const double seconds = static_cast<double>(record.t_ns) * 1e-9;
  if (record.suppressed > 0) {
    std::snprintf(out, size, "%12.6f %c [%s] %s (+%u similar suppressed)", seconds, level_letter(record.level),
                  record.component.data(), record.text.data(), record.suppressed);
  } else {
    std::snprintf(out, size, "%12.6f %c [%s] %s", seconds, level_letter(record.level), record.component.data(),
                  record.text.data());
  }
}

LogSink stderr_sink() {
  return [](const LogRecord& record) {
    char line[320];
    format_log_line(record, line, sizeof line);
    std::fprintf(stderr, "%s\n", line);
  };
}

Logger::Logger(LogLevel level, LogSink sink, const Clock* clock)
    : level_(level), sink_(std::move(sink)), clock_(clock != nullptr ? clock : &steady_) {}

Logger::~Logger() {
  stop_drain_thread();
  drain_now();
}

Status Logger::attach_current_thread() noexcept {
  if (current_thread_attached()) return Status::ok();
  for (Channel& channel : channels_) {
    bool expected = false;
    // acq_rel: acquire sees the previous owner's last pushes as done (its release in
    // detach); the ring's own indices order the records themselves.
    if (channel.in_use.compare_exchange_strong(expected, true, std::memory_order_acq_rel)) {
      tl_channel = {this, &channel};
      return Status::ok();
    }
  }
  return Status(Errc::kCapacityExceeded, "log: all channels are attached to other threads");
}

void Logger::detach_current_thread() noexcept {
  Channel* channel = current_channel();
  if (channel == nullptr) return;
  tl_channel = {};
  channel->in_use.store(false, std::memory_order_release);
}

bool Logger::current_thread_attached() const noexcept { return current_channel() != nullptr; }

Logger::Channel* Logger::current_channel() const noexcept {
  return tl_channel.owner == this ? static_cast<Channel*>(tl_channel.channel) : nullptr;
}

void Logger::log(LogLevel level, const char* component, const char* format, ...) noexcept {
  va_list args;
  va_start(args, format);
  vlog(0, level, component, format, args);
  va_end(args);
}

void Logger::log_suppressed(std::uint32_t suppressed, LogLevel level, const char* component, const char* format,
                            ...) noexcept {
  va_list args;
  va_start(args, format);
  vlog(suppressed, level, component, format, args);
  va_end(args);
}

void Logger::fill(LogRecord& record, std::uint32_t suppressed, LogLevel level, const char* component,
                  const char* format, va_list args) const noexcept {
  record.t_ns = clock_->now().time_since_epoch().count();
  record.suppressed = suppressed;
  record.level = level;
  copy_truncated(record.component, component);
  std::vsnprintf(record.text.data(), record.text.size(), format, args);
}

void Logger::vlog(std::uint32_t suppressed, LogLevel level, const char* component, const char* format,
                  va_list args) noexcept {
  if (!enabled(level)) return;
  if (Channel* channel = current_channel()) {
    (void)channel->ring.emplace_with(
        [&](LogRecord& slot) noexcept { fill(slot, suppressed, level, component, format, args); });
    return;
  }
  LogRecord record;
  fill(record, suppressed, level, component, format, args);
  std::lock_guard lock(sink_mutex_);
  direct_records_.fetch_add(1, std::memory_order_relaxed);
  try {
    sink_(record);
  } catch (...) {
    // A failing sink must not take the logging thread down; nothing better to do here.
  }
}

std::size_t Logger::drain_locked() {
  std::size_t written = 0;
  for (Channel& channel : channels_) {
    while (channel.ring.consume_with([&](LogRecord& record) noexcept {
      try {
        sink_(record);
      } catch (...) {
      }
    })) {
      ++written;
    }
    const std::uint64_t drops = channel.ring.overflows();
    if (drops > channel.reported_drops) {
      LogRecord notice;
      notice.t_ns = clock_->now().time_since_epoch().count();
      notice.level = LogLevel::kWarn;
      copy_truncated(notice.component, "log");
      std::snprintf(notice.text.data(), notice.text.size(), "%llu records dropped: channel full",
                    static_cast<unsigned long long>(drops - channel.reported_drops));
      channel.reported_drops = drops;
      sink_(notice);
    }
  }
  return written;
}

std::size_t Logger::drain_now() {
  std::lock_guard lock(sink_mutex_);
  return drain_locked();
}

void Logger::start_drain_thread(Duration poll) {
  if (drain_running_.exchange(true)) return;
  drain_thread_ = std::thread([this, poll] {
    SteadyClock clock;
    while (drain_running_.load(std::memory_order_acquire)) {
      drain_now();
      clock.sleep_until(clock.now() + poll);
    }
  });
}

void Logger::stop_drain_thread() {
  if (!drain_running_.exchange(false)) return;
  if (drain_thread_.joinable()) drain_thread_.join();
  drain_now();
}

std::uint64_t Logger::records_dropped() const noexcept {
  std::uint64_t total = 0;
  for (const Channel& channel : channels_) total += channel.ring.overflows();
  return total;
}

std::uint64_t Logger::records_logged() const noexcept {
  std::uint64_t total = direct_records_.load(std::memory_order_relaxed);
  for (const Channel& channel : channels_) total += channel.ring.pushed();
  return total;
}

}  // namespace s2d::platform
