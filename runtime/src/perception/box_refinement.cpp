#include "s2d/runtime/perception/box_refinement.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <optional>

#include "s2d/runtime/perception/collaboration.hpp"

namespace s2d::runtime::perception {
namespace {

using platform::Errc;
using platform::Status;
using platform::unexpected;

// A point (metres) of agent a's frame in agent b's, through the warp's pixel matrix
// warp_matrix(profile, a, b), which takes a pixel of a to the pixel of b showing the same
// ground point: the box moves exactly as the features did.
void move_point(const PerceptionProfile& p, const std::array<float, 6>& m, float& x, float& y) noexcept {
  const float cell = p.grid.cell;
  const float u = (x - p.grid.x_min) / cell - 0.5F, v = (y - p.grid.y_min) / cell - 0.5F;
  x = p.grid.x_min + (m[0] * u + m[1] * v + m[2] + 0.5F) * cell;
  y = p.grid.y_min + (m[3] * u + m[4] * v + m[5] + 0.5F) * cell;
}

bool is_plane(kernels::ConstHwc m, std::int64_t rows, std::int64_t cols, std::int64_t channels) noexcept {
  return m.shape(0) == rows && m.shape(1) == cols && m.shape(2) == channels;
}

// The boxes' headings are axes (detection.hpp: sin 2yaw, cos 2yaw): kept in [-pi/2, pi/2).
float axis_angle(double yaw) noexcept {
  return static_cast<float>(yaw - std::numbers::pi * std::floor(yaw / std::numbers::pi + 0.5));
}

// The supporter that sees the box's cell with a higher confidence than the ego, the best of
// them; -1 when none does or the box's centre lies outside the grid.
int best_view(const PerceptionProfile& p, const RefineArgs& a, const kernels::Detection& d) noexcept {
  const kernels::PillarGrid& g = p.grid;
  const float fc = (d.x - g.x_min) / g.cell, fr = (d.y - g.y_min) / g.cell;
  if (!(fc >= 0.0F && fc < static_cast<float>(p.cols()) && fr >= 0.0F && fr < static_cast<float>(p.rows()))) return -1;
  const auto row = static_cast<std::int64_t>(fr), col = static_cast<std::int64_t>(fc);
  int best = -1;
  float conf = a.ego_confidence(row, col, 0);
  for (std::size_t j = 0; j < a.supporters.size(); ++j) {
    const float cj = a.supporters[j].confidence_in_ego(row, col, 0);
    if (cj > conf) {
      conf = cj;
      best = static_cast<int>(j);
    }
  }
  return best;
}

// The fused box `d` completed by supporter `v`'s own box near it (header comment); nullopt
// where the supporter's decoder has no box of that class there.
std::optional<kernels::Detection> completed(PerceptionModel& model, const v2x::Pose2D& ego_pose,
                                            const ReceivedView& v, const kernels::Detection& d) noexcept {
  const PerceptionProfile& p = model.profile();
  float sx = d.x, sy = d.y;
  move_point(p, warp_matrix(p, ego_pose, v.pose), sx, sy);
  const auto own = model.decode_near(v.features, sx, sy, d.cls);
  if (!own) return std::nullopt;
  const std::array<float, 6> to_ego = warp_matrix(p, v.pose, ego_pose);
  kernels::Detection box = *own;
  move_point(p, to_ego, box.x, box.y);
  box.x = 0.5F * (box.x + d.x);
  box.y = 0.5F * (box.y + d.y);
  // The matrix turns by the supporter's yaw less the ego's: what a supporter heading gains.
  box.yaw = axis_angle(static_cast<double>(own->yaw) + std::atan2(static_cast<double>(to_ego[3]),
                                                                   static_cast<double>(to_ego[0])));
  box.score = 0.5F * (d.score + own->score);
  box.cls = d.cls;
  return box;
}

Status check(const PerceptionProfile& p, const RefineArgs& a) noexcept {
  const std::int64_t H = p.rows(), W = p.cols();
  if (!is_plane(a.ego_confidence, H, W, 1)) {
    return Status(Errc::kInvalidArgument, "refine_boxes: ego confidence is not H x W x 1");
  }
  for (const ReceivedView& v : a.supporters) {
    if (!is_plane(v.features, H, W, p.feature_channels) || !is_plane(v.confidence_in_ego, H, W, 1)) {
      return Status(Errc::kInvalidArgument, "refine_boxes: a supporter's maps are not the profile's");
    }
  }
  if (a.kept.size() < a.detections.size()) return Status(Errc::kInvalidArgument, "refine_boxes: kept is short");
  return Status::ok();
}

}  // namespace

platform::Expected<RefineResult, Status> refine_boxes(PerceptionModel& model, const kernels::KernelTable& kernels,
                                                     const RefineArgs& a) noexcept {
  const PerceptionProfile& p = model.profile();
  if (Status s = check(p, a); !s.is_ok()) return unexpected(s);
  RefineResult result;
  for (kernels::Detection& d : a.detections) {
    const int j = best_view(p, a, d);
    if (j < 0) continue;
    if (const auto box = completed(model, a.ego_pose, a.supporters[static_cast<std::size_t>(j)], d)) {
      d = *box;
      ++result.refined;
    }
  }
  // NMS takes the boxes best first, and the scores have moved.
  std::sort(a.detections.begin(), a.detections.end(),
            [](const kernels::Detection& l, const kernels::Detection& r) { return l.score > r.score; });
  result.count = kernels.nms({a.detections, p.nms_iou, a.kept.first(a.detections.size())});
  for (std::size_t i = 0; i < result.count; ++i) a.detections[i] = a.detections[static_cast<std::size_t>(a.kept[i])];
  return result;
}

}  // namespace s2d::runtime::perception
