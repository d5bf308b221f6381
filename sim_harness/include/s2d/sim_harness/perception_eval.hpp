#pragma once
// Cooperative perception scored on the SIL's routes (DESIGN section 7, "Perception"): the
// ego and its supporters (vehicles and RSUs swept in the frame) run the trained perception
// model on their own sweeps, supporters send what the communication policy selects, the
// ego fuses and detects, and AP is counted against the ground truth in the ego's grid.
//
//   none        the ego's own detections (No Fusion)
//   max         every cell of every supporter, elementwise max (the ablation)
//   where2comm  the cells Where2Comm selects (R_ego * Conf_j >= p_thre, budget-capped),
//               attention fusion with confidence weights
//   full        every cell, attention fusion (the ideal-communication upper bound)
//
// Messages: a supporter's selection travels as V2X feature messages (at most
// kMaxFeatureCells cells each, so `full` takes several), which the ego's v2x::Validator
// checks before they are scattered (a message older than its 700 ms lifespan is refused).
// The weights of the attention are the sender's confidence map as its BSM carries it, at
// full resolution and not quantised to the BSM's 8 bits (a small optimism).
//
// Latency: each supporter's message is built from its sweep of the frame that is current at
// arrival, i.e. `delay` 0.1 s frames before the ego's, delay = round(tau / 100 ms) with tau
// from the channel model (DSRC over the message's bytes and distance, every random term
// drawn) or a fixed --latency-ms. A message later than the history holds is dropped (the
// runtime's rule: late V2X data is not fused). The request map a supporter answers is the
// ego's current one: Where2Comm's request travels in the BSM one cycle ahead, a small
// optimism that favours where2comm only under latency.
//
// Ground truth: every road user but the ego, and every parked vehicle (SensedFrame::objects),
// whose box centre lies in the ego's grid, in the ego's true sensor frame. A box that no
// agent of the frame hits with a LiDAR point is ignored (no policy could detect it); the
// second tally counts only boxes the ego itself hits with at least 20 points (the issue's
// check that the ego-only detector is a real one); the third only boxes hidden from the ego
// that another agent sees well (suite.hpp's OcclusionRule), so it shows what collaboration
// adds; the fourth counts every box again with the hidden ones all found, the ceiling of
// that.

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "s2d/runtime/perception/collaboration.hpp"
#include "s2d/runtime/v2x/channel_model.hpp"
#include "s2d/sim_harness/detection_metrics.hpp"
#include "s2d/sim_harness/scenario.hpp"

namespace s2d::sim {

enum class FusionPolicy : std::uint8_t { kNone, kMax, kWhere2Comm, kFull };
[[nodiscard]] std::string_view to_string(FusionPolicy policy) noexcept;
[[nodiscard]] std::optional<FusionPolicy> fusion_policy_by_name(std::string_view name) noexcept;

struct PerceptionEvalConfig {
  FusionPolicy policy = FusionPolicy::kNone;
  std::string weights_path;              // a safetensors file of the default profile
  std::uint64_t frames = 100;            // frames evaluated
  std::uint64_t seed = 3;                // route suite (or scenario) seed
  std::optional<ScenarioKind> scenario;  // routes of one kind instead of the suite
  int every = 5;                         // evaluate every N-th 0.1 s frame
  std::optional<double> latency_ms;      // fixed latency instead of the channel model
  double bandwidth_mhz = 20.0;           // b of the channel model and of the byte budget
  LocalisationNoise pose_noise;          // of every agent's reported pose
  float threshold = runtime::perception::kWhere2CommThreshold;
  // Fused boxes that a supporter sees better take that supporter's heading and size and the
  // mean of the two centres (runtime/perception/box_refinement.hpp); false: the fused
  // decoder's boxes as they are.
  bool refine_boxes = true;
  int max_delay_frames = 10;  // history kept per supporter (1 s)
  std::string dump_path;      // detection lines (detection_metrics.hpp); empty: none
};

struct PerceptionEvalResult {
  DetectionEvalResult all;          // ground truth some agent hits; the rest ignored
  DetectionEvalResult ego_visible;  // ground truth the ego hits with >= 20 points
  // Ground truth hidden from the ego (< 5 of its points) that another agent hits with >= 20
  // (the harness's occlusion rule): what only collaboration can find.
  DetectionEvalResult occluded;
  // Every box, as `all`, with a perfect detection added on each hidden box: with policy none,
  // the ceiling of what finding the hidden road users can add over No Fusion (a detection the
  // run already had on such a box then counts as a duplicate).
  DetectionEvalResult with_hidden_found;
  std::uint64_t frames = 0;
  std::uint64_t messages = 0;           // supporter messages fused
  std::uint64_t late_messages = 0;      // dropped: later than the history
  std::uint64_t rejected_messages = 0;  // feature messages v2x::Validator refused (stale, ...)
  std::uint64_t bytes = 0;              // feature bytes sent over all frames
  std::uint64_t cells_sent = 0;
  std::uint64_t cells_offered = 0;  // messages x H x W
  std::uint64_t refined_boxes = 0;  // fused boxes that took a supporter's geometry
  double latency_ms_sum = 0.0;
  std::uint64_t delay_frames_sum = 0;
  std::string routes;   // the routes the frames came from, comma-separated
  double wall_s = 0.0;  // not deterministic: never in the JSON

  [[nodiscard]] double bytes_per_frame() const noexcept {
    return frames ? static_cast<double>(bytes) / static_cast<double>(frames) : 0.0;
  }
  [[nodiscard]] double cells_share() const noexcept {
    return cells_offered ? static_cast<double>(cells_sent) / static_cast<double>(cells_offered) : 0.0;
  }
};

using EvalProgress = std::function<void(std::uint64_t done, std::uint64_t total, const std::string& route)>;

[[nodiscard]] platform::Expected<PerceptionEvalResult, InitError> evaluate_perception(
    std::shared_ptr<const Town> town, const PerceptionEvalConfig& config, const EvalProgress& progress = {});

// The JSON of the issue: policy, composite_ap, ap (by class, then IoU "0.3"/"0.5"/"0.7"),
// bytes_per_frame, log2_bytes, cells_share, frames, and the configuration and tallies.
[[nodiscard]] std::string perception_eval_json(const PerceptionEvalResult& result, const PerceptionEvalConfig& config);

}  // namespace s2d::sim
