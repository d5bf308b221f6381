// Frames written by the C++ codec, decoded by an independent implementation: python-can
// reads the candump log, canmatrix decodes it with the project's DBC, and the script
// recomputes CRC and counters (tests/can/canmatrix_decode.py, Debian's /usr/bin/python3).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "s2d/drivers/can/candump.hpp"
#include "s2d/drivers/can/codec.hpp"
#include "test_paths.hpp"

namespace s2d::drivers::can {
namespace {

std::string number(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

TEST(CanmatrixInterop, IndependentDecoderAgreesWithTheCodec) {
  const auto dir = test::scratch_dir("canmatrix");
  CandumpWriter writer;
  ASSERT_TRUE(writer.open(dir / "frames.log", "vcan0"));
  std::ofstream expected(dir / "expected.jsonl");
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::int64_t t_us = 1'700'000'000'000'000;
  // Edge values first, then random ones.
  const double steers[] = {-1.0, -0.5, -1e-4, 0.0, 1e-4, 0.25, 1.0};
  const double levels[] = {0.0, 1e-4, 0.5, 0.75, 1.0};
  int k = 0;
  for (int i = 0; i < 300; ++i, ++k) {
    const auto counter = static_cast<std::uint8_t>(k % 15);
    const auto mode = static_cast<CommandMode>(k % 3);
    const double steer = i < 7 ? steers[i] : unit(rng) * 2.0 - 1.0;
    const double throttle = i < 5 ? levels[i] : unit(rng);
    const double brake = i < 5 ? levels[4 - i] : (unit(rng) < 0.5 ? 0.0 : 1.0);
    ASSERT_TRUE(writer.write(t_us, *encode(LongitudinalCommandMsg{counter, mode, throttle, brake})).is_ok());
    expected << R"({"id": 288, "signals": {"LongCmd_Counter": )" << int{counter} << R"(, "LongCmd_Mode": )"
             << static_cast<int>(mode) << R"(, "LongCmd_Throttle": )" << number(throttle) << R"(, "LongCmd_Brake": )"
             << number(brake) << "}}\n";
    ASSERT_TRUE(writer.write(t_us + 100, *encode(SteeringCommandMsg{counter, mode, steer})).is_ok());
    expected << R"({"id": 289, "signals": {"SteerCmd_Counter": )" << int{counter} << R"(, "SteerCmd_Mode": )"
             << static_cast<int>(mode) << R"(, "SteerCmd_Steer": )" << number(steer) << "}}\n";
    if (i % 5 == 0) {
      const auto sc = static_cast<std::uint8_t>((i / 5) % 15);
      const RuntimeStatusMsg st{sc, static_cast<RuntimeMode>((i / 5) % 4), static_cast<std::uint8_t>(rng()),
                                static_cast<std::uint16_t>(rng()), static_cast<std::uint16_t>(i == 0 ? 65535 : rng())};
      ASSERT_TRUE(writer.write(t_us + 200, *encode(st)).is_ok());
      expected << R"({"id": 800, "signals": {"Status_Counter": )" << int{sc} << R"(, "Status_Mode": )"
               << static_cast<int>(st.mode) << R"(, "Status_CycleCounter": )" << st.cycle_counter
               << R"(, "Status_DeadlineMisses": )" << st.deadline_misses;
      const char* flags[] = {"LidarInvalid", "V2xDegraded", "DeadlineMissed", "PlanInvalid",
                             "PlanStale", "HeartbeatLost", "CommandRejected", "BusTxError"};
      for (int bit = 0; bit < 8; ++bit) expected << R"(, "Status_)" << flags[bit] << R"(": )" << ((st.flags >> bit) & 1);
      expected << "}}\n";
    }
    t_us += 20'000;
  }
  ASSERT_TRUE(writer.close().is_ok());
  expected.close();

  const std::string command = "/usr/bin/python3 " + (test::source_dir() / "tests/can/canmatrix_decode.py").string() +
                              " " + std::string(dbc_source_path()) + " " + (dir / "frames.log").string() + " " +
                              (dir / "expected.jsonl").string() + " > " + (dir / "out.txt").string() + " 2>&1";
  const int rc = std::system(command.c_str());
  std::ifstream out(dir / "out.txt");
  std::stringstream text;
  text << out.rdbuf();
  EXPECT_EQ(rc, 0) << text.str();
  EXPECT_NE(text.str().find("canmatrix decoded 660 frames, 0 mismatches"), std::string::npos) << text.str();
}

}  // namespace
}  // namespace s2d::drivers::can
