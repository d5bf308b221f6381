// The detection tail, plainly: score every logit, select; greedy NMS with the exact IoU of
// every same-class pair still standing.

#include <array>

#include "detection_detail.hpp"
#include "reference.hpp"

namespace s2d::kernels::reference {

namespace {

std::size_t top_k(const TopKArgs& args) noexcept {
  const ConstHwc& logits = args.logits;
  const std::int64_t width = logits.shape(1);
  detail::TopKSelector selector(args.out);
  for (std::int64_t y = 0; y < logits.shape(0); ++y) {
    for (std::int64_t x = 0; x < width; ++x) {
      for (std::int64_t c = 0; c < logits.shape(2); ++c) {
        const float score = detail::sigmoid(logits(y, x, c));
        if (!(score >= args.min_score)) continue;
        selector.offer({score, static_cast<std::int32_t>(y * width + x), static_cast<std::int32_t>(c)});
      }
    }
  }
  return selector.finish();
}

std::size_t nms(const NmsArgs& args) noexcept {
  const std::size_t n = std::min(args.boxes.size(), kMaxNmsBoxes);
  std::array<bool, kMaxNmsBoxes> suppressed{};
  std::size_t kept = 0;
  for (std::size_t i = 0; i < n && kept < args.kept.size(); ++i) {
    if (suppressed[i]) continue;
    args.kept[kept++] = static_cast<std::int32_t>(i);
    const Detection& box = args.boxes[i];
    for (std::size_t j = i + 1; j < n; ++j) {
      if (suppressed[j] || args.boxes[j].cls != box.cls) continue;
      if (bev_iou(box, args.boxes[j]) > args.iou_threshold) suppressed[j] = true;
    }
  }
  return kept;
}

}  // namespace

void fill_detection(KernelTable& table) noexcept {
  table.top_k = &top_k;
  table.nms = &nms;
}

}  // namespace s2d::kernels::reference
