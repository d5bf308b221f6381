#pragma once
// Perception metric: object-detection average precision on BEV rotated boxes, as the
// evaluation of V2Xverse (and OpenCOOD, which it inherits) computes it. Source, cited as [EV]:
//   CollaborativePerception/V2Xverse opencood/utils/eval_utils.py: caluclate_tp_fp (matching),
//   calculate_ap (global sort, cumulative counts) and voc_ap (all-point interpolation).
//
// Per class and per IoU threshold, frame by frame: the detections of the class, by descending
// score, are matched greedily to the not-yet-matched ground-truth box of that class with the
// highest BEV IoU (kernels::bev_iou, exact rotated-rectangle IoU). The match is a true
// positive when that IoU is >= the threshold: [EV] counts a false positive when
// `np.max(ious) < iou_thresh`, so an IoU equal to the threshold matches (not `>`). Ties in
// IoU go to the box given first, as np.argmax does.
// After all frames, the (score, tp) records of a class are sorted globally by descending
// score (a stable sort: equal scores keep frame order, then the per-frame order; [EV]'s
// np.argsort is not stable, so its order among equal scores is unspecified), giving
// cumulative precision and recall, and AP by all-point interpolation [EV voc_ap]:
//   mrec = [0, rec..., 1], mpre = [0, prec..., 0], mpre made non-increasing from the right,
//   AP = sum over i >= 1 with mrec[i] != mrec[i-1] of (mrec[i] - mrec[i-1]) * mpre[i].
//
// Edge cases: a class with no (cared-for) ground truth over all frames has no AP (recall is
// 0 / 0; [EV] divides by zero): it is reported absent (ClassAp::present false, JSON null),
// never NaN. A class with ground truth but no detections (or no true positive) has AP 0.
// Detections in a frame without ground truth of their class are false positives, as in
// [EV] caluclate_tp_fp with an empty ground-truth tensor ([EV]'s multi-class variant instead
// skips a class in a frame whose ground-truth tensor is None; that is not reproduced).
//
// Ignored ground truth (for example objects no sensor saw): a detection first tries the
// cared-for boxes as above; when none matches at the threshold it tries the not-yet-matched
// ignored boxes the same way (highest IoU, >= threshold), and a detection matched to one is
// dropped: neither TP nor FP, and not ranked. Each ignored box absorbs at most one detection,
// as a cared-for box does, so a duplicate on an ignored box is a false positive like a
// duplicate on a cared-for box. Ignored boxes never count as ground truth.
//
// Composite AP (the definition): 0.3 AP@0.3 + 0.3 AP@0.5 + 0.4 AP@0.7, per class.
// Class merge: 0.4 vehicle + 0.4 bicycle + 0.2 pedestrian, for each IoU and for the
// composite. A class without ground truth has no AP, so the merge renormalises the weights
// over the classes present (sum of w_c AP_c over present classes / sum of their w_c) and
// reports which classes were present; with every class present this is exactly the 0.4 /
// 0.4 / 0.2 merge. With no class present the merge is absent too.
//
// Classes: 0 vehicle, 1 bicycle, 2 pedestrian (the runtime's C = 3). A detection whose class
// is outside 0..2 or whose score is not finite, and a ground-truth box whose class is outside
// 0..2, is rejected: counted, never evaluated. Degenerate geometry is left to bev_iou (IoU 0).
//
// Evaluation code, not the cycle path: it allocates. Cost per frame and class is one IoU per
// (detection, ground-truth box) pair, shared by the three thresholds; result() sorts
// O(n log n) over the ranked detections.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "s2d/kernels/detection.hpp"
#include "s2d/platform/status.hpp"

