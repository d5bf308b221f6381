#include "s2d/drivers/can/codec.hpp"

#include <array>
#include <cmath>

namespace s2d::drivers::can {

namespace {

using platform::Errc;
using platform::Status;

constexpr std::uint64_t field_mask(std::uint8_t length) noexcept {
  return length >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << length) - 1;
}

// The payload as one little-endian word: bit i of the DBC is bit i of the word.
std::uint64_t load_word(const CanFrame& frame) noexcept {
  std::uint64_t word = 0;
  for (std::size_t i = 0; i < frame.len && i < CanFrame::kMaxData; ++i) word |= std::uint64_t{frame.data[i]} << (8U * i);
  return word;
}

void store_word(std::uint64_t word, CanFrame& frame) noexcept {
  frame.data.fill(0);
  for (std::size_t i = 0; i < frame.len; ++i) frame.data[i] = static_cast<std::uint8_t>(word >> (8U * i));
}

// Raw bounds of a signal's physical range; the table's ranges are exact multiples of the
// factor, so rounding only removes representation error.
std::int64_t raw_of(const SignalSpec& s, double phys) noexcept {
  return static_cast<std::int64_t>(std::llround((phys - s.offset) / s.factor));
}

bool raw_in_range(const SignalSpec& s, std::int64_t raw) noexcept {
  return raw >= raw_of(s, s.min) && raw <= raw_of(s, s.max);
}

std::int64_t extract(const SignalSpec& s, std::uint64_t word) noexcept {
  const std::uint64_t bits = (word >> s.start_bit) & field_mask(s.length);
  if (s.is_signed && s.length < 64 && (bits >> (s.length - 1)) != 0) {
    return static_cast<std::int64_t>(bits | ~field_mask(s.length));  // sign extension
  }
  return static_cast<std::int64_t>(bits);
}

constexpr std::size_t idx(LongSig s) noexcept { return static_cast<std::size_t>(s); }
constexpr std::size_t idx(SteerSig s) noexcept { return static_cast<std::size_t>(s); }
constexpr std::size_t idx(StatusSig s) noexcept { return static_cast<std::size_t>(s); }

const MessageSpec& message(std::uint32_t id) noexcept { return *find_message(id); }

constexpr std::size_t kMaxSignals = static_cast<std::size_t>(StatusSig::kCount);

Status check_counter(std::uint8_t counter) noexcept {
  if (counter >= kCounterModulo) return Status(Errc::kOutOfRange, "counter must be 0..14 (E2E Profile 1; 15 is invalid)");
  return Status::ok();
}

bool finite_in(double v, double lo, double hi) noexcept { return std::isfinite(v) && v >= lo && v <= hi; }

}  // namespace

const char* dbc_source_path() noexcept { return S2D_DBC_SOURCE_PATH; }

const char* command_mode_name(CommandMode mode) noexcept {
  switch (mode) {
    case CommandMode::kStandby: return "standby";
    case CommandMode::kEngaged: return "engaged";
    case CommandMode::kControlledStop: return "controlled-stop";
  }
  return "invalid";
}

const char* runtime_mode_name(RuntimeMode mode) noexcept {
  switch (mode) {
    case RuntimeMode::kStandby: return "standby";
    case RuntimeMode::kEngaged: return "engaged";
    case RuntimeMode::kEngagedDegraded: return "engaged-degraded";
    case RuntimeMode::kControlledStop: return "controlled-stop";
  }
  return "invalid";
}

const char* counter_check_name(CounterCheck check) noexcept {
  switch (check) {
    case CounterCheck::kInitial: return "initial";
    case CounterCheck::kOk: return "ok";
    case CounterCheck::kLost: return "frames lost";
    case CounterCheck::kRepeated: return "counter repeated";
    case CounterCheck::kWrongSequence: return "counter out of sequence";
  }
  return "invalid";
}

