#pragma once
// Boxes of the fused map, completed by the agent that sees them best.
//
// A supporter's features code a box's sub-cell offset and heading in the supporter's own
// axes and cells. Warped into the ego's grid (bilinear, turned by the two agents' relative
// yaw) they no longer say which way the box points, nor exactly where in the ego's cell it
// lies: the fused decoder, which sees only features, turns a bicycle that a crossing
// supporter sees towards the ego's axis and places a pedestrian hidden from the ego about
// 0.1 m off, where a pedestrian's box falls below IoU 0.5 (docs/architecture.md, "Boxes
// from the agent that sees them"). So every fused box that some supporter sees with a higher
// confidence than the ego is completed by that supporter's own box: the ego's decoder run on
// the supporter's received map, in the supporter's grid, near the fused box's centre
// (PerceptionModel::decode_near), brought into the ego frame with the two REPORTED poses
// (as the features are). The box takes its heading and size from it, and the mean of the
// two centres: both estimate one centre with errors of about the same size and from
// different inputs (the fused decoder places the suite's bicycles 0.09 m off at the median,
// a single view 0.10-0.13 m). Its score becomes the mean of the two scores: attention over
// an ego that sees nothing there dilutes the fused score (0.27 where the ego alone scores
// 0.81), and the supporter's own score is from a view that sees the road user. The class
// stays the fused one. Then the boxes are sorted by score and go through the profile's NMS
// again, as two fused boxes may have come onto one road user.
//
// noexcept and allocation-free; `kept` is the caller's.

#include <cstddef>
#include <cstdint>
#include <span>

#include "s2d/kernels/detection.hpp"
#include "s2d/kernels/kernel_table.hpp"
#include "s2d/kernels/tensor.hpp"
#include "s2d/runtime/perception/perception_model.hpp"
#include "s2d/runtime/v2x/messages.hpp"

namespace s2d::runtime::perception {

// One supporter's part in the refinement.
struct ReceivedView {
  kernels::ConstHwc features;          // H x W x D in the sender's grid, 0 where nothing was sent
  kernels::ConstHwc confidence_in_ego;  // its Conf_j warped into the ego's grid, H x W x 1
  v2x::Pose2D pose;                     // the sender's reported pose at its sweep
};

struct RefineArgs {
  std::span<kernels::Detection> detections;  // the fused decode's; refined and re-sorted in place
  kernels::ConstHwc ego_confidence;          // the ego's own Conf, H x W x 1
  v2x::Pose2D ego_pose;                      // the ego's reported pose
  std::span<const ReceivedView> supporters;
  std::span<std::int32_t> kept;  // NMS scratch, detections.size() entries
};

struct RefineResult {
  std::size_t count = 0;    // detections kept after the second NMS (the first `count` of them)
  std::size_t refined = 0;  // boxes that took a supporter's geometry
};

// kInvalidArgument on maps of the wrong shape or a short `kept`.
[[nodiscard]] platform::Expected<RefineResult, platform::Status> refine_boxes(PerceptionModel& model,
                                                                             const kernels::KernelTable& kernels,
                                                                             const RefineArgs& args) noexcept;

}  // namespace s2d::runtime::perception
