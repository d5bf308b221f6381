// The detection tail with Highway, compiled once per target. Both kernels keep the
// reference's exact per-item decision and use vectors only to skip work that cannot
// change the result:
//  - top-k compares whole vectors of logits against logit_floor(min_score) (four vectors per
//    test), so only survivors are scored with the scalar sigmoid and offered to the same
//    selector as the reference; once k are kept the floor rises with the worst kept score;
//  - NMS tests one kept box against a vector of candidates at once: same class, still
//    standing, and axis-aligned bounds that overlap. Only those candidates get the exact
//    bev_iou. The bounds are padded by a relative 2^-12, far above float rounding, so a
//    pair skipped here is disjoint by bev_iou's own double-precision test, where bev_iou
//    returns exactly 0: the kept indices equal the reference's. Every box is prepared for
//    the exact test once (prepare_box), not once per pair as bev_iou does.

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/detection_simd.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <algorithm>
#include <array>
#include <cstdint>

#include "detection_detail.hpp"
#include "simd/simd.hpp"

HWY_BEFORE_NAMESPACE();
namespace s2d::kernels::simd {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using D = hn::ScalableTag<float>;
using V = hn::Vec<D>;
using DI = hn::RebindToSigned<D>;
using M = hn::Mask<D>;

// Calls visit(offset + lane) for every lane set in `mask`.
template <class Visit>
HWY_INLINE void ForEachSet(D d, M mask, std::int64_t offset, const Visit& visit) {
  std::array<std::uint8_t, (hn::MaxLanes(D()) + 7) / 8> bits{};
  hn::StoreMaskBits(d, mask, bits.data());
  for (std::size_t byte = 0; byte < bits.size(); ++byte) {
    for (unsigned b = bits[byte]; b != 0; b &= b - 1) {
      visit(offset + static_cast<std::int64_t>(byte * 8 + static_cast<unsigned>(__builtin_ctz(b))));
    }
  }
}

// survivor(i) for every i < n with p[i] >= floor, where survivor may raise `floor` (the
// vector threshold follows after each block that had survivors).
template <class Survivor>
HWY_INLINE void ScanRun(const float* p, std::int64_t n, const float& floor, const Survivor& survivor) {
  const D d;
  const auto lanes = static_cast<std::int64_t>(hn::Lanes(d));
  V t = hn::Set(d, floor);
  std::int64_t i = 0;
  for (; i + 4 * lanes <= n; i += 4 * lanes) {
    const M m0 = hn::Ge(hn::LoadU(d, p + i), t);
    const M m1 = hn::Ge(hn::LoadU(d, p + i + lanes), t);
    const M m2 = hn::Ge(hn::LoadU(d, p + i + 2 * lanes), t);
    const M m3 = hn::Ge(hn::LoadU(d, p + i + 3 * lanes), t);
    // Masks, not a Max of the logits: Max need not propagate NaN either way.
    if (hn::AllFalse(d, hn::Or(hn::Or(m0, m1), hn::Or(m2, m3)))) continue;
    // A lane that passed an older, lower floor is only scored: survivor() decides exactly.
    ForEachSet(d, m0, i, survivor);
    ForEachSet(d, m1, i + lanes, survivor);
    ForEachSet(d, m2, i + 2 * lanes, survivor);
    ForEachSet(d, m3, i + 3 * lanes, survivor);
    t = hn::Set(d, floor);
  }
  for (; i + lanes <= n; i += lanes) ForEachSet(d, hn::Ge(hn::LoadU(d, p + i), hn::Set(d, floor)), i, survivor);
  for (; i < n; ++i) {
    if (p[i] >= floor) survivor(i);
  }
}

// One row of pixels with adjacent channels: flat index i is pixel i / channels, class
// i % channels. kChannels > 0 makes that a constant division (the heatmap's 3 classes);
// survivors are few, but a 64-bit division by a run-time value costs as much as scoring.
template <std::int64_t kChannels, class Offer>
HWY_INLINE void ScanFlatRow(const float* row, std::int64_t width, std::int64_t channels, std::int64_t cell0,
                            const float& floor, const Offer& offer) {
  const std::int64_t c = kChannels > 0 ? kChannels : channels;
  ScanRun(row, width * c, floor, [&](std::int64_t i) { offer(row[i], cell0 + i / c, i % c); });
}

std::size_t TopK(const TopKArgs& args) noexcept {
  const ConstHwc& logits = args.logits;
  const std::int64_t width = logits.shape(1);
  const std::int64_t channels = logits.shape(2);
  float floor = detail::logit_floor(args.min_score);
  detail::TopKSelector selector(args.out);
  unsigned accepted = 0;
  const auto offer = [&](float logit, std::int64_t cell, std::int64_t cls) {
    const float score = detail::sigmoid(logit);
    if (!(score >= args.min_score)) return;
    if (!selector.offer({score, static_cast<std::int32_t>(cell), static_cast<std::int32_t>(cls)}) || !selector.full()) return;
    // Once k are kept, a logit below logit_floor(worst kept score) scores strictly less than
    // the worst kept, so it could never enter: the floor follows the worst kept upwards.
    // Every 8th change is enough (a floor that lags only costs scoring) and saves the log.
    if (accepted++ % 8 == 0) floor = std::max(floor, detail::logit_floor(selector.worst().score));
  };
  const bool rows_flat = logits.stride(2) == 1 && logits.stride(1) == channels;
  for (std::int64_t y = 0; y < logits.shape(0); ++y) {
    const float* row = logits.data() + y * logits.stride(0);
    if (rows_flat && channels == 3) {
      ScanFlatRow<3>(row, width, channels, y * width, floor, offer);
    } else if (rows_flat) {
      ScanFlatRow<0>(row, width, channels, y * width, floor, offer);
    } else {
      for (std::int64_t x = 0; x < width; ++x) {
        for (std::int64_t c = 0; c < channels; ++c) {
          const float v = logits(y, x, c);
          if (v >= floor) offer(v, y * width + x, c);
        }
      }
    }
  }
  return selector.finish();
}

// Per-box columns for the vector pretest, padded to whole vectors with boxes that are not
// standing (so padding lanes never pass). About 49 KB, on the stack of the calling thread
// (the runtime prefaults 512 KiB).
static_assert(kMaxNmsBoxes % hn::MaxLanes(D()) == 0, "the columns are padded to whole vectors");
struct NmsColumns {
  std::array<detail::PreparedBox, kMaxNmsBoxes> boxes;  // the exact test's trigonometry, once per box
  HWY_ALIGN std::array<float, kMaxNmsBoxes> x, y, half_x, half_y;
  HWY_ALIGN std::array<std::int32_t, kMaxNmsBoxes> cls;
  HWY_ALIGN std::array<std::int32_t, kMaxNmsBoxes> standing;  // -1 not yet kept or dropped, 0 done
};

void FillColumns(std::span<const Detection> boxes, std::size_t n, std::size_t padded, NmsColumns& c) {
  // Relative padding of the float bounds: 2^-12 against float rounding of 2^-24 per step.
  constexpr double kPad = 1.0 + 1.0 / 4096.0;
  for (std::size_t i = 0; i < padded; ++i) {
    if (i >= n) {
      c.x[i] = c.y[i] = c.half_x[i] = c.half_y[i] = 0.0F;
      c.cls[i] = 0;
      c.standing[i] = 0;
      continue;
    }
    c.boxes[i] = detail::prepare_box(boxes[i]);
    c.x[i] = boxes[i].x;
    c.y[i] = boxes[i].y;
    c.half_x[i] = static_cast<float>(c.boxes[i].hx * kPad);
    c.half_y[i] = static_cast<float>(c.boxes[i].hy * kPad);
    c.cls[i] = boxes[i].cls;
    c.standing[i] = -1;
  }
}

std::size_t Nms(const NmsArgs& args) noexcept {
  const D d;
  const DI di;
  const std::size_t lanes = hn::Lanes(d);
  const std::size_t n = std::min(args.boxes.size(), kMaxNmsBoxes);
  const std::size_t padded = (n + lanes - 1) / lanes * lanes;  // kMaxNmsBoxes is a multiple of every lane count
  NmsColumns c;
  FillColumns(args.boxes, n, padded, c);
  // With a negative threshold even an IoU of 0 suppresses, so nothing may be skipped.
  const bool pretest = !(args.iou_threshold < 0.0F);
  std::size_t kept = 0;
  for (std::size_t i = 0; i < n && kept < args.kept.size(); ++i) {
    if (c.standing[i] == 0) continue;
    // Marking the kept box done as well means every box up to i is done, so the candidate
    // masks below need no "j > i" term.
    c.standing[i] = 0;
    args.kept[kept++] = static_cast<std::int32_t>(i);
    const detail::PreparedBox& box = c.boxes[i];
    const V xi = hn::Set(d, c.x[i]), yi = hn::Set(d, c.y[i]);
    const V hxi = hn::Set(d, c.half_x[i]), hyi = hn::Set(d, c.half_y[i]);
    const auto cls = hn::Set(di, c.cls[i]);
    const auto drop_if_overlapping = [&](std::int64_t j) {
      const auto uj = static_cast<std::size_t>(j);
      if (detail::prepared_iou(box, c.boxes[uj]) > args.iou_threshold) c.standing[uj] = 0;
    };
    for (std::size_t j0 = (i + 1) / lanes * lanes; j0 < padded; j0 += lanes) {
      const auto same = hn::And(hn::Eq(hn::Load(di, c.cls.data() + j0), cls), hn::Ne(hn::Load(di, c.standing.data() + j0), hn::Zero(di)));
      M candidates = hn::RebindMask(d, same);
      if (pretest) {
        const M apart_x = hn::Gt(hn::Abs(hn::Sub(hn::Load(d, c.x.data() + j0), xi)), hn::Add(hn::Load(d, c.half_x.data() + j0), hxi));
        const M apart_y = hn::Gt(hn::Abs(hn::Sub(hn::Load(d, c.y.data() + j0), yi)), hn::Add(hn::Load(d, c.half_y.data() + j0), hyi));
        candidates = hn::AndNot(hn::Or(apart_x, apart_y), candidates);
      }
      if (hn::AllFalse(d, candidates)) continue;
      ForEachSet(d, candidates, static_cast<std::int64_t>(j0), drop_if_overlapping);
    }
  }
  return kept;
}

void FillDetection(KernelTable* table) {
  table->top_k = &TopK;
  table->nms = &Nms;
}

// NOLINTNEXTLINE(google-readability-namespace-comments)
}  // namespace HWY_NAMESPACE
}  // namespace s2d::kernels::simd
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace s2d::kernels::simd {
HWY_EXPORT(FillDetection);
void fill_detection(KernelTable& table) noexcept { HWY_DYNAMIC_DISPATCH(FillDetection)(&table); }
}  // namespace s2d::kernels::simd
#endif
