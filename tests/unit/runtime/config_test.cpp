#include "s2d/runtime/config.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "test_paths.hpp"

namespace s2d::runtime {
namespace {

using std::chrono::milliseconds;

std::string error_of(const std::string& yaml) {
  const auto config = parse_config(yaml, "/etc/s2d/test.yaml");
  EXPECT_FALSE(config.has_value()) << yaml;
  return config.has_value() ? "" : config.error().message;
}

TEST(Config, ShippedDefaultIsValid) {
  const auto config = load_config(test::source_dir() / "runtime" / "config" / "runtime.yaml");
  ASSERT_TRUE(config.has_value()) << config.error().message;
  EXPECT_EQ(config->cycle.period, milliseconds(100));
  ASSERT_EQ(config->stages.count("sense"), 1u);
  EXPECT_GT(config->stages.at("sense").budget.count(), 0);
  EXPECT_EQ(config->arena_bytes, std::size_t{64} << 20);
}

TEST(Config, EmptyMappingGivesDefaults) {
  const auto config = parse_config("{}", "/tmp/x.yaml");
  ASSERT_TRUE(config.has_value()) << config.error().message;
  EXPECT_EQ(config->cycle.period, milliseconds(100));
  EXPECT_TRUE(config->stages.empty());
  EXPECT_EQ(config->log_level, platform::LogLevel::kInfo);
}

TEST(Config, ReadsEveryKey) {
  const auto config = parse_config(R"(
cycle: {period_ms: 50, warmup_cycles: 3, late_threshold_ms: 0.5}
stages:
  sense: {budget_ms: 1.5}
  serve: {budget_ms: 20, optional: true}
memory: {arena_mib: 8}
realtime: {fifo_priority: 80, cpus: [1, 3], lock_memory: true, prefault_stack_kib: 64}
logging: {level: warn}
lidar: {max_points: 1000, range_m: 50, z_min_m: -3, z_max_m: 4, intensity_max: 255, max_age_ms: 150}
replay: {paths: [scans, /abs/one.bin], loop: false}
)",
                                   "/cfg/dir/run.yaml");
  ASSERT_TRUE(config.has_value()) << config.error().message;
  EXPECT_EQ(config->cycle.period, milliseconds(50));
  EXPECT_EQ(config->cycle.warmup_cycles, 3u);
  EXPECT_EQ(config->cycle.late_threshold, std::chrono::microseconds(500));
  EXPECT_EQ(config->stages.at("sense").budget, std::chrono::microseconds(1500));
  EXPECT_TRUE(config->stages.at("serve").optional);
  EXPECT_EQ(config->arena_bytes, std::size_t{8} << 20);
  EXPECT_EQ(config->realtime.fifo_priority, 80);
  EXPECT_EQ(config->realtime.cpus, (std::vector<int>{1, 3}));
  EXPECT_TRUE(config->realtime.lock_memory);
  EXPECT_EQ(config->realtime.prefault_stack_bytes, 64u * 1024);
  EXPECT_EQ(config->log_level, platform::LogLevel::kWarn);
  EXPECT_EQ(config->lidar.max_points, 1000u);
  EXPECT_FLOAT_EQ(config->lidar.intensity_max, 255.0F);
  EXPECT_EQ(config->lidar.max_age, milliseconds(150));
  ASSERT_EQ(config->replay.paths.size(), 2u);
  EXPECT_EQ(config->replay.paths[0], std::filesystem::path("/cfg/dir/scans"));  // relative to the file
  EXPECT_EQ(config->replay.paths[1], std::filesystem::path("/abs/one.bin"));
  EXPECT_FALSE(config->replay.loop);
}

TEST(Config, ErrorsNameFileLineKeyAndProblem) {
  EXPECT_EQ(error_of("cycle:\n  period_ms: abc\n"),
            "/etc/s2d/test.yaml:2:14: cycle.period_ms: must be a number, got 'abc'");
  EXPECT_EQ(error_of("cycle:\n  period_ms: 0\n"),
            "/etc/s2d/test.yaml:2:14: cycle.period_ms: must be in [1, 10000], got 0");
  EXPECT_EQ(error_of("cycle:\n  perid_ms: 100\n"), "/etc/s2d/test.yaml:2:3: cycle.perid_ms: unknown key");
  EXPECT_EQ(error_of("cylce: {}\n"), "/etc/s2d/test.yaml:1:1: cylce: unknown key");
}

TEST(Config, RejectsWrongTypesAndRanges) {
  EXPECT_NE(error_of("memory: {arena_mib: -4}").find("memory.arena_mib: must be an integer, got '-4'"),
            std::string::npos);
  EXPECT_NE(error_of("memory: {arena_mib: 2.5}").find("memory.arena_mib: must be an integer"), std::string::npos);
  EXPECT_NE(error_of("realtime: {fifo_priority: 120}").find("realtime.fifo_priority: must be in [0, 99]"),
            std::string::npos);
  EXPECT_NE(error_of("realtime: {cpus: [0, x]}").find("realtime.cpus: entries must be integers"), std::string::npos);
  EXPECT_NE(error_of("realtime: {lock_memory: maybe}").find("realtime.lock_memory: must be true or false"),
            std::string::npos);
  EXPECT_NE(error_of("lidar: {range_m: .nan}").find("lidar.range_m: must be a number"), std::string::npos);
  EXPECT_NE(error_of("lidar: {z_min_m: 5, z_max_m: 1}").find("lidar.z_min_m must be below lidar.z_max_m"),
            std::string::npos);
  EXPECT_NE(error_of("logging: {level: loud}").find("logging.level: must be one of"), std::string::npos);
  EXPECT_NE(error_of("cycle: 100").find("cycle: must be a mapping, got '100'"), std::string::npos);
  EXPECT_NE(error_of("replay: {paths: scans}").find("replay.paths: must be a list"), std::string::npos);
}

TEST(Config, StageTableNeedsBudgetsWithinThePeriod) {
  EXPECT_NE(error_of("stages: {sense: {}}").find("stages.sense.budget_ms: required"), std::string::npos);
  EXPECT_NE(error_of("stages: {sense: {budget_ms: 150}}").find("stages.sense.budget_ms: must be in"),
            std::string::npos);
  EXPECT_NE(error_of("stages: {sense: {budget_ms: 1, optinal: true}}").find("stages.sense.optinal: unknown key"),
            std::string::npos);
}

TEST(Config, SyntaxErrorsAndMissingFiles) {
  EXPECT_NE(error_of("cycle: [1, 2").find("not valid YAML"), std::string::npos);
  EXPECT_NE(error_of("- a\n- b\n").find("the top level must be a mapping"), std::string::npos);
  const auto missing = load_config("/nonexistent/runtime.yaml");
  ASSERT_FALSE(missing.has_value());
  EXPECT_EQ(missing.error().message, "/nonexistent/runtime.yaml: cannot open configuration file");
}

}  // namespace
}  // namespace s2d::runtime