Status pack(const MessageSpec& m, std::span<const double> values, CanFrame& out) noexcept {
  if (values.size() != m.signals.size()) return Status(Errc::kInvalidArgument, "one value per signal of the message");
  std::uint64_t word = 0;
  for (std::size_t i = 0; i < m.signals.size(); ++i) {
    const SignalSpec& s = m.signals[i];
    if (i == 0) continue;  // byte 0 is the CRC, computed below
    const double v = values[i];
    if (!finite_in(v, s.min, s.max)) return Status(Errc::kOutOfRange, s.range_error);
    const std::int64_t raw = raw_of(s, v);
    // Range checked in the raw domain too: rounding must not step past the table's end.
    if (!raw_in_range(s, raw)) return Status(Errc::kOutOfRange, s.range_error);
    word |= (static_cast<std::uint64_t>(raw) & field_mask(s.length)) << s.start_bit;
  }
  out = CanFrame{};
  out.id = m.id;
  out.len = m.length;
  store_word(word, out);
  out.data[0] = e2e_crc8(m.data_id, std::span<const std::uint8_t>(out.data.data(), out.len));
  return Status::ok();
}

Status unpack(const MessageSpec& m, const CanFrame& frame, std::span<double> values) noexcept {
  if (values.size() != m.signals.size()) return Status(Errc::kInvalidArgument, "one value per signal of the message");
  if (frame.extended) return Status(Errc::kCorrupt, "29-bit id: the project's frames are 11-bit");
  if (frame.id != m.id) return Status(Errc::kCorrupt, "frame id does not match the message");
  if (frame.len != m.length) return Status(Errc::kCorrupt, "wrong length for this message");
  const std::uint64_t word = load_word(frame);
  if ((word & reserved_mask(m)) != 0) return Status(Errc::kCorrupt, "reserved bits are not zero");
  const std::uint8_t crc = e2e_crc8(m.data_id, std::span<const std::uint8_t>(frame.data.data(), frame.len));
  if (crc != frame.data[0]) return Status(Errc::kCorrupt, "checksum mismatch (E2E CRC-8)");
  for (std::size_t i = 0; i < m.signals.size(); ++i) {
    const SignalSpec& s = m.signals[i];
    const std::int64_t raw = extract(s, word);
    if (!raw_in_range(s, raw)) return Status(Errc::kOutOfRange, s.range_error);
    values[i] = static_cast<double>(raw) * s.factor + s.offset;
  }
  return Status::ok();
}

platform::Expected<CanFrame> encode(const LongitudinalCommandMsg& msg) noexcept {
  if (Status st = check_counter(msg.counter); !st.is_ok()) return platform::unexpected(st);
  if (!finite_in(msg.throttle, 0.0, 1.0)) return platform::unexpected(Status(Errc::kOutOfRange, "throttle must be finite and in [0, 1]"));
  if (!finite_in(msg.brake, 0.0, 1.0)) return platform::unexpected(Status(Errc::kOutOfRange, "brake must be finite and in [0, 1]"));
  std::array<double, idx(LongSig::kCount)> v{};
  v[idx(LongSig::kCounter)] = msg.counter;
  v[idx(LongSig::kMode)] = static_cast<double>(msg.mode);
  v[idx(LongSig::kThrottle)] = msg.throttle;
  v[idx(LongSig::kBrake)] = msg.brake;
  CanFrame frame;
  if (Status st = pack(message(kLongitudinalCmdId), v, frame); !st.is_ok()) return platform::unexpected(st);
  return frame;
}

platform::Expected<CanFrame> encode(const SteeringCommandMsg& msg) noexcept {
  if (Status st = check_counter(msg.counter); !st.is_ok()) return platform::unexpected(st);
  if (!finite_in(msg.steer, -1.0, 1.0)) return platform::unexpected(Status(Errc::kOutOfRange, "steer must be finite and in [-1, 1]"));
  std::array<double, idx(SteerSig::kCount)> v{};
  v[idx(SteerSig::kCounter)] = msg.counter;
  v[idx(SteerSig::kMode)] = static_cast<double>(msg.mode);
  v[idx(SteerSig::kSteer)] = msg.steer;
  CanFrame frame;
  if (Status st = pack(message(kSteeringCmdId), v, frame); !st.is_ok()) return platform::unexpected(st);
  return frame;
}

