#include "s2d/runtime/config.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>

namespace s2d::runtime {

namespace {

using platform::Duration;
using platform::Expected;
using platform::InitError;

struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::string describe(const YAML::Node& node) {
  if (!node.IsDefined() || node.IsNull()) return "nothing";
  if (node.IsScalar()) return "'" + node.Scalar() + "'";
  if (node.IsSequence()) return "a list";
  return "a mapping";
}

// A view of one YAML mapping that knows its dotted key path, records which keys were read,
// and turns every problem into a message with file, line and key.
class Section {
 public:
  Section(YAML::Node node, std::string path, const std::string& file) : node_(std::move(node)), path_(std::move(path)), file_(file) {
    if (node_.IsDefined() && !node_.IsNull() && !node_.IsMap()) {
      fail(node_, (path_.empty() ? "top level" : path_) + ": must be a mapping, got " + describe(node_));
    }
  }

  [[nodiscard]] Section section(const std::string& key) { return Section(take(key), key_path(key), file_); }
  [[nodiscard]] bool has(const std::string& key) const { return node_.IsMap() && node_[key].IsDefined(); }

  template <class T>
  T number(const std::string& key, T fallback, T min, T max) {
    const YAML::Node value = take(key);
    if (!value.IsDefined() || value.IsNull()) return fallback;
    T parsed{};
    if (!value.IsScalar() || !YAML::convert<T>::decode(value, parsed) || !finite(parsed)) {
      fail(value, key, std::string("must be ") + (std::is_integral_v<T> ? "an integer" : "a number") + ", got " +
                           describe(value));
    }
    if (parsed < min || parsed > max) {
      std::ostringstream range;
      range << "must be in [" << min << ", " << max << "], got " << value.Scalar();
      fail(value, key, range.str());
    }
    return parsed;
  }

  Duration millis(const std::string& key, Duration fallback, double min_ms, double max_ms) {
    const double ms = number<double>(key, platform::to_ms(fallback), min_ms, max_ms);
    return Duration{static_cast<std::int64_t>(std::llround(ms * 1e6))};
  }

  bool boolean(const std::string& key, bool fallback) {
    const YAML::Node value = take(key);
    if (!value.IsDefined() || value.IsNull()) return fallback;
    bool parsed = false;
    if (!value.IsScalar() || !YAML::convert<bool>::decode(value, parsed)) {
      fail(value, key, "must be true or false, got " + describe(value));
    }
    return parsed;
  }

  std::string text(const std::string& key, const std::string& fallback) {
    const YAML::Node value = take(key);
    if (!value.IsDefined() || value.IsNull()) return fallback;
    if (!value.IsScalar()) fail(value, key, "must be a string, got " + describe(value));
    return value.Scalar();
  }

  std::vector<std::string> text_list(const std::string& key) {
    const YAML::Node value = take(key);
    std::vector<std::string> out;
    if (!value.IsDefined() || value.IsNull()) return out;
    if (!value.IsSequence()) fail(value, key, "must be a list, got " + describe(value));
    for (const YAML::Node& item : value) {
      if (!item.IsScalar()) fail(item, key, "entries must be strings, got " + describe(item));
      out.push_back(item.Scalar());
    }
    return out;
  }

  std::vector<int> int_list(const std::string& key, int min, int max) {
    const YAML::Node value = take(key);
    std::vector<int> out;
    if (!value.IsDefined() || value.IsNull()) return out;
    if (!value.IsSequence()) fail(value, key, "must be a list, got " + describe(value));
    for (const YAML::Node& item : value) {
      int parsed = 0;
      if (!item.IsScalar() || !YAML::convert<int>::decode(item, parsed) || parsed < min || parsed > max) {
        fail(item, key, "entries must be integers in [" + std::to_string(min) + ", " + std::to_string(max) + "], got " +
                            describe(item));
      }
      out.push_back(parsed);
    }
    return out;
  }

  // Keys of a mapping whose keys are names chosen by the user (the stage table).
  std::vector<std::string> keys() const {
    std::vector<std::string> out;
    if (!node_.IsMap()) return out;
    for (const auto& entry : node_) out.push_back(entry.first.Scalar());
    return out;
  }

