#include "s2d/drivers/can/candump.hpp"

#include <gtest/gtest.h>

#include <array>
#include <fstream>
#include <string>

#include "s2d/drivers/can/codec.hpp"
#include "test_paths.hpp"

namespace s2d::drivers::can {
namespace {

using runtime::CanFrame;

std::string line_of(std::int64_t us, const char* iface, const CanFrame& f) {
  std::array<char, kCandumpLineMax> buf{};
  auto n = format_candump_line(us, iface, f, buf);
  EXPECT_TRUE(n) << (n ? "" : n.error().what());
  return n ? std::string(buf.data(), *n) : std::string();
}

TEST(Candump, FormatsLikeCandumpDashL) {
  CanFrame f;
  f.id = 0x123;
  f.len = 4;
  f.data = {0xDE, 0xAD, 0xBE, 0xEF, 0, 0, 0, 0};
  EXPECT_EQ(line_of(1'234'567'890, "vcan0", f), "(0000001234.567890) vcan0 123#DEADBEEF\n");
  CanFrame empty;
  empty.id = 0x7;
  EXPECT_EQ(line_of(5, "can0", empty), "(0000000000.000005) can0 007#\n");
  CanFrame ext;
  ext.id = 0x18DAF110;
  ext.extended = true;
  ext.len = 1;
  ext.data[0] = 0x0A;
  EXPECT_EQ(line_of(1'436'509'052'249'713, "vcan0", ext), "(1436509052.249713) vcan0 18DAF110#0A\n");
}

TEST(Candump, FormatRefusesBadInput) {
  std::array<char, kCandumpLineMax> buf{};
  CanFrame f;
  f.id = 0x800;  // 12 bits in an 11-bit frame
  EXPECT_FALSE(format_candump_line(0, "vcan0", f, buf));
  f.id = 0x100;
  f.len = 9;
  EXPECT_FALSE(format_candump_line(0, "vcan0", f, buf));
  f.len = 0;
  EXPECT_FALSE(format_candump_line(-1, "vcan0", f, buf));
  EXPECT_FALSE(format_candump_line(0, "", f, buf));
  EXPECT_FALSE(format_candump_line(0, "has space", f, buf));
  EXPECT_FALSE(format_candump_line(0, "a_name_that_is_too_long", f, buf));
  std::array<char, 10> small{};
  EXPECT_EQ(format_candump_line(0, "vcan0", f, small).error().code(), platform::Errc::kCapacityExceeded);
}

TEST(Candump, ParsesWhatItWritesAndWhatCandumpWrites) {
  auto r = parse_candump_line("(1234.567890) vcan0 123#DEADBEEF");
  ASSERT_TRUE(r) << r.error().what();
  EXPECT_EQ(r->time_us, 1'234'567'890);
  EXPECT_EQ(r->interface, "vcan0");
  EXPECT_EQ(r->frame.id, 0x123U);
  EXPECT_FALSE(r->frame.extended);
  EXPECT_EQ(r->frame.len, 4);
  EXPECT_EQ(r->frame.data[3], 0xEF);
  EXPECT_EQ(r->frame.data[4], 0x00);

  auto lower = parse_candump_line("(0000000001.000001) can1 18daf110#0a0b R\r\n");
  ASSERT_TRUE(lower) << lower.error().what();
  EXPECT_TRUE(lower->frame.extended);
  EXPECT_EQ(lower->frame.id, 0x18DAF110U);
  EXPECT_EQ(lower->frame.len, 2);
  EXPECT_EQ(lower->time_us, 1'000'001);

  auto empty = parse_candump_line("(0.000000) vcan0 7FF#");
  ASSERT_TRUE(empty);
  EXPECT_EQ(empty->frame.len, 0);

  const CanFrame codec_frame = *encode(SteeringCommandMsg{4, CommandMode::kEngaged, 0.3});
  const std::string line = line_of(42, "vcan0", codec_frame);
  auto back = parse_candump_line(line);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->frame, codec_frame);
  EXPECT_EQ(back->time_us, 42);
}

TEST(Candump, RefusesEachMalformedLineWithAReason) {
  const std::pair<const char*, const char*> cases[] = {
      {"1234.5 vcan0 123#00", "expected '(' and a time stamp"},
      {"(1234.567890 vcan0 123#00", "time stamp not closed by ')'"},
      {"(1234.5678) vcan0 123#00", "time stamp must be SECONDS.MICROSECONDS with six decimals"},
      {"(1234) vcan0 123#00", "time stamp must be SECONDS.MICROSECONDS with six decimals"},
      {"(12a4.567890) vcan0 123#00", "time stamp must be SECONDS.MICROSECONDS with six decimals"},
      {"(99999999999999999.000000) vcan0 123#00", "time stamp too large"},
      {"(1.000000)vcan0 123#00", "expected a space after the time stamp"},
      {"(1.000000) vcan0", "expected 'INTERFACE ID#DATA' after the time stamp"},
      {"(1.000000) vc@n0 123#00", "bad interface name"},
      {"(1.000000) vcan0 12300", "expected ID#DATA"},
      {"(1.000000) vcan0 123##1DEAD", "CAN FD frame (ID##...): not used on this bus"},
      {"(1.000000) vcan0 123#R", "remote frame: not used on this bus"},
      {"(1.000000) vcan0 1234#00", "id must be 3 hex digits (11-bit) or 8 (29-bit)"},
      {"(1.000000) vcan0 12G#00", "id is not hexadecimal"},
      {"(1.000000) vcan0 20000004#0000000000000000", "error frame: reported by the driver, not decoded here"},
      {"(1.000000) vcan0 800#00", "id out of range for its format"},
      {"(1.000000) vcan0 123#0", "data must be whole bytes (hex pairs)"},
      {"(1.000000) vcan0 123#000000000000000000", "more than 8 data bytes"},
      {"(1.000000) vcan0 123#0X", "data is not hexadecimal"},
      {"", "expected '(' and a time stamp"},
  };
  for (const auto& [line, reason] : cases) {
    auto r = parse_candump_line(line);
    ASSERT_FALSE(r) << line;
    EXPECT_STREQ(r.error().what(), reason) << line;
  }
}

TEST(Candump, WriterAndFileReaderRoundTripWithLineNumbers) {
  const auto dir = test::scratch_dir("candump");
  const auto path = dir / "drive.log";
  {
    CandumpWriter writer;
    EXPECT_EQ(writer.write(0, CanFrame{}).code(), platform::Errc::kUnavailable);
    ASSERT_TRUE(writer.open(path, "vcan0"));
    for (std::uint8_t k = 0; k < 20; ++k) {
      const CanFrame f = *encode(LongitudinalCommandMsg{static_cast<std::uint8_t>(k % 15), CommandMode::kEngaged, 0.01 * k, 0.0});
      ASSERT_TRUE(writer.write(20'000LL * k, f).is_ok());
    }
    CanFrame bad;
    bad.len = 12;
    EXPECT_FALSE(writer.write(0, bad).is_ok());
    EXPECT_EQ(writer.lines_written(), 20U);
    EXPECT_TRUE(writer.close().is_ok());
  }
  {
    std::ofstream append(path, std::ios::app);
    append << "\n(1.000000) vcan0 garbage\n";
  }
  auto lines = read_candump_file(path);
  ASSERT_TRUE(lines);
  ASSERT_EQ(lines->size(), 21U);
  for (std::size_t k = 0; k < 20; ++k) {
    ASSERT_TRUE((*lines)[k].status.is_ok());
    EXPECT_EQ((*lines)[k].line_number, k + 1);
    EXPECT_EQ((*lines)[k].record.time_us, static_cast<std::int64_t>(20'000 * k));
    auto d = decode((*lines)[k].record.frame);
    ASSERT_TRUE(d);
    EXPECT_NEAR(std::get<LongitudinalCommandMsg>(*d).throttle, 0.01 * static_cast<double>(k), 1e-9);
  }
  EXPECT_EQ(lines->back().line_number, 22U);  // the empty line 21 is skipped, not reported
  EXPECT_FALSE(lines->back().status.is_ok());

  EXPECT_FALSE(read_candump_file(dir / "missing.log"));
  CandumpWriter writer;
  EXPECT_FALSE(writer.open(dir / "x.log", "bad name"));
  EXPECT_FALSE(writer.open(dir / "no" / "such" / "dir.log", "vcan0"));
}

}  // namespace
}  // namespace s2d::drivers::can
