#include <gtest/gtest.h>

#include <cstdio>

#include "s2d/drivers/can/safety_gate.hpp"
#include "s2d/runtime/config.hpp"
#include "test_paths.hpp"

namespace s2d::runtime {
namespace {

std::string error_of(const std::string& yaml) {
  const auto config = parse_config(yaml, "/etc/s2d/test.yaml");
  EXPECT_FALSE(config.has_value()) << yaml;
  return config.has_value() ? "" : config.error().message;
}

TEST(ControlConfig, DefaultsAreTheV2XverseValues) {
  const auto config = parse_config("{}", "/tmp/x.yaml");
  ASSERT_TRUE(config);
  const ControlConfig& c = config->control;
  EXPECT_DOUBLE_EQ(c.turn.kp, 1.0);
  EXPECT_DOUBLE_EQ(c.turn.ki, 0.2);
  EXPECT_DOUBLE_EQ(c.turn.kd, 0.1);
  EXPECT_EQ(c.turn.window, 5U);
  EXPECT_DOUBLE_EQ(c.speed.kp, 5.0);
  EXPECT_DOUBLE_EQ(c.speed.ki, 1.0);
  EXPECT_DOUBLE_EQ(c.speed.kd, 0.1);
  EXPECT_EQ(c.speed.window, 20U);
  EXPECT_DOUBLE_EQ(c.max_throttle, 0.75);
  EXPECT_DOUBLE_EQ(c.brake_ratio, 1.1);
  EXPECT_DOUBLE_EQ(c.brake_speed_m_s, 0.1);
  EXPECT_DOUBLE_EQ(c.clip_delta_m_s, 0.35);
  EXPECT_DOUBLE_EQ(c.waypoint_period_s, 0.5);
  EXPECT_DOUBLE_EQ(c.aim_time_s, 2.0);
  EXPECT_DOUBLE_EQ(c.aim_distance_m, 12.0);
  EXPECT_DOUBLE_EQ(c.command_rate_hz, 50.0);
}

TEST(ControlConfig, ShippedFileSetsTheDefaults) {
  const auto config = load_config(test::source_dir() / "runtime" / "config" / "runtime.yaml");
  ASSERT_TRUE(config) << config.error().message;
  EXPECT_DOUBLE_EQ(config->control.turn.kp, 1.0);
  EXPECT_EQ(config->control.speed.window, 20U);
  EXPECT_DOUBLE_EQ(config->control.command_rate_hz, 50.0);
}

TEST(ControlConfig, ReadsEveryKey) {
  const auto config = parse_config(R"(
control:
  turn: {kp: 1.25, ki: 0.75, kd: 0.3, window: 40}
  speed: {kp: 4.0, ki: 0.5, kd: 1.0, window: 30}
  max_throttle: 0.5
  brake_speed_m_s: 0.4
  brake_ratio: 1.2
  clip_delta_m_s: 0.25
  waypoint_period_s: 0.2
  aim_time_s: 0.75
  command_rate_hz: 100
)",
                                   "/tmp/x.yaml");
  ASSERT_TRUE(config) << config.error().message;
  const ControlConfig& c = config->control;
  EXPECT_DOUBLE_EQ(c.turn.kp, 1.25);
  EXPECT_EQ(c.turn.window, 40U);
  EXPECT_DOUBLE_EQ(c.speed.kd, 1.0);
  EXPECT_DOUBLE_EQ(c.max_throttle, 0.5);
  EXPECT_DOUBLE_EQ(c.brake_speed_m_s, 0.4);
  EXPECT_DOUBLE_EQ(c.brake_ratio, 1.2);
  EXPECT_DOUBLE_EQ(c.clip_delta_m_s, 0.25);
  EXPECT_DOUBLE_EQ(c.waypoint_period_s, 0.2);
  EXPECT_DOUBLE_EQ(c.aim_time_s, 0.75);
  EXPECT_DOUBLE_EQ(c.command_rate_hz, 100.0);
}

TEST(ControlConfig, RejectsBadValuesAndUnknownKeysNamingThem) {
  EXPECT_EQ(error_of("control:\n  max_throttle: 0.8\n"),
            "/etc/s2d/test.yaml:2:17: control.max_throttle: must be in [0, 0.75], got 0.8");
  EXPECT_NE(error_of("control:\n  turn: {kp: -1}\n").find("control.turn.kp: must be in [0, 100]"), std::string::npos);
  EXPECT_NE(error_of("control:\n  speed: {window: 1}\n").find("control.speed.window: must be in [2, 128]"),
            std::string::npos);
  EXPECT_NE(error_of("control:\n  speed: {window: 0.5}\n").find("control.speed.window: must be an integer"),
            std::string::npos);
  EXPECT_NE(error_of("control:\n  command_rate_hz: 500\n").find("control.command_rate_hz: must be in [10, 100]"),
            std::string::npos);
  EXPECT_NE(error_of("control:\n  brake_ratio: .nan\n").find("control.brake_ratio: must be a number"), std::string::npos);
  EXPECT_NE(error_of("control:\n  max_throtle: 0.5\n").find("control.max_throtle: unknown key"), std::string::npos);
  EXPECT_NE(error_of("control:\n  turn: {kp: 1, kj: 2}\n").find("control.turn.kj: unknown key"), std::string::npos);
  EXPECT_NE(error_of("control: 3\n").find("control: must be a mapping"), std::string::npos);
}

TEST(ControlConfig, ThrottleBoundIsTheSafetyGatesAbsoluteLimit) {
  // The configuration cannot ask for more throttle than the gate would let through.
  char yaml[64];
  std::snprintf(yaml, sizeof yaml, "control: {max_throttle: %.17g}", drivers::can::kLimits.throttle_max);
  EXPECT_TRUE(parse_config(yaml, "/tmp/x.yaml"));
  std::snprintf(yaml, sizeof yaml, "control: {max_throttle: %.17g}", drivers::can::kLimits.throttle_max + 1e-9);
  EXPECT_FALSE(parse_config(yaml, "/tmp/x.yaml"));
  EXPECT_DOUBLE_EQ(ControlConfig{}.max_throttle, drivers::can::kLimits.throttle_max);
}

}  // namespace
}  // namespace s2d::runtime