  // Any key present in the file but never read is a mistake in the file.
  void reject_unknown_keys() const {
    if (!node_.IsMap()) return;
    for (const auto& entry : node_) {
      const std::string key = entry.first.Scalar();
      if (read_.count(key) == 0) fail(entry.first, key, "unknown key");
    }
  }

  [[noreturn]] void fail(const YAML::Node& where, const std::string& key, const std::string& problem) const {
    fail(where, key_path(key) + ": " + problem);
  }

 private:
  YAML::Node take(const std::string& key) {
    read_.insert(key);
    return node_.IsMap() ? node_[key] : YAML::Node(YAML::NodeType::Undefined);
  }

  template <class T>
  static bool finite(T v) {
    if constexpr (std::is_floating_point_v<T>) return std::isfinite(v);
    return true;
  }

  [[noreturn]] void fail(const YAML::Node& where, const std::string& message) const {
    const YAML::Mark mark = where.Mark();
    std::string location = file_;
    if (mark.line >= 0) location += ":" + std::to_string(mark.line + 1) + ":" + std::to_string(mark.column + 1);
    throw ConfigError(location + ": " + message);
  }

  std::string key_path(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

  YAML::Node node_;
  std::string path_;
  const std::string& file_;
  std::set<std::string> read_;
};

CycleConfig read_cycle(Section s) {
  CycleConfig c;
  c.period = s.millis("period_ms", c.period, 1.0, 10000.0);
  c.warmup_cycles = s.number<std::uint64_t>("warmup_cycles", c.warmup_cycles, 0, 1'000'000);
  c.late_threshold = s.millis("late_threshold_ms", c.late_threshold, 0.0, 10000.0);
  s.reject_unknown_keys();
  return c;
}

std::map<std::string, StageBudgetConfig, std::less<>> read_stages(Section s, Duration period) {
  std::map<std::string, StageBudgetConfig, std::less<>> stages;
  for (const std::string& name : s.keys()) {
    Section stage = s.section(name);
    if (!stage.has("budget_ms")) {
      throw ConfigError(std::string("stages.") + name + ".budget_ms: required");
    }
    StageBudgetConfig b;
    b.budget = stage.millis("budget_ms", Duration{}, 0.001, platform::to_ms(period));
    b.optional = stage.boolean("optional", false);
    stage.reject_unknown_keys();
    stages.emplace(name, b);
  }
  return stages;
}

platform::RealtimeOptions read_realtime(Section s) {
  platform::RealtimeOptions r;
  r.fifo_priority = s.number<int>("fifo_priority", 0, 0, 99);
  r.cpus = s.int_list("cpus", 0, CPU_SETSIZE - 1);
  r.lock_memory = s.boolean("lock_memory", false);
  r.prefault_stack_bytes = s.number<std::size_t>("prefault_stack_kib", 0, 0, 64 * 1024) * 1024;
  s.reject_unknown_keys();
  return r;
}

LidarConfig read_lidar(Section s) {
  LidarConfig l;
  l.max_points = s.number<std::size_t>("max_points", l.max_points, 1, std::size_t{1} << 24);
  l.range_m = s.number<float>("range_m", l.range_m, 1.0F, 1000.0F);
  l.z_min_m = s.number<float>("z_min_m", l.z_min_m, -100.0F, 100.0F);
  l.z_max_m = s.number<float>("z_max_m", l.z_max_m, -100.0F, 100.0F);
  if (l.z_min_m >= l.z_max_m) throw ConfigError("lidar.z_min_m must be below lidar.z_max_m");
  l.intensity_max = s.number<float>("intensity_max", l.intensity_max, 0.0F, 65535.0F);
  l.max_age = s.millis("max_age_ms", l.max_age, 1.0, 10000.0);
  s.reject_unknown_keys();
  return l;
}

ReplayConfig read_replay(Section s, const std::filesystem::path& base) {
  ReplayConfig r;
  for (const std::string& p : s.text_list("paths")) {
    const std::filesystem::path path(p);
    r.paths.push_back(path.is_absolute() ? path : base / path);
  }
  r.loop = s.boolean("loop", r.loop);
  s.reject_unknown_keys();
  return r;
}

PidGains read_pid(Section s, const PidGains& defaults) {
  PidGains g;
  g.kp = s.number<double>("kp", defaults.kp, 0.0, 100.0);
  g.ki = s.number<double>("ki", defaults.ki, 0.0, 100.0);
  g.kd = s.number<double>("kd", defaults.kd, 0.0, 100.0);
  g.window = s.number<std::size_t>("window", defaults.window, kMinPidWindow, kMaxPidWindow);
  s.reject_unknown_keys();
  return g;
}

// The ranges are the envelope the controller and the safety gate were tested in. The
// throttle bound is the safety gate's absolute limit (drivers/can/safety_gate.hpp, 0.75, the
// paper's maximum): a larger value would only be cut by the gate and counted as a fault.
ControlConfig read_control(Section s) {
  ControlConfig c;
  c.turn = read_pid(s.section("turn"), c.turn);
  c.speed = read_pid(s.section("speed"), c.speed);
  c.max_throttle = s.number<double>("max_throttle", c.max_throttle, 0.0, 0.75);
  c.brake_speed_m_s = s.number<double>("brake_speed_m_s", c.brake_speed_m_s, 0.0, 5.0);
  c.brake_ratio = s.number<double>("brake_ratio", c.brake_ratio, 1.0, 2.0);
  c.clip_delta_m_s = s.number<double>("clip_delta_m_s", c.clip_delta_m_s, 0.01, 10.0);
  c.waypoint_period_s = s.number<double>("waypoint_period_s", c.waypoint_period_s, 0.05, 2.0);
  c.aim_time_s = s.number<double>("aim_time_s", c.aim_time_s, 0.1, 5.0);
  c.aim_distance_m = s.number<double>("aim_distance_m", c.aim_distance_m, 0.0, 50.0);
  c.command_rate_hz = s.number<double>("command_rate_hz", c.command_rate_hz, 10.0, 100.0);
  s.reject_unknown_keys();
  return c;
}

platform::LogLevel read_log_level(Section s) {
  const std::string name = s.text("level", "info");
  const auto level = platform::parse_log_level(name.c_str());
  if (!level) throw ConfigError("logging.level: must be one of debug, info, warn, error, off; got '" + name + "'");
  s.reject_unknown_keys();
  return *level;
}

RuntimeConfig read_root(const YAML::Node& root, const std::filesystem::path& origin) {
  const std::string file = origin.string();
  Section s(root, "", file);
  RuntimeConfig c;
  c.source = origin;
  c.cycle = read_cycle(s.section("cycle"));
  c.stages = read_stages(s.section("stages"), c.cycle.period);
  c.arena_bytes = s.section("memory").number<std::size_t>("arena_mib", c.arena_bytes >> 20, 1, 64 * 1024) << 20;
  c.realtime = read_realtime(s.section("realtime"));
  c.log_level = read_log_level(s.section("logging"));
  c.lidar = read_lidar(s.section("lidar"));
  c.replay = read_replay(s.section("replay"), origin.parent_path());
  c.control = read_control(s.section("control"));
  s.reject_unknown_keys();
  return c;
}

}  // namespace

Expected<RuntimeConfig, InitError> parse_config(const std::string& yaml_text, const std::filesystem::path& origin) {
  try {
    const YAML::Node root = YAML::Load(yaml_text);
    if (!root.IsMap()) return platform::unexpected(InitError{origin.string() + ": the top level must be a mapping"});
    return read_root(root, origin);
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    // Messages from checks without a node position still start with the file name.
    if (what.rfind(origin.string(), 0) == 0) return platform::unexpected(InitError{what});
    return platform::unexpected(InitError{origin.string() + ": " + what});
  } catch (const YAML::Exception& e) {
    return platform::unexpected(InitError{origin.string() + ":" + std::to_string(e.mark.line + 1) + ":" +
                                          std::to_string(e.mark.column + 1) + ": not valid YAML: " + e.msg});
  }
}

Expected<RuntimeConfig, InitError> load_config(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) return platform::unexpected(InitError{file.string() + ": cannot open configuration file"});
  std::ostringstream text;
  text << in.rdbuf();
  return parse_config(text.str(), file);
}

}  // namespace s2d::runtime
