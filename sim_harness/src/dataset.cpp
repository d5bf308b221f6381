#include "s2d/sim_harness/dataset.hpp"

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "s2d/runtime/safetensors.hpp"

namespace s2d::sim {

namespace {

using platform::Expected;
using platform::InitError;
using platform::unexpected;
using runtime::DType;
using runtime::TensorToWrite;

// The tensors of one frame reference these buffers until the file is written.
struct FrameTensors {
  std::vector<TensorToWrite> tensors;
  std::vector<std::vector<float>> floats;
  std::vector<std::vector<double>> doubles;
  std::vector<std::vector<std::int32_t>> ints;

  template <class T>
  void add(const std::string& name, DType dtype, std::vector<std::int64_t> shape, std::vector<T> values,
           std::vector<std::vector<T>>& store) {
    store.push_back(std::move(values));
    const std::vector<T>& kept = store.back();
    tensors.push_back({name, dtype, std::move(shape), std::as_bytes(std::span<const T>(kept))});
  }
  template <class T>
  void add_view(const std::string& name, DType dtype, std::vector<std::int64_t> shape, std::span<const T> values) {
    tensors.push_back({name, dtype, std::move(shape), std::as_bytes(values)});
  }
};

std::vector<double> pose_values(const Pose2& p) { return {p.x, p.y, p.yaw}; }

void add_boxes(FrameTensors& t, std::span<const DatasetBox> boxes) {
  std::vector<float> geometry;
  std::vector<std::int32_t> classes, ids;
  for (const DatasetBox& b : boxes) {
    // Centre of the box (not of its base), as detection labels give it.
    for (double v : {b.box.pose.x, b.box.pose.y, b.box.z_base + 0.5 * b.box.height, b.box.length, b.box.width,
                     b.box.height, b.box.pose.yaw, b.velocity.x, b.velocity.y}) {
      geometry.push_back(static_cast<float>(v));
    }
    classes.push_back(static_cast<std::int32_t>(b.cls));
    ids.push_back(b.track_id);
  }
  const auto m = static_cast<std::int64_t>(boxes.size());
  t.add("boxes", DType::kF32, {m, 9}, std::move(geometry), t.floats);
  t.add("boxes.class", DType::kI32, {m}, std::move(classes), t.ints);
  t.add("boxes.track_id", DType::kI32, {m}, std::move(ids), t.ints);
}

Expected<void, InitError> add_agent(FrameTensors& t, std::size_t index, const DatasetAgent& a, std::size_t boxes) {
  const std::string prefix = "agent" + std::to_string(index) + ".";
  if (!a.labels.empty() && a.labels.size() != a.points.size()) {
    return unexpected(InitError{"dataset: agent " + std::to_string(a.id) + " has " + std::to_string(a.labels.size()) +
                                " labels for " + std::to_string(a.points.size()) + " points"});
  }
  if (a.visibility.size() != boxes) {
    return unexpected(InitError{"dataset: agent " + std::to_string(a.id) + " has visibility for " +
                                std::to_string(a.visibility.size()) + " boxes, the frame has " + std::to_string(boxes)});
  }
  const auto n = static_cast<std::int64_t>(a.points.size());
  t.add_view(prefix + "points", DType::kF32, {n, 4},
             std::span<const float>(reinterpret_cast<const float*>(a.points.data()), a.points.size() * 4));
  if (!a.labels.empty()) t.add_view(prefix + "labels", DType::kI32, {n}, a.labels);
  t.add(prefix + "pose_true", DType::kF64, {3}, pose_values(a.true_pose), t.doubles);
  t.add(prefix + "pose_reported", DType::kF64, {3}, pose_values(a.reported_pose), t.doubles);
  std::vector<std::int32_t> visibility(a.visibility.begin(), a.visibility.end());
  t.add(prefix + "visibility", DType::kI32, {static_cast<std::int64_t>(boxes)}, std::move(visibility), t.ints);
  return {};
}

std::string frame_name(std::uint64_t index) {
  char name[32];
  std::snprintf(name, sizeof name, "%06llu.safetensors", static_cast<unsigned long long>(index));
  return name;
}

}  // namespace

const char* dataset_class_name(DatasetClass cls) noexcept {
  switch (cls) {
    case DatasetClass::kVehicle: return "vehicle";
    case DatasetClass::kBicycle: return "bicycle";
    case DatasetClass::kPedestrian: return "pedestrian";
  }
  return "unknown";
}

const char* dataset_agent_kind_name(DatasetAgentKind kind) noexcept {
  switch (kind) {
    case DatasetAgentKind::kEgo: return "ego";
    case DatasetAgentKind::kVehicle: return "vehicle";
    case DatasetAgentKind::kRsu: return "rsu";
  }
  return "unknown";
}

Expected<DatasetWriter, InitError> DatasetWriter::create(const std::filesystem::path& directory, const DatasetMeta& meta) {
  std::error_code error;
  if (std::filesystem::exists(directory / "meta.json", error)) {
    return unexpected(InitError{directory.string() + ": already holds a dataset (meta.json); choose another directory"});
  }
  std::filesystem::create_directories(directory / "frames", error);
  if (error) return unexpected(InitError{directory.string() + ": cannot create: " + error.message()});
  return DatasetWriter(directory, meta);
}

Expected<void, InitError> DatasetWriter::write(const DatasetFrame& frame) {
  if (frame.agents.empty() || frame.agents.front().kind != DatasetAgentKind::kEgo) {
    return unexpected(InitError{"dataset: a frame needs the ego as its first agent"});
  }
  FrameTensors t;
  add_boxes(t, frame.boxes);
  for (std::size_t i = 0; i < frame.agents.size(); ++i) {
    if (auto added = add_agent(t, i, frame.agents[i], frame.boxes.size()); !added) return added;
  }
  std::vector<float> waypoints;
  for (const Vec2& w : frame.expert_waypoints) {
    waypoints.push_back(static_cast<float>(w.x));
    waypoints.push_back(static_cast<float>(w.y));
  }
  t.add("expert.waypoints", DType::kF32, {static_cast<std::int64_t>(kExpertWaypoints), 2}, std::move(waypoints), t.floats);
  t.add("expert.target", DType::kF32, {2},
        std::vector<float>{static_cast<float>(frame.navigation_target.x), static_cast<float>(frame.navigation_target.y)},
        t.floats);
  t.add("ego.speed", DType::kF32, {1}, std::vector<float>{static_cast<float>(frame.ego_speed)}, t.floats);

  nlohmann::json agents = nlohmann::json::array();
  std::vector<std::string> kinds;
  for (const DatasetAgent& a : frame.agents) {
    agents.push_back({{"id", a.id}, {"kind", dataset_agent_kind_name(a.kind)}, {"sensor_height", a.sensor_height}});
    kinds.push_back(dataset_agent_kind_name(a.kind));
  }
  if (frames_ == 0) agent_kinds_ = kinds;
  const std::map<std::string, std::string> metadata = {
      {"format_version", std::to_string(kDatasetFormatVersion)},
      {"frame", std::to_string(frame.index)},
      {"time_s", nlohmann::json(frame.time_s).dump()},
      {"route", frame.route},
      {"agents", agents.dump()},
  };
  const std::filesystem::path path = directory_ / "frames" / frame_name(frame.index);
  if (auto written = runtime::write_safetensors(path.string(), t.tensors, metadata); !written) return written;
  frames_ += 1;
  return {};
}

Expected<void, InitError> DatasetWriter::finish(double frames_per_second) {
  nlohmann::ordered_json meta = {
      {"format_version", kDatasetFormatVersion},
      {"seed", meta_.seed},
      {"source", meta_.source},
      {"frames", frames_},
      {"frame_interval_s", meta_.frame_interval_s},
      {"classes", {"vehicle", "bicycle", "pedestrian"}},
      {"agent_kinds", agent_kinds_},
      {"lidar", meta_.lidar.empty() ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json::parse(meta_.lidar)},
      {"generation_frames_per_second", frames_per_second},
      {"layout", "docs/sil_dataset.md"},
  };
  std::ofstream out(directory_ / "meta.json");
  out << meta.dump(2) << "\n";
  if (!out) return unexpected(InitError{(directory_ / "meta.json").string() + ": cannot write"});
  return {};
}

}  // namespace s2d::sim
