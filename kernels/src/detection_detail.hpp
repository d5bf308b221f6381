#pragma once
// Pieces of the detection tail shared by the reference and the SIMD variants, so that the
// variants differ only in how fast they get there, never in what they return.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <span>

#include "s2d/kernels/detection.hpp"
#include "scalar_math.hpp"

namespace s2d::kernels::detail {

// The output order of top_k: descending score, then ascending (cell, class). A strict total
// order over distinct (cell, class) pairs, so the selection does not depend on the order in
// which a variant visits the heatmap.
// Bitwise, not short-circuit: the heap compares random candidates, whose branches the CPU
// cannot predict (scores are never NaN here: only scores >= min_score are offered).
[[nodiscard]] inline bool ranks_before(const Candidate& a, const Candidate& b) noexcept {
  const bool same_score = a.score == b.score;
  const bool same_cell = a.cell == b.cell;
  return (a.score > b.score) | (same_score & (a.cell < b.cell)) | (same_score & same_cell & (a.cls < b.cls));
}

// Keeps the best `out.size()` candidates offered, in `out` itself (a std:: heap whose top
// is the worst kept), so selection needs no memory beyond the caller's output.
class TopKSelector {
 public:
  explicit TopKSelector(std::span<Candidate> out) noexcept : out_(out) {}

  // True when `c` was kept (for now).
  bool offer(const Candidate& c) noexcept {
    if (count_ < out_.size()) {
      out_[count_++] = c;
      std::push_heap(out_.begin(), out_.begin() + static_cast<std::ptrdiff_t>(count_), RanksBefore{});
      return true;
    }
    if (count_ == 0 || !ranks_before(c, out_[0])) return false;
    replace_worst(c);
    return true;
  }

  // Sorts what was kept into the output order and returns how many.
  std::size_t finish() noexcept {
    std::sort_heap(out_.begin(), out_.begin() + static_cast<std::ptrdiff_t>(count_), RanksBefore{});
    return count_;
  }

  [[nodiscard]] bool full() const noexcept { return count_ == out_.size() && count_ > 0; }
  // The worst candidate kept so far; only when full().
  [[nodiscard]] const Candidate& worst() const noexcept { return out_[0]; }

 private:
  // A function object, so the heap algorithms inline the comparison.
  struct RanksBefore {
    bool operator()(const Candidate& a, const Candidate& b) const noexcept { return ranks_before(a, b); }
  };

  // One sift-down from the top: half the work of pop_heap + push_heap, same heap invariant
  // (a parent never ranks before its children).
  void replace_worst(const Candidate& c) noexcept {
    std::size_t hole = 0;
    for (;;) {
      std::size_t child = 2 * hole + 1;
      if (child >= count_) break;
      if (child + 1 < count_) child += ranks_before(out_[child], out_[child + 1]) ? 1U : 0U;
      if (!ranks_before(c, out_[child])) break;
      out_[hole] = out_[child];
      hole = child;
    }
    out_[hole] = c;
  }

  std::span<Candidate> out_;
  std::size_t count_ = 0;
};

// A logit below this cannot score >= min_score. Conservative by a margin that covers the
// float sigmoid's few ulps of error (the slope of the sigmoid is m (1 - m) at the
// threshold, hence the 1 / (1 - m) term), so the exact test on the survivors decides and a
// prefiltering variant returns exactly what scoring every logit returns.
[[nodiscard]] inline float logit_floor(float min_score) noexcept {
  // Tiny thresholds sit where the sigmoid's result is denormal and imprecise: no prefilter.
  if (!(min_score > 1e-30F)) return -std::numeric_limits<float>::infinity();
  // 1 + exp(-15) rounds above 1 in float, so no logit below 15 scores 1.
  if (!(min_score < 1.0F)) return 15.0F;
  const double m = min_score;
  const double margin = 1e-3 + 1e-5 / (1.0 - m);
  return static_cast<float>(std::log(m / (1.0 - m)) - margin);
}

// A box in the form the exact IoU works on, computed once per box: bev_iou(a, b) is
// prepared_iou(prepare_box(a), prepare_box(b)), so a variant that prepares every box once
// gets bit-identical IoUs while taking the trigonometry out of the pair loop.
struct PreparedBox {
  double x, y;    // centre
  double c, s;    // cos and sin of the yaw
  double hl, hw;  // half length and half width
  double hx, hy;  // half extents of the axis-aligned bounding rectangle
  bool proper;    // finite, with positive length and width
};

[[nodiscard]] PreparedBox prepare_box(const Detection& b) noexcept;

// 0 when either box is not proper or the bounding rectangles are disjoint
// (|dx| > hx_a + hx_b or |dy| > hy_a + hy_b, in double); otherwise the exact IoU. A SIMD
// pretest may skip a pair only when a padded float version of that bounds test says
// disjoint, which implies this one does.
[[nodiscard]] float prepared_iou(const PreparedBox& a, const PreparedBox& b) noexcept;

}  // namespace s2d::kernels::detail
