#pragma once
// The typed configuration of a runtime process, read once at start-up from a YAML file.
// Every key is checked for type and range, unknown keys are rejected (a misspelt key that
// silently falls back to a default is how a vehicle ends up with the wrong limit), and each
// error names the file, line, key and problem.

#include <cstddef>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "s2d/platform/clock.hpp"
#include "s2d/platform/log.hpp"
#include "s2d/platform/realtime.hpp"
#include "s2d/platform/status.hpp"
#include "s2d/runtime/control/waypoint_controller.hpp"

namespace s2d::runtime {

struct CycleConfig {
  platform::Duration period = std::chrono::milliseconds(100);
  std::uint64_t warmup_cycles = 10;
  platform::Duration late_threshold = std::chrono::milliseconds(1);
};

struct StageBudgetConfig {
  platform::Duration budget{};
  bool optional = false;  // may be skipped when the cycle would otherwise miss its deadline
};

struct LidarConfig {
  std::size_t max_points = 131072;  // capacity of the sweep buffer
  float range_m = 120.0F;           // |x| and |y| limit of a valid point
  float z_min_m = -5.0F;
  float z_max_m = 10.0F;
  float intensity_max = 1.0F;
  platform::Duration max_age = std::chrono::milliseconds(200);  // freshness at the sense stage
};

struct ReplayConfig {
  std::vector<std::filesystem::path> paths;  // .bin files or directories of them
  bool loop = true;
};

struct RuntimeConfig {
  std::filesystem::path source;  // the file this came from (for messages)
  CycleConfig cycle;
  std::map<std::string, StageBudgetConfig, std::less<>> stages;  // the budget table
  std::size_t arena_bytes = std::size_t{64} << 20;
  platform::RealtimeOptions realtime;
  platform::LogLevel log_level = platform::LogLevel::kInfo;
  LidarConfig lidar;
  ReplayConfig replay;
  ControlConfig control;
};

// Reads and validates a configuration file. Relative replay paths are resolved against the
// file's own directory, so a configuration can travel with its data.
[[nodiscard]] platform::Expected<RuntimeConfig, platform::InitError> load_config(const std::filesystem::path& file);
// Same, from text; `origin` names it in messages and anchors relative paths.
[[nodiscard]] platform::Expected<RuntimeConfig, platform::InitError> parse_config(const std::string& yaml_text,
                                                                                  const std::filesystem::path& origin);

}  // namespace s2d::runtime
