#include "s2d/drivers/can/codec.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>

namespace s2d::drivers::can {
namespace {

using platform::Errc;

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

CanFrame frame_of(std::uint32_t id, std::array<std::uint8_t, 8> bytes) {
  CanFrame f;
  f.id = id;
  f.len = 8;
  f.data = bytes;
  return f;
}

// Re-seals a hand-edited frame with a correct checksum, so that a test reaches the check
// after the CRC.
CanFrame resealed(CanFrame f) {
  f.data[0] = e2e_crc8(find_message(f.id)->data_id, std::span<const std::uint8_t>(f.data.data(), f.len));
  return f;
}

TEST(Crc8E2e, CheckValueOfTheStandardTestString) {
  // CRC-8, poly 0x1D, init 0, xorout 0 (CRC-8/SAE-J1850 with Profile 1's zero start and
  // XOR value) over "123456789" is 0x37.
  const char* text = "123456789";
  std::array<std::uint8_t, 9> bytes{};
  std::memcpy(bytes.data(), text, 9);
  EXPECT_EQ(crc8_update(kCrc8Init, bytes), 0x37);
}

TEST(Crc8E2e, DataIdEntersLowByteFirst) {
  std::array<std::uint8_t, 8> payload{0x00, 1, 2, 3, 4, 5, 6, 7};
  const std::array<std::uint8_t, 9> manual{0x20, 0x2A, 1, 2, 3, 4, 5, 6, 7};
  EXPECT_EQ(e2e_crc8(0x2A20, payload), crc8_update(0, manual));
  EXPECT_NE(e2e_crc8(0x2A20, payload), e2e_crc8(0x202A, payload));
}

TEST(Crc8E2e, CounterWrapsAtFifteen) {
  EXPECT_EQ(next_counter(0), 1);
  EXPECT_EQ(next_counter(13), 14);
  EXPECT_EQ(next_counter(14), 0);
}

// Known frames, bytes computed by hand (and by an independent Python CRC) from the DBC.
TEST(Codec, LongitudinalFrameIsBitExact) {
  auto f = encode(LongitudinalCommandMsg{3, CommandMode::kEngaged, 0.5, 0.0});
  ASSERT_TRUE(f) << f.error().what();
  EXPECT_EQ(f->id, 0x120U);
  EXPECT_EQ(f->len, 8);
  EXPECT_FALSE(f->extended);
  const std::array<std::uint8_t, 8> expected{0xCB, 0x13, 0x88, 0x13, 0x00, 0x00, 0x00, 0x00};
  EXPECT_EQ(f->data, expected);
}

TEST(Codec, SteeringFrameIsBitExactForANegativeValue) {
  auto f = encode(SteeringCommandMsg{14, CommandMode::kControlledStop, -0.25});
  ASSERT_TRUE(f);
  EXPECT_EQ(f->id, 0x121U);
  const std::array<std::uint8_t, 8> expected{0xA5, 0x2E, 0x3C, 0xF6, 0x00, 0x00, 0x00, 0x00};
  EXPECT_EQ(f->data, expected);
}

TEST(Codec, StatusFrameIsBitExact) {
  auto f = encode(RuntimeStatusMsg{7, RuntimeMode::kControlledStop, 0xA5, 0x1234, 0x0102});
  ASSERT_TRUE(f);
  EXPECT_EQ(f->id, 0x320U);
  const std::array<std::uint8_t, 8> expected{0x74, 0x37, 0xA5, 0x34, 0x12, 0x02, 0x01, 0x00};
  EXPECT_EQ(f->data, expected);
}

TEST(Codec, RoundTripsEveryMessageOverRandomValues) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int i = 0; i < 2000; ++i) {
    const auto counter = static_cast<std::uint8_t>(i % 15);
    const auto mode = static_cast<CommandMode>(i % 3);
    const LongitudinalCommandMsg lon{counter, mode, std::round(unit(rng) * 1e4) / 1e4, std::round(unit(rng) * 1e4) / 1e4};
    auto lf = encode(lon);
    ASSERT_TRUE(lf);
    auto ld = decode(*lf);
    ASSERT_TRUE(ld) << ld.error().what();
    const auto& lback = std::get<LongitudinalCommandMsg>(*ld);
    EXPECT_EQ(lback.counter, lon.counter);
    EXPECT_EQ(lback.mode, lon.mode);
    EXPECT_NEAR(lback.throttle, lon.throttle, 1e-9);
    EXPECT_NEAR(lback.brake, lon.brake, 1e-9);

    const double steer = unit(rng) * 2.0 - 1.0;  // not on the grid: quantised by rounding
    auto sf = encode(SteeringCommandMsg{counter, mode, steer});
    ASSERT_TRUE(sf);
    auto sd = decode(*sf);
    ASSERT_TRUE(sd);
    EXPECT_NEAR(std::get<SteeringCommandMsg>(*sd).steer, steer, 0.5e-4 + 1e-12);

    const RuntimeStatusMsg st{counter, static_cast<RuntimeMode>(i % 4), static_cast<std::uint8_t>(rng()),
                              static_cast<std::uint16_t>(rng()), static_cast<std::uint16_t>(rng())};
    auto tf = encode(st);
    ASSERT_TRUE(tf);
    auto td = decode(*tf);
    ASSERT_TRUE(td);
    EXPECT_EQ(std::get<RuntimeStatusMsg>(*td), st);
  }
}

