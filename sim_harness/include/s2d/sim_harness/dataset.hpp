#pragma once
// Datasets for training: one file per frame in the safetensors format (an 8-byte header
// length, a JSON header, raw little-endian tensors), which Python reads with numpy and the
// standard library alone (tools/sil/sil_dataset.py), no pickles. The layout is documented
// in docs/sil_dataset.md; `kDatasetFormatVersion` changes whenever it does.
//
// A dataset directory holds meta.json (format version, seed, scenario or route, LiDAR
// spec, classes, agents, frame count, generation speed) and frames/NNNNNN.safetensors.

#include <array>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "s2d/platform/status.hpp"
#include "s2d/runtime/point_cloud.hpp"
#include "s2d/sim_harness/geometry.hpp"

namespace s2d::sim {

inline constexpr int kDatasetFormatVersion = 1;
inline constexpr std::size_t kExpertWaypoints = 10;

enum class DatasetAgentKind : std::uint8_t { kEgo, kVehicle, kRsu };
enum class DatasetClass : std::uint8_t { kVehicle, kBicycle, kPedestrian };

// One ground-truth object of a frame, in the world frame.
struct DatasetBox {
  std::int32_t track_id = 0;
  DatasetClass cls = DatasetClass::kVehicle;
  Box3 box;
  Vec2 velocity;
};

// One agent's view of a frame. `visibility[k]` is the number of this agent's LiDAR points
// on boxes[k] of the frame; `labels` (optional, same length as points) names what each
// point hit: a track id, or -1 for the ground and static obstacles.
struct DatasetAgent {
  std::int32_t id = 0;
  DatasetAgentKind kind = DatasetAgentKind::kEgo;
  Pose2 true_pose;
  Pose2 reported_pose;
  double sensor_height = 1.8;
  std::span<const runtime::PointXYZI> points;  // sensor frame
  std::span<const std::int32_t> labels;
  std::span<const std::uint32_t> visibility;
};

struct DatasetFrame {
  std::uint64_t index = 0;
  double time_s = 0.0;      // since the start of its route
  std::string route;        // the scenario or suite route the frame comes from (may be empty)
  std::span<const DatasetAgent> agents;  // agents[0] is the ego
  std::span<const DatasetBox> boxes;
  double ego_speed = 0.0;
  // The expert's plan in the ego frame (x forward, y left): 10 waypoints 0.5 s apart and
  // the navigation target.
  std::array<Vec2, kExpertWaypoints> expert_waypoints{};
  Vec2 navigation_target;
};

struct DatasetMeta {
  std::uint64_t seed = 0;
  std::string source;     // the scenario or route the frames come from
  std::string lidar;      // the LiDAR spec, as JSON text
  double frame_interval_s = 0.1;
};

class DatasetWriter {
 public:
  // Creates `directory` (and frames/ in it); refuses a directory that already holds a
  // dataset, so nothing is overwritten by accident.
  [[nodiscard]] static platform::Expected<DatasetWriter, platform::InitError> create(
      const std::filesystem::path& directory, const DatasetMeta& meta);

  [[nodiscard]] platform::Expected<void, platform::InitError> write(const DatasetFrame& frame);
  // Writes meta.json with the frame count and `frames_per_second` of generation.
  [[nodiscard]] platform::Expected<void, platform::InitError> finish(double frames_per_second);

  [[nodiscard]] std::uint64_t frames_written() const noexcept { return frames_; }

 private:
  DatasetWriter(std::filesystem::path directory, DatasetMeta meta) : directory_(std::move(directory)), meta_(std::move(meta)) {}

  std::filesystem::path directory_;
  DatasetMeta meta_;
  std::uint64_t frames_ = 0;
  std::vector<std::string> agent_kinds_;  // of the first frame, for meta.json
};

[[nodiscard]] const char* dataset_class_name(DatasetClass cls) noexcept;
[[nodiscard]] const char* dataset_agent_kind_name(DatasetAgentKind kind) noexcept;

}  // namespace s2d::sim