platform::Expected<CanFrame> encode(const RuntimeStatusMsg& msg) noexcept {
  if (Status st = check_counter(msg.counter); !st.is_ok()) return platform::unexpected(st);
  std::array<double, idx(StatusSig::kCount)> v{};
  v[idx(StatusSig::kCounter)] = msg.counter;
  v[idx(StatusSig::kMode)] = static_cast<double>(msg.mode);
  for (std::size_t bit = 0; bit < 8; ++bit) {
    v[idx(StatusSig::kLidarInvalid) + bit] = static_cast<double>((msg.flags >> bit) & 1U);
  }
  v[idx(StatusSig::kCycleCounter)] = msg.cycle_counter;
  v[idx(StatusSig::kDeadlineMisses)] = msg.deadline_misses;
  CanFrame frame;
  if (Status st = pack(message(kRuntimeStatusId), v, frame); !st.is_ok()) return platform::unexpected(st);
  return frame;
}

platform::Expected<DecodedMessage> decode(const CanFrame& frame) noexcept {
  if (frame.extended) return platform::unexpected(Status(Errc::kCorrupt, "29-bit id: the project's frames are 11-bit"));
  const MessageSpec* m = find_message(frame.id);
  if (m == nullptr) return platform::unexpected(Status(Errc::kNotFound, "id not in the select2drive DBC"));
  std::array<double, kMaxSignals> v{};
  if (Status st = unpack(*m, frame, std::span<double>(v.data(), m->signals.size())); !st.is_ok()) {
    return platform::unexpected(st);
  }
  // Every value was range-checked in the raw domain, so these conversions are exact.
  switch (frame.id) {
    case kLongitudinalCmdId: {
      LongitudinalCommandMsg msg;
      msg.counter = static_cast<std::uint8_t>(v[idx(LongSig::kCounter)]);
      msg.mode = static_cast<CommandMode>(static_cast<std::uint8_t>(v[idx(LongSig::kMode)]));
      msg.throttle = v[idx(LongSig::kThrottle)];
      msg.brake = v[idx(LongSig::kBrake)];
      return DecodedMessage{msg};
    }
    case kSteeringCmdId: {
      SteeringCommandMsg msg;
      msg.counter = static_cast<std::uint8_t>(v[idx(SteerSig::kCounter)]);
      msg.mode = static_cast<CommandMode>(static_cast<std::uint8_t>(v[idx(SteerSig::kMode)]));
      msg.steer = v[idx(SteerSig::kSteer)];
      return DecodedMessage{msg};
    }
    default: {
      RuntimeStatusMsg msg;
      msg.counter = static_cast<std::uint8_t>(v[idx(StatusSig::kCounter)]);
      msg.mode = static_cast<RuntimeMode>(static_cast<std::uint8_t>(v[idx(StatusSig::kMode)]));
      for (std::size_t bit = 0; bit < 8; ++bit) {
        if (v[idx(StatusSig::kLidarInvalid) + bit] != 0.0) msg.flags = static_cast<std::uint8_t>(msg.flags | (1U << bit));
      }
      msg.cycle_counter = static_cast<std::uint16_t>(v[idx(StatusSig::kCycleCounter)]);
      msg.deadline_misses = static_cast<std::uint16_t>(v[idx(StatusSig::kDeadlineMisses)]);
      return DecodedMessage{msg};
    }
  }
}

CounterCheck CounterMonitor::check(std::uint8_t counter) noexcept {
  if (!has_last_) {
    has_last_ = true;
    last_ = counter;
    last_delta_ = 0;
    return CounterCheck::kInitial;
  }
  const auto delta = static_cast<std::uint8_t>((counter + kCounterModulo - last_) % kCounterModulo);
  last_delta_ = delta;
  if (delta == 0) return CounterCheck::kRepeated;
  last_ = counter;
  if (delta == 1) return CounterCheck::kOk;
  if (delta <= max_delta_) return CounterCheck::kLost;
  return CounterCheck::kWrongSequence;
}

}  // namespace s2d::drivers::can