TEST(Codec, RangeEndsAreExact) {
  for (const double s : {-1.0, 1.0, 0.0, 1e-4, -1e-4}) {
    auto d = decode(*encode(SteeringCommandMsg{0, CommandMode::kEngaged, s}));
    ASSERT_TRUE(d);
    EXPECT_DOUBLE_EQ(std::get<SteeringCommandMsg>(*d).steer, std::round(s * 1e4) * 1e-4);
  }
  auto d = decode(*encode(LongitudinalCommandMsg{0, CommandMode::kEngaged, 1.0, 1.0}));
  ASSERT_TRUE(d);
  EXPECT_DOUBLE_EQ(std::get<LongitudinalCommandMsg>(*d).throttle, 1.0);
  EXPECT_DOUBLE_EQ(std::get<LongitudinalCommandMsg>(*d).brake, 1.0);
}

TEST(Codec, EncodeRefusesInsteadOfClamping) {
  for (const double bad : {kNan, kInf, -kInf, 1.00001, -1.00001, 2.0}) {
    auto f = encode(SteeringCommandMsg{0, CommandMode::kEngaged, bad});
    ASSERT_FALSE(f) << bad;
    EXPECT_EQ(f.error().code(), Errc::kOutOfRange);
    EXPECT_STREQ(f.error().what(), "steer must be finite and in [-1, 1]");
  }
  for (const double bad : {kNan, kInf, -0.0001, 1.0001}) {
    auto t = encode(LongitudinalCommandMsg{0, CommandMode::kEngaged, bad, 0.0});
    ASSERT_FALSE(t);
    EXPECT_STREQ(t.error().what(), "throttle must be finite and in [0, 1]");
    auto b = encode(LongitudinalCommandMsg{0, CommandMode::kEngaged, 0.0, bad});
    ASSERT_FALSE(b);
    EXPECT_STREQ(b.error().what(), "brake must be finite and in [0, 1]");
  }
  auto c = encode(LongitudinalCommandMsg{15, CommandMode::kEngaged, 0.0, 0.0});
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().code(), Errc::kOutOfRange);
  EXPECT_FALSE(encode(SteeringCommandMsg{15, CommandMode::kEngaged, 0.0}));
  EXPECT_FALSE(encode(RuntimeStatusMsg{15, RuntimeMode::kEngaged, 0, 0, 0}));
  // Modes outside the DBC's value table are refused by the table-level range check.
  auto m = encode(SteeringCommandMsg{0, static_cast<CommandMode>(3), 0.0});
  ASSERT_FALSE(m);
  EXPECT_STREQ(m.error().what(), "SteerCmd_Mode: outside its DBC range [0, 2] or not finite");
  EXPECT_FALSE(encode(RuntimeStatusMsg{0, static_cast<RuntimeMode>(4), 0, 0, 0}));
}

TEST(Codec, DecodeRefusesWhatAReceiverMustNotTrust) {
  const CanFrame good = *encode(LongitudinalCommandMsg{3, CommandMode::kEngaged, 0.5, 0.0});
  ASSERT_TRUE(decode(good));

  CanFrame unknown = good;
  unknown.id = 0x7FF;
  EXPECT_EQ(decode(unknown).error().code(), Errc::kNotFound);

  CanFrame extended = good;
  extended.extended = true;
  EXPECT_STREQ(decode(extended).error().what(), "29-bit id: the project's frames are 11-bit");

  CanFrame short_frame = good;
  short_frame.len = 7;
  short_frame.data[7] = 0;
  EXPECT_STREQ(decode(short_frame).error().what(), "wrong length for this message");

  CanFrame reserved = good;
  reserved.data[7] = 0x80;
  EXPECT_STREQ(decode(resealed(reserved)).error().what(), "reserved bits are not zero");
  CanFrame reserved_bit14 = good;
  reserved_bit14.data[1] |= 0x40;
  EXPECT_STREQ(decode(resealed(reserved_bit14)).error().what(), "reserved bits are not zero");

  // Every single-bit error in bytes 0..7 is detected (by the CRC or, for reserved bits, by
  // the reserved check first).
  for (std::size_t byte = 0; byte < 8; ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      CanFrame flipped = good;
      flipped.data[byte] = static_cast<std::uint8_t>(flipped.data[byte] ^ (1U << bit));
      EXPECT_FALSE(decode(flipped)) << "byte " << byte << " bit " << bit;
    }
  }
  CanFrame crc_off = good;
  crc_off.data[0] ^= 0x01;
  EXPECT_STREQ(decode(crc_off).error().what(), "checksum mismatch (E2E CRC-8)");

  // Same payload under the other command's id: the data id differs, so the CRC fails.
  CanFrame misrouted = good;
  misrouted.id = kSteeringCmdId;
  misrouted.data[4] = 0;  // keep the steering message's reserved bits clear
  misrouted.data[5] = 0;
  EXPECT_STREQ(decode(misrouted).error().what(), "checksum mismatch (E2E CRC-8)");

  CanFrame counter15 = good;
  counter15.data[1] = static_cast<std::uint8_t>((counter15.data[1] & 0xF0) | 0x0F);
  EXPECT_STREQ(decode(resealed(counter15)).error().what(), "LongCmd_Counter: outside its DBC range [0, 14] or not finite");

  CanFrame mode3 = good;
  mode3.data[1] = static_cast<std::uint8_t>((mode3.data[1] & 0x0F) | 0x30);
  EXPECT_STREQ(decode(resealed(mode3)).error().what(), "LongCmd_Mode: outside its DBC range [0, 2] or not finite");

  CanFrame throttle_over = good;
  throttle_over.data[2] = 0x11;  // 10001 = 0x2711
  throttle_over.data[3] = 0x27;
  EXPECT_STREQ(decode(resealed(throttle_over)).error().what(),
               "LongCmd_Throttle: outside its DBC range [0, 1] or not finite");

  CanFrame steer_under = frame_of(kSteeringCmdId, {0, 0x01, 0xEF, 0xD8, 0, 0, 0, 0});  // -10001
  EXPECT_STREQ(decode(resealed(steer_under)).error().what(), "SteerCmd_Steer: outside its DBC range [-1, 1] or not finite");

  CanFrame status_mode = frame_of(kRuntimeStatusId, {0, 0x40, 0, 0, 0, 0, 0, 0});  // mode 4
  EXPECT_STREQ(decode(resealed(status_mode)).error().what(), "Status_Mode: outside its DBC range [0, 3] or not finite");
}

