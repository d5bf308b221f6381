#pragma once
// The candump log format of can-utils (`candump -L`, `candump -l`, read by canplayer and
// by python-can's CanutilsLogReader):
//
//   (0000001234.567890) vcan0 123#DEADBEEF
//
// seconds with exactly six decimals in parentheses (candump pads the seconds to 10 digits;
// readers accept any number), the interface name, the id as 3 hex digits for an 11-bit
// frame or 8 for a 29-bit one, '#', and the data bytes as hex pairs (none for an empty
// frame). candump -x appends " T" or " R" (transmitted / received): accepted and ignored.
// Remote frames (`123#R`), CAN FD (`123##1...`) and error frames (id with the 0x20000000
// error flag) are refused with a reason: the actuation bus carries none of them.
//
// Formatting writes into a caller's buffer without allocating (usable from a recorder
// thread); reading files is a start-up / tool operation and allocates.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "s2d/platform/status.hpp"
#include "s2d/runtime/ports/actuator_bus.hpp"

namespace s2d::drivers::can {

// Longest line the writer produces: "(" 20 digits "." 6 ") " 15 ") 8-digit id # 16 hex \n".
inline constexpr std::size_t kCandumpLineMax = 96;
inline constexpr std::size_t kMaxInterfaceName = 15;  // IFNAMSIZ - 1

struct CandumpRecord {
  std::int64_t time_us = 0;  // microseconds on the log's clock
  std::string interface;
  runtime::CanFrame frame;
};

// Formats one line, with '\n' and a terminating NUL, into `out`. Returns the length without
// the NUL. Refuses a frame that is not well_formed, a negative time, an empty or too long
// interface name, or one with characters outside [A-Za-z0-9_.-], and a too small buffer.
[[nodiscard]] platform::Expected<std::size_t> format_candump_line(std::int64_t time_us, std::string_view interface,
                                                                  const runtime::CanFrame& frame,
                                                                  std::span<char> out) noexcept;

// Parses one line (a trailing '\n' or "\r\n" is allowed).
[[nodiscard]] platform::Expected<CandumpRecord> parse_candump_line(std::string_view line);

// One parsed line of a file: the record, or why the line was refused.
struct CandumpLine {
  std::size_t line_number = 0;  // 1-based
  platform::Status status;      // ok, or the reason
  CandumpRecord record;         // meaningful when status is ok
};

// Reads a whole log. Empty lines are skipped; every other line gives one entry, so a bad
// line is reported where it is and the rest is still read. Fails only if the file cannot
// be opened.
[[nodiscard]] platform::Expected<std::vector<CandumpLine>, platform::InitError> read_candump_file(
    const std::filesystem::path& file);

// Appends lines to a file (a recording). Not for the cycle path: it does file I/O.
class CandumpWriter {
 public:
  CandumpWriter() = default;
  CandumpWriter(const CandumpWriter&) = delete;
  CandumpWriter& operator=(const CandumpWriter&) = delete;
  ~CandumpWriter();

  [[nodiscard]] platform::Expected<void, platform::InitError> open(const std::filesystem::path& file,
                                                                   std::string interface);
  [[nodiscard]] platform::Status write(std::int64_t time_us, const runtime::CanFrame& frame) noexcept;
  [[nodiscard]] platform::Status close() noexcept;
  [[nodiscard]] std::uint64_t lines_written() const noexcept { return lines_; }

 private:
  std::FILE* file_ = nullptr;
  std::string interface_;
  std::uint64_t lines_ = 0;
};

}  // namespace s2d::drivers::can
