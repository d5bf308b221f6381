#pragma once
// The detection tail: candidates from the class heatmap, boxes from the regression map
// (CenterPoint style), and greedy rotated-box non-maximum suppression in the BEV plane.
//
// Regression map: 8 channels per class c at [8c, 8c + 8): dx, dy (offset of the centre
// inside the cell, in cells), z (metres), log length, log width, log height (metres), sin
// 2 yaw, cos 2 yaw. The centre is x = x_min + (col + 0.5 + dx) * cell, y = y_min + (row +
// 0.5 + dy) * cell; yaw = atan2(sin, cos) / 2, in (-pi/2, pi/2]: the box's axis, not which
// end is its front. The SIL's road users are symmetric boxes, so one sweep cannot tell
// front from back, and regressing (sin yaw, cos yaw) averaged the two answers of a crossing
// car to about (0, 0) (docs/architecture.md, "Heading as an axis").

#include <cstdint>
#include <span>

#include "s2d/kernels/tensor.hpp"

namespace s2d::kernels {

struct Candidate {
  float score = 0.0F;   // probability: sigmoid of the heatmap logit
  std::int32_t cell = 0;  // row * W + col
  std::int32_t cls = 0;
};

struct Detection {
  float x = 0.0F, y = 0.0F, z = 0.0F;
  float length = 0.0F, width = 0.0F, height = 0.0F;  // length along the heading
  float yaw = 0.0F;
  float score = 0.0F;
  std::int32_t cls = 0;
};

// Top-k of a heatmap of logits (H x W x C): the `out.size()` highest-scoring cells with
// sigmoid(logit) >= min_score, over all classes, in descending score; equal scores in
// ascending (cell, class) order, so the result is deterministic. Returns how many.
// Every variant scores with the same scalar sigmoid, 1 / (1 + exp(-logit)) in float, so
// every variant returns the same candidates bit for bit. NaN logits are never selected.
// H * W must fit in an int32 (cell indices).
struct TopKArgs {
  ConstHwc logits;
  float min_score = 0.1F;
  std::span<Candidate> out;
};
using TopKFn = std::size_t (*)(const TopKArgs& args) noexcept;

struct BoxGeometry {
  float x_min = -36.0F;
  float y_min = -12.0F;
  float cell = 0.125F;
};
// Decodes candidate i into out[i] for i < min(candidates.size(), out.size()). `regression`
// is the H x W x 8C map of the heatmap the candidates came from (same H and W). Sizes are
// exp of the regressed logarithms, not clamped: a model that regresses nonsense gets boxes
// that bev_iou treats as degenerate, never a crash.
void decode_boxes(std::span<const Candidate> candidates, ConstHwc regression, const BoxGeometry& geometry,
                  std::span<Detection> out) noexcept;

// Intersection over union of two boxes' BEV rectangles (exact, by polygon clipping in
// double precision). Symmetric up to rounding; 1 for identical boxes; 0 for disjoint boxes
// (0 up to rounding for boxes that only touch) and for degenerate ones: a length or width
// that is not positive, or a centre, size or yaw that is not finite.
[[nodiscard]] float bev_iou(const Detection& a, const Detection& b) noexcept;

// Greedy NMS over boxes sorted by descending score: a box is dropped when its BEV IoU with
// an already kept box of the same class exceeds `iou_threshold`. Writes the kept indices to
// `kept` in order and returns their count. Boxes are taken in the given order (the caller
// sorts them; top_k's output is sorted); only the first kMaxNmsBoxes are considered, and
// suppression stops once `kept` is full, so a smaller `kept` caps the number of detections.
// Every variant returns exactly the indices of the scalar reference.
inline constexpr std::size_t kMaxNmsBoxes = 512;
struct NmsArgs {
  std::span<const Detection> boxes;
  float iou_threshold = 0.1F;
  std::span<std::int32_t> kept;  // capacity >= boxes.size() to keep every survivor
};
using NmsFn = std::size_t (*)(const NmsArgs& args) noexcept;

}  // namespace s2d::kernels