namespace s2d::sim {

inline constexpr std::size_t kDetectionClassCount = 3;  // vehicle, bicycle, pedestrian
inline constexpr std::size_t kApIouCount = 3;

// The paper's IoU thresholds, the composite's weights over them, and the class merge's
// weights (vehicle, bicycle, pedestrian).
inline constexpr std::array<double, kApIouCount> kApIouThresholds{0.3, 0.5, 0.7};
inline constexpr std::array<double, kApIouCount> kCompositeIouWeights{0.3, 0.3, 0.4};
inline constexpr std::array<double, kDetectionClassCount> kClassMergeWeights{0.4, 0.4, 0.2};

// "vehicle", "bicycle", "pedestrian"; empty for any other class.
[[nodiscard]] std::string_view detection_class_name(std::int32_t cls) noexcept;

// One ranked detection: its score and whether it was a true positive.
struct ScoredMatch {
  float score = 0.0F;
  bool tp = false;
};

// AP of ranked detections against `ground_truths` boxes: stable sort by descending score,
// then all-point interpolation as above. Absent (nullopt) when ground_truths is 0.
[[nodiscard]] std::optional<double> average_precision(std::span<const ScoredMatch> matches,
                                                      std::uint64_t ground_truths);

// 0.3 / 0.3 / 0.4 over AP@0.3, AP@0.5, AP@0.7.
[[nodiscard]] double composite_ap(const std::array<double, kApIouCount>& ap) noexcept;

struct ClassCounts {
  std::uint64_t ground_truths = 0;          // cared-for boxes: the recall denominator
  std::uint64_t ignored_ground_truths = 0;
  std::uint64_t detections = 0;             // accepted detections of the class
  std::array<std::uint64_t, kApIouCount> tp{};
  std::array<std::uint64_t, kApIouCount> fp{};
  std::array<std::uint64_t, kApIouCount> dropped{};  // matched an ignored box
  friend constexpr bool operator==(const ClassCounts&, const ClassCounts&) noexcept = default;
};

struct ClassAp {
  bool present = false;                 // the class has ground truth; else ap is meaningless (0)
  std::array<double, kApIouCount> ap{};
  double composite = 0.0;
};

struct MergedAp {
  bool present = false;                                     // at least one class present
  std::array<bool, kDetectionClassCount> classes_present{}; // which classes the merge used
  std::array<double, kApIouCount> ap{};
  double composite = 0.0;
};

struct DetectionEvalResult {
  std::array<double, kApIouCount> iou_thresholds = kApIouThresholds;
  std::uint64_t frames = 0;
  std::array<ClassAp, kDetectionClassCount> classes{};  // indexed by class
  std::array<ClassCounts, kDetectionClassCount> counts{};
  MergedAp merged;
  std::uint64_t rejected_detections = 0;     // class outside 0..2 or non-finite score
  std::uint64_t rejected_ground_truths = 0;  // class outside 0..2 (cared-for or ignored)
};

class DetectionEvaluator {
 public:
  // The paper's thresholds 0.3, 0.5, 0.7.
  DetectionEvaluator() = default;
  // Other thresholds (same composite weights, by position): each must be finite and in
  // (0, 1].
  [[nodiscard]] static platform::Expected<DetectionEvaluator, platform::InitError> create(
      const std::array<double, kApIouCount>& iou_thresholds);

  // One frame: detections and ground truth in the same BEV frame. `ignored_ground_truth`
  // may be empty. Ground-truth scores are not read.
  void add_frame(std::span<const kernels::Detection> detections,
                 std::span<const kernels::Detection> ground_truth,
                 std::span<const kernels::Detection> ignored_ground_truth = {});

  // AP, composite and merge over every frame added so far (may be called at any time).
  [[nodiscard]] DetectionEvalResult result() const;

  [[nodiscard]] const std::array<double, kApIouCount>& iou_thresholds() const noexcept { return thresholds_; }

 private:
  explicit DetectionEvaluator(const std::array<double, kApIouCount>& t) noexcept : thresholds_(t) {}

  void add_class(std::int32_t cls, std::span<const kernels::Detection> detections,
                 std::span<const kernels::Detection> ground_truth,
                 std::span<const kernels::Detection> ignored_ground_truth);

  std::array<double, kApIouCount> thresholds_ = kApIouThresholds;
  std::uint64_t frames_ = 0;
  // Ranked records, [class][iou], in the order they were matched.
  std::array<std::array<std::vector<ScoredMatch>, kApIouCount>, kDetectionClassCount> matches_{};
  std::array<ClassCounts, kDetectionClassCount> counts_{};
  std::uint64_t rejected_detections_ = 0;
  std::uint64_t rejected_ground_truths_ = 0;
};

// JSON document: iou_thresholds, frames, per class (by name) ap30/ap50/ap70 (keyed by the
// thresholds' percent) and composite (null when absent) with the counts, merged (same keys,
// plus classes_present), rejected counts.
[[nodiscard]] std::string detection_json(const DetectionEvalResult& result);

// ---------------------------------------------------------------------------------------
// Dump format (`--dump-detections FILE`): text, one line per box, fields separated by one
// space, numbers with %.4f:
//   frame <index> <role> <class> <x> <y> <z> <length> <width> <height> <yaw> <score>
// role is det, gt or ignored; class is vehicle, bicycle or pedestrian (any other class as
// its decimal number); x, y, z, length, width, height in metres, yaw in radians, all in the
// evaluation's BEV frame (a detection's yaw is its axis, in (-pi/2, pi/2]: detection.hpp;
// ground truth keeps its heading); score as stored (ground truth: whatever the caller left
// there, normally 0). Lines starting with '#' are comments; a file starts with
// kDetectionLinesHeader. Within a frame: detections, then ground truth, then ignored, each in
// the order given.
inline constexpr std::string_view kDetectionLinesHeader =
    "# frame <index> det|gt|ignored <class> x y z length width height yaw score\n";

enum class BoxRole : std::uint8_t { kDetection, kGroundTruth, kIgnored };
[[nodiscard]] std::string_view to_string(BoxRole role) noexcept;  // det, gt, ignored

// Appends the lines of one frame to `out` (no header).
void write_detection_lines(std::string& out, std::uint64_t frame, std::span<const kernels::Detection> detections,
                           std::span<const kernels::Detection> ground_truth,
                           std::span<const kernels::Detection> ignored_ground_truth);

struct DetectionLine {
  std::uint64_t frame = 0;
  BoxRole role = BoxRole::kDetection;
  kernels::Detection box;
};

// Parses one box line (no comment, no trailing newline needed): error for anything else.
[[nodiscard]] platform::Expected<DetectionLine, platform::InitError> parse_detection_line(std::string_view line);

}  // namespace s2d::sim
