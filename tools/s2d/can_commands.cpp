#include "s2d/can_commands.hpp"

#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>
#include <variant>

#include "cli/arg_parser.hpp"
#include "s2d/command_support.hpp"
#include "s2d/drivers/can/candump.hpp"
#include "s2d/drivers/can/codec.hpp"

namespace s2d::tools {

namespace {

using namespace s2d::drivers::can;


void print_line(std::int64_t time_us, const std::string& interface, const CanFrame& frame) {
  std::array<char, kCandumpLineMax> line{};
  auto n = format_candump_line(time_us, interface, frame, line);
  if (n) std::fwrite(line.data(), 1, *n, stdout);
}

std::string describe(const DecodedMessage& message) {
  char text[160];
  if (const auto* lon = std::get_if<LongitudinalCommandMsg>(&message)) {
    std::snprintf(text, sizeof text, "S2D_LongitudinalCmd counter=%u mode=%s throttle=%.4f brake=%.4f",
                  unsigned{lon->counter}, command_mode_name(lon->mode), lon->throttle, lon->brake);
  } else if (const auto* st = std::get_if<SteeringCommandMsg>(&message)) {
    std::snprintf(text, sizeof text, "S2D_SteeringCmd counter=%u mode=%s steer=%+.4f", unsigned{st->counter},
                  command_mode_name(st->mode), st->steer);
  } else {
    const auto& s = std::get<RuntimeStatusMsg>(message);
    std::snprintf(text, sizeof text, "S2D_RuntimeStatus counter=%u mode=%s flags=0x%02X cycle=%u deadline_misses=%u",
                  unsigned{s.counter}, runtime_mode_name(s.mode), unsigned{s.flags}, unsigned{s.cycle_counter},
                  unsigned{s.deadline_misses});
  }
  return text;
}

std::uint8_t counter_of(const DecodedMessage& message) {
  return std::visit([](const auto& m) { return m.counter; }, message);
}

}  // namespace

int can_encode(int argc, const char* const* argv) {
  const char* program = "s2d can encode";
  std::string steer_text = "0", throttle_text = "0", brake_text = "0", time_text = "0", interface = "vcan0";
  std::string mode_name = "engaged";
  std::uint64_t counter = 0;
  ArgParser parser(program,
                   "Encodes one command tick (longitudinal 0x120 and steering 0x121 frames, same counter) with the\n"
                   "project's DBC and prints the frames in candump -L format. Values outside the DBC ranges are\n"
                   "refused, never clamped. Steer is a fraction of full lock, POSITIVE = LEFT.");
  parser.text("steer", "X", "steering in [-1, 1], positive left (default 0)", &steer_text);
  parser.text("throttle", "Y", "throttle in [0, 1] (default 0; the safety gate allows at most 0.75)", &throttle_text);
  parser.text("brake", "Z", "brake in [0, 1] (default 0)", &brake_text);
  parser.integer("counter", "K", "rolling counter, 0..14 (default 0)", &counter, 0, 14);
  parser.choice("mode", {"standby", "engaged", "stop"}, "command mode (default engaged)", &mode_name);
  parser.text("time", "SECONDS", "time stamp of the lines (default 0)", &time_text);
  parser.text("interface", "NAME", "interface name in the lines (default vcan0)", &interface);
  if (auto code = parser.parse(argc, argv)) return *code;

  double steer = 0, throttle = 0, brake = 0, time_s = 0;
  const std::pair<const char*, std::pair<const std::string*, double*>> numbers[] = {
      {"steer", {&steer_text, &steer}}, {"throttle", {&throttle_text, &throttle}},
      {"brake", {&brake_text, &brake}}, {"time", {&time_text, &time_s}}};
  for (const auto& [name, slot] : numbers) {
    if (!parse_number(*slot.first, *slot.second)) {
      return usage_error(program, std::string("--") + name + ": '" + *slot.first + "' is not a finite number");
    }
  }
  if (time_s < 0.0 || time_s > 1e12) return usage_error(program, "--time: must be in [0, 1e12] seconds");
  const CommandMode mode = mode_name == "standby" ? CommandMode::kStandby
                           : mode_name == "stop"  ? CommandMode::kControlledStop
                                                  : CommandMode::kEngaged;
  const auto k = static_cast<std::uint8_t>(counter);
  const auto lon = encode(LongitudinalCommandMsg{k, mode, throttle, brake});
  if (!lon) return usage_error(program, std::string(lon.error().what()) + " (no frame is clamped)");
  const auto st = encode(SteeringCommandMsg{k, mode, steer});
  if (!st) return usage_error(program, std::string(st.error().what()) + " (no frame is clamped)");
  const auto time_us = static_cast<std::int64_t>(std::llround(time_s * 1e6));
  char probe[kCandumpLineMax];
  if (auto n = format_candump_line(time_us, interface, *lon, probe); !n) {
    return usage_error(program, std::string("--interface: ") + n.error().what());
  }
  print_line(time_us, interface, *lon);
  print_line(time_us, interface, *st);
  return 0;
}

int can_decode(int argc, const char* const* argv) {
  std::string file;
  ArgParser parser("s2d can decode",
                   "Decodes a candump log (candump -L / -l format) with the project's DBC: one line per frame,\n"
                   "and for every bad frame the reason (unknown id, length, reserved bits, checksum, counter\n"
                   "value or progression, range). Exit code 1 when any frame was bad.");
  parser.positional("FILE", "the candump log", &file);
  if (auto code = parser.parse(argc, argv)) return *code;
  auto lines = read_candump_file(file);
  if (!lines) {
    std::fprintf(stderr, "%s\n", lines.error().message.c_str());
    return 1;
  }
  std::map<std::uint32_t, CounterMonitor> counters;
  std::size_t frames = 0, errors = 0;
  for (const CandumpLine& line : *lines) {
    std::printf("%zu: ", line.line_number);
    if (!line.status.is_ok()) {
      ++errors;
      std::printf("error: %s\n", line.status.what());
      continue;
    }
    ++frames;
    std::array<char, kCandumpLineMax> text{};
    auto n = format_candump_line(line.record.time_us, line.record.interface, line.record.frame, text);
    std::string raw = n ? std::string(text.data(), *n - 1) : std::string("?");
    const auto decoded = decode(line.record.frame);
    if (!decoded) {
      ++errors;
      std::printf("%s  error: %s\n", raw.c_str(), decoded.error().what());
      continue;
    }
    const CounterCheck check = counters[line.record.frame.id].check(counter_of(*decoded));
    const bool counter_bad = check == CounterCheck::kRepeated || check == CounterCheck::kWrongSequence;
    if (counter_bad) ++errors;
    std::printf("%s  %s%s%s\n", raw.c_str(), describe(*decoded).c_str(), counter_bad ? "  error: " : "",
                counter_bad ? counter_check_name(check) : "");
  }
  std::printf("%zu frame(s), %zu error(s)\n", frames, errors);
  return errors == 0 ? 0 : 1;
}

int can_dbc(int argc, const char* const* argv) {
  ArgParser parser("s2d can dbc", "Prints the path of the project's DBC (drivers/can/select2drive.dbc) that the codec's\n"
                                  "static table mirrors.");
  if (auto code = parser.parse(argc, argv)) return *code;
  const char* path = dbc_source_path();
  std::printf("%s\n", path);
  if (!std::filesystem::exists(path)) {
    std::fprintf(stderr, "s2d can dbc: %s does not exist (the source tree this binary was built from moved?)\n", path);
    return 1;
  }
  return 0;
}

}  // namespace s2d::tools
