#include "s2d/drivers/can/candump.hpp"

#include <cinttypes>
#include <fstream>

namespace s2d::drivers::can {

namespace {

using platform::Errc;
using platform::Status;

constexpr std::uint32_t kErrorFlag = 0x20000000;  // CAN_ERR_FLAG as candump prints it
constexpr char kHex[] = "0123456789ABCDEF";

bool interface_char(char c) noexcept {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '.' ||
         c == '-';
}

bool interface_ok(std::string_view name) noexcept {
  if (name.empty() || name.size() > kMaxInterfaceName) return false;
  for (const char c : name) {
    if (!interface_char(c)) return false;
  }
  return true;
}

int hex_value(char c) noexcept {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

bool parse_digits(std::string_view text, std::int64_t& out) noexcept {
  if (text.empty() || text.size() > 18) return false;  // 18 digits cannot overflow int64
  std::int64_t v = 0;
  for (const char c : text) {
    if (c < '0' || c > '9') return false;
    v = v * 10 + (c - '0');
  }
  out = v;
  return true;
}

platform::Unexpected<Status> refuse(const char* why) { return platform::unexpected(Status(Errc::kCorrupt, why)); }

}  // namespace

platform::Expected<std::size_t> format_candump_line(std::int64_t time_us, std::string_view interface,
                                                    const runtime::CanFrame& frame, std::span<char> out) noexcept {
  if (!runtime::well_formed(frame)) return platform::unexpected(Status(Errc::kInvalidArgument, "frame is not well formed"));
  if (time_us < 0) return platform::unexpected(Status(Errc::kInvalidArgument, "negative time stamp"));
  if (!interface_ok(interface)) return platform::unexpected(Status(Errc::kInvalidArgument, "bad interface name"));
  if (out.size() < kCandumpLineMax) return platform::unexpected(Status(Errc::kCapacityExceeded, "line buffer too small"));
  const auto seconds = static_cast<unsigned long long>(time_us / 1'000'000);
  const auto micros = static_cast<unsigned long long>(time_us % 1'000'000);
  const int head = std::snprintf(out.data(), out.size(), "(%010llu.%06llu) %.*s ", seconds, micros,
                                 static_cast<int>(interface.size()), interface.data());
  if (head < 0) return platform::unexpected(Status(Errc::kInternal, "formatting failed"));
  auto n = static_cast<std::size_t>(head);
  const int id_digits = frame.extended ? 8 : 3;
  for (int d = id_digits - 1; d >= 0; --d) out[n++] = kHex[(frame.id >> (4 * d)) & 0xFU];
  out[n++] = '#';
  for (std::size_t i = 0; i < frame.len; ++i) {
    out[n++] = kHex[frame.data[i] >> 4];
    out[n++] = kHex[frame.data[i] & 0xFU];
  }
  out[n++] = '\n';
  out[n] = '\0';
  return n;
}

platform::Expected<CandumpRecord> parse_candump_line(std::string_view line) {
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.remove_suffix(1);
  // candump -x: " T" / " R" after the frame.
  if (line.size() >= 2 && line[line.size() - 2] == ' ' && (line.back() == 'T' || line.back() == 'R')) {
    line.remove_suffix(2);
  }
  if (line.empty() || line.front() != '(') return refuse("expected '(' and a time stamp");
  const std::size_t close = line.find(')');
  if (close == std::string_view::npos) return refuse("time stamp not closed by ')'");
  const std::string_view stamp = line.substr(1, close - 1);
  const std::size_t dot = stamp.find('.');
  std::int64_t seconds = 0;
  std::int64_t micros = 0;
  if (dot == std::string_view::npos || !parse_digits(stamp.substr(0, dot), seconds) || stamp.size() - dot - 1 != 6 ||
      !parse_digits(stamp.substr(dot + 1), micros)) {
    return refuse("time stamp must be SECONDS.MICROSECONDS with six decimals");
  }
  if (seconds > INT64_MAX / 1'000'000 - 1) return refuse("time stamp too large");
  std::string_view rest = line.substr(close + 1);
  if (rest.empty() || rest.front() != ' ') return refuse("expected a space after the time stamp");
  rest.remove_prefix(1);
  const std::size_t space = rest.find(' ');
  if (space == std::string_view::npos) return refuse("expected 'INTERFACE ID#DATA' after the time stamp");
  const std::string_view interface = rest.substr(0, space);
  if (!interface_ok(interface)) return refuse("bad interface name");
  const std::string_view body = rest.substr(space + 1);
  const std::size_t hash = body.find('#');
  if (hash == std::string_view::npos) return refuse("expected ID#DATA");
  const std::string_view id_text = body.substr(0, hash);
  std::string_view data_text = body.substr(hash + 1);
  if (!data_text.empty() && data_text.front() == '#') return refuse("CAN FD frame (ID##...): not used on this bus");
  if (!data_text.empty() && (data_text.front() == 'R' || data_text.front() == 'r')) return refuse("remote frame: not used on this bus");
  CandumpRecord record;
  record.time_us = seconds * 1'000'000 + micros;
  record.interface = std::string(interface);
  if (id_text.size() != 3 && id_text.size() != 8) return refuse("id must be 3 hex digits (11-bit) or 8 (29-bit)");
  std::uint32_t id = 0;
  for (const char c : id_text) {
    const int h = hex_value(c);
    if (h < 0) return refuse("id is not hexadecimal");
    id = (id << 4) | static_cast<std::uint32_t>(h);
  }
  record.frame.extended = id_text.size() == 8;
  if (record.frame.extended && (id & kErrorFlag) != 0) return refuse("error frame: reported by the driver, not decoded here");
  if (id > (record.frame.extended ? runtime::CanFrame::kMaxExtendedId : runtime::CanFrame::kMaxStandardId)) {
    return refuse("id out of range for its format");
  }
  record.frame.id = id;
  if (data_text.size() % 2 != 0) return refuse("data must be whole bytes (hex pairs)");
  if (data_text.size() / 2 > runtime::CanFrame::kMaxData) return refuse("more than 8 data bytes");
  record.frame.len = static_cast<std::uint8_t>(data_text.size() / 2);
  for (std::size_t i = 0; i < record.frame.len; ++i) {
    const int hi = hex_value(data_text[2 * i]);
    const int lo = hex_value(data_text[2 * i + 1]);
    if (hi < 0 || lo < 0) return refuse("data is not hexadecimal");
    record.frame.data[i] = static_cast<std::uint8_t>((hi << 4) | lo);
  }
  return record;
}

platform::Expected<std::vector<CandumpLine>, platform::InitError> read_candump_file(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) return platform::unexpected(platform::InitError{file.string() + ": cannot open candump log"});
  std::vector<CandumpLine> lines;
  std::string text;
  std::size_t number = 0;
  while (std::getline(in, text)) {
    ++number;
    if (text.empty() || text == "\r") continue;
    CandumpLine entry;
    entry.line_number = number;
    auto parsed = parse_candump_line(text);
    if (parsed) {
      entry.record = std::move(*parsed);
    } else {
      entry.status = parsed.error();
    }
    lines.push_back(std::move(entry));
  }
  return lines;
}

CandumpWriter::~CandumpWriter() { (void)close(); }

platform::Expected<void, platform::InitError> CandumpWriter::open(const std::filesystem::path& file, std::string interface) {
  if (!interface_ok(interface)) return platform::unexpected(platform::InitError{"bad interface name '" + interface + "'"});
  (void)close();
  file_ = std::fopen(file.c_str(), "w");
  if (file_ == nullptr) return platform::unexpected(platform::InitError{file.string() + ": cannot open for writing"});
  interface_ = std::move(interface);
  return {};
}

Status CandumpWriter::write(std::int64_t time_us, const runtime::CanFrame& frame) noexcept {
  if (file_ == nullptr) return Status(Errc::kUnavailable, "candump writer is not open");
  char line[kCandumpLineMax];
  auto n = format_candump_line(time_us, interface_, frame, line);
  if (!n) return n.error();
  if (std::fwrite(line, 1, *n, file_) != *n) return Status(Errc::kIoError, "write to candump log failed");
  ++lines_;
  return Status::ok();
}

Status CandumpWriter::close() noexcept {
  if (file_ == nullptr) return Status::ok();
  const int rc = std::fclose(file_);
  file_ = nullptr;
  return rc == 0 ? Status::ok() : Status(Errc::kIoError, "closing the candump log failed");
}

}  // namespace s2d::drivers::can