TEST(Codec, TableLevelPackAndUnpackCheckTheirArguments) {
  const MessageSpec& m = *find_message(kSteeringCmdId);
  CanFrame f;
  std::array<double, 3> too_few{};
  EXPECT_EQ(pack(m, too_few, f).code(), Errc::kInvalidArgument);
  std::array<double, 4> values{0.0, 1.0, 1.0, 0.5};
  ASSERT_TRUE(pack(m, values, f).is_ok());
  EXPECT_EQ(unpack(m, f, too_few).code(), Errc::kInvalidArgument);
  CanFrame other = f;
  other.id = kLongitudinalCmdId;
  EXPECT_STREQ(unpack(m, other, values).what(), "frame id does not match the message");
  values[3] = kNan;
  EXPECT_EQ(pack(m, values, f).code(), Errc::kOutOfRange);
}

TEST(Codec, ReservedMasksCoverExactlyTheUnusedBits) {
  EXPECT_EQ(reserved_mask(*find_message(kLongitudinalCmdId)), 0xFFFF'0000'0000'C000ULL);
  EXPECT_EQ(reserved_mask(*find_message(kSteeringCmdId)), 0xFFFF'FFFF'0000'C000ULL);
  EXPECT_EQ(reserved_mask(*find_message(kRuntimeStatusId)), 0xFF00'0000'0000'0000ULL);
  EXPECT_EQ(find_message(0x123), nullptr);
}

TEST(Codec, NamesOfModes) {
  EXPECT_STREQ(command_mode_name(CommandMode::kControlledStop), "controlled-stop");
  EXPECT_STREQ(command_mode_name(static_cast<CommandMode>(9)), "invalid");
  EXPECT_STREQ(runtime_mode_name(RuntimeMode::kEngagedDegraded), "engaged-degraded");
  EXPECT_STREQ(runtime_mode_name(static_cast<RuntimeMode>(9)), "invalid");
}

TEST(CounterMonitor, FollowsProfileOneSemantics) {
  CounterMonitor m(3);
  EXPECT_EQ(m.check(13), CounterCheck::kInitial);
  EXPECT_EQ(m.check(14), CounterCheck::kOk);
  EXPECT_EQ(m.check(0), CounterCheck::kOk);  // wraps 14 -> 0
  EXPECT_EQ(m.check(0), CounterCheck::kRepeated);
  EXPECT_EQ(m.check(3), CounterCheck::kLost);  // two lost, within max_delta 3
  EXPECT_EQ(m.last_delta(), 3);
  EXPECT_EQ(m.check(8), CounterCheck::kWrongSequence);
  EXPECT_EQ(m.check(9), CounterCheck::kOk);  // resynchronised on 8
  m.reset();
  EXPECT_EQ(m.check(2), CounterCheck::kInitial);
  CounterMonitor strict;
  EXPECT_EQ(strict.check(0), CounterCheck::kInitial);
  EXPECT_EQ(strict.check(2), CounterCheck::kWrongSequence);
  EXPECT_STREQ(counter_check_name(CounterCheck::kRepeated), "counter repeated");
  EXPECT_STREQ(counter_check_name(static_cast<CounterCheck>(9)), "invalid");
}

}  // namespace
}  // namespace s2d::drivers::can
