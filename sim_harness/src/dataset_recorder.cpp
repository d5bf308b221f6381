#include "s2d/sim_harness/dataset_recorder.hpp"

#include <algorithm>
#include <limits>
#include <span>

#include <nlohmann/json.hpp>

namespace s2d::sim {

namespace {

static_assert(kWaypointCount == kExpertWaypoints, "the dataset stores the expert's whole plan");

constexpr std::size_t kNoBox = std::numeric_limits<std::size_t>::max();

DatasetClass dataset_class(ActorClass cls) noexcept {
  switch (cls) {
    case ActorClass::kBicycle: return DatasetClass::kBicycle;
    case ActorClass::kPedestrian: return DatasetClass::kPedestrian;
    case ActorClass::kVehicle: break;
  }
  return DatasetClass::kVehicle;
}

// Track ids stay, parked vehicles' too (they are boxes, `parked_ids` ascending); other
// static obstacles (kStaticIdBase + index) and the ground are -1.
std::int32_t dataset_label(std::int32_t label, std::span<const std::int32_t> parked_ids) noexcept {
  if (label >= 0 && label < kStaticIdBase) return label;
  return std::binary_search(parked_ids.begin(), parked_ids.end(), label) ? label : -1;
}

}  // namespace

std::string lidar_spec_json(const LidarSpec& spec) {
  const nlohmann::ordered_json j = {
      {"beams", spec.beams},
      {"azimuth_steps", spec.azimuth_steps},
      {"elevation_max_deg", spec.elevation_max_deg},
      {"elevation_min_deg", spec.elevation_min_deg},
      {"max_range_m", spec.max_range},
      {"min_range_m", spec.min_range},
      {"range_noise_sigma_m", spec.range_noise_sigma},
      {"dropout_probability", spec.dropout_probability},
  };
  return j.dump();
}

platform::Expected<void, platform::InitError> DatasetRecorder::record(const FrameView& view, std::uint64_t index) {
  if (!view.frame) return platform::unexpected(platform::InitError{"dataset: a frame without sensing"});
  const SensedFrame& f = *view.frame;
  const World& w = view.scenario.world;
  const int ego = view.scenario.ego;
  const AgentSweep* ego_sweep = f.sweep_of(ego);
  if (!ego_sweep) return platform::unexpected(platform::InitError{"dataset: the ego was not swept in this frame"});

  boxes_.clear();
  parked_ids_.clear();
  box_of_object_.assign(f.objects.size(), kNoBox);
  for (std::size_t j = 0; j < f.objects.size(); ++j) {
    const ObjectState& o = f.objects[j];
    if (o.agent && o.agent_index == ego) continue;
    if (o.parked) parked_ids_.push_back(static_cast<std::int32_t>(o.track_id));
    box_of_object_[j] = boxes_.size();
    boxes_.push_back({static_cast<std::int32_t>(o.track_id), dataset_class(o.cls), o.box, o.velocity});
  }

  std::vector<const AgentSweep*> order{ego_sweep};
  for (const AgentSweep& s : f.sweeps)
    if (s.agent != ego) order.push_back(&s);
  agents_.resize(order.size());
  labels_.resize(order.size());
  visibility_.resize(order.size());
  for (std::size_t i = 0; i < order.size(); ++i) {
    const AgentSweep& s = *order[i];
    const Agent& a = w.agent(s.agent);
    labels_[i].resize(s.labels.size());
    for (std::size_t p = 0; p < s.labels.size(); ++p) labels_[i][p] = dataset_label(s.labels[p], parked_ids_);
    visibility_[i].assign(boxes_.size(), 0);
    for (std::size_t j = 0; j < f.objects.size(); ++j)
      if (box_of_object_[j] != kNoBox) visibility_[i][box_of_object_[j]] = s.object_hits[j];
    DatasetAgent& d = agents_[i];
    d.id = static_cast<std::int32_t>(a.track_id);
    d.kind = i == 0 ? DatasetAgentKind::kEgo : a.is_vehicle() ? DatasetAgentKind::kVehicle : DatasetAgentKind::kRsu;
    d.true_pose = s.true_pose;
    d.reported_pose = s.reported_pose;
    d.sensor_height = s.sensor_height;
    d.points = s.points;
    d.labels = labels_[i];
    d.visibility = visibility_[i];
  }

  DatasetFrame frame;
  frame.index = index;
  frame.time_s = f.time_s;
  frame.route = view.scenario.spec.name;
  frame.agents = agents_;
  frame.boxes = boxes_;
  frame.ego_speed = w.agent(ego).state.speed_m_s;
  for (std::size_t k = 0; k < kExpertWaypoints; ++k) frame.expert_waypoints[k] = view.ego_plan.waypoints[k];
  frame.navigation_target = view.ego_plan.target_point;
  return writer_->write(frame);
}

}  // namespace s2d::sim
