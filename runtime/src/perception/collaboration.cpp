#include "s2d/runtime/perception/collaboration.hpp"

#include <algorithm>
#include <cmath>

namespace s2d::runtime::perception {
namespace {

using platform::Errc;
using platform::Status;

bool same_plane(kernels::ConstHwc a, kernels::ConstHwc b) noexcept {
  return a.shape(0) == b.shape(0) && a.shape(1) == b.shape(1);
}

bool is_dense(kernels::ConstHwc m) noexcept {
  return m.stride(2) == 1 && m.stride(1) == m.shape(2) && m.stride(0) == m.shape(1) * m.shape(2);
}

// Ties in score go to the lower cell, so the kept set is a function of the inputs alone.
bool ranks_before(const ScoredCell& a, const ScoredCell& b) noexcept {
  return a.score > b.score || (a.score == b.score && a.cell < b.cell);
}

// Symmetric int8 per channel over the selected cells (the V2X feature message's kInt8PerChannel).
void quantise(kernels::ConstHwc features, SparseFeatures& out) noexcept {
  const auto d = static_cast<std::size_t>(out.channels);
  const float* base = features.data();
  for (std::size_t c = 0; c < d; ++c) out.scales[c] = 0.0F;
  for (std::size_t i = 0; i < out.count; ++i) {
    const float* v = base + static_cast<std::size_t>(out.cells[i]) * d;
    for (std::size_t c = 0; c < d; ++c) out.scales[c] = std::max(out.scales[c], std::fabs(v[c]));
  }
  // A channel that is zero on every sent cell still gets a positive scale: validation refuses
  // scales <= 0, and q = 0 decodes to 0 whatever the scale.
  for (std::size_t c = 0; c < d; ++c) out.scales[c] = out.scales[c] > 0.0F ? out.scales[c] / 127.0F : 1.0F;
  for (std::size_t i = 0; i < out.count; ++i) {
    const float* v = base + static_cast<std::size_t>(out.cells[i]) * d;
    std::int8_t* q = out.values.data() + i * d;
    for (std::size_t c = 0; c < d; ++c) {
      q[c] = static_cast<std::int8_t>(std::clamp(std::lround(v[c] / out.scales[c]), -127L, 127L));
    }
  }
}

}  // namespace

std::array<float, 6> warp_matrix(const PerceptionProfile& profile, const v2x::Pose2D& to,
                                 const v2x::Pose2D& from) noexcept {
  const double x0 = profile.grid.x_min, y0 = profile.grid.y_min, s = profile.grid.cell;
  const double delta = static_cast<double>(to.yaw_rad) - static_cast<double>(from.yaw_rad);
  const double c = std::cos(delta), sn = std::sin(delta);
  // `to`'s origin in `from`'s frame; world coordinates are large, so in double.
  const double cf = std::cos(static_cast<double>(from.yaw_rad)), sf = std::sin(static_cast<double>(from.yaw_rad));
  const double tx = to.x_m - from.x_m, ty = to.y_m - from.y_m;
  const double dx = cf * tx + sf * ty, dy = -sf * tx + cf * ty;
  // Pixel centre of `to` -> metres in `to` -> metres in `from` -> pixel of `from`.
  const double px = x0 + 0.5 * s, py = y0 + 0.5 * s;
  const double u0 = (c * px - sn * py + dx - x0) / s - 0.5;
  const double v0 = (sn * px + c * py + dy - y0) / s - 0.5;
  return {static_cast<float>(c),  static_cast<float>(-sn), static_cast<float>(u0),
          static_cast<float>(sn), static_cast<float>(c),   static_cast<float>(v0)};
}

Status request_map(kernels::ConstHwc confidence, kernels::Hwc request) noexcept {
  if (!same_plane(confidence, request) || confidence.shape(2) != 1 || request.shape(2) != 1) {
    return Status(Errc::kInvalidArgument, "request_map: maps must be H x W x 1 of equal size");
  }
  for (std::int64_t r = 0; r < request.shape(0); ++r)
    for (std::int64_t col = 0; col < request.shape(1); ++col) request(r, col, 0) = 1.0F - confidence(r, col, 0);
  return Status::ok();
}

std::size_t cells_within_budget(std::size_t budget_bytes, int channels) noexcept {
  const auto d = static_cast<std::size_t>(std::max(channels, 0));
  const std::size_t fixed = v2x::feature_wire_bytes(0, d);
  if (budget_bytes <= fixed) return 0;
  return (budget_bytes - fixed) / (v2x::feature_wire_bytes(1, d) - fixed);
}

Status select_cells(const SelectionArgs& args, SparseFeatures& out) noexcept {
  const kernels::ConstHwc& f = args.features;
  const std::size_t cells = static_cast<std::size_t>(f.shape(0) * f.shape(1));
  const auto d = static_cast<std::size_t>(f.shape(2));
  const bool everything = args.request.data() == nullptr;
  if (!same_plane(f, args.confidence) || args.confidence.shape(2) != 1 || !is_dense(f) ||
      (!everything && (!same_plane(f, args.request) || args.request.shape(2) != 1))) {
    return Status(Errc::kInvalidArgument, "select_cells: maps must share H x W; features dense H x W x D");
  }
  if (args.scratch.size() < cells || out.cells.size() < cells || out.values.size() < cells * d ||
      out.scales.size() < d) {
    return Status(Errc::kInvalidArgument, "select_cells: buffers must hold every cell of the grid");
  }
  const std::int64_t w = f.shape(1);
  std::size_t candidates = 0;
  for (std::size_t cell = 0; cell < cells; ++cell) {
    const std::int64_t r = static_cast<std::int64_t>(cell) / w, c = static_cast<std::int64_t>(cell) % w;
    const float conf = args.confidence(r, c, 0);
    const float score = everything ? conf : args.request(r, c, 0) * conf;
    if (everything || score >= args.threshold) args.scratch[candidates++] = {score, static_cast<std::uint32_t>(cell)};
  }
  const std::size_t kept = std::min(candidates, args.max_cells);
  const auto first = args.scratch.begin();
  if (kept < candidates)
    std::nth_element(first, first + static_cast<std::ptrdiff_t>(kept), first + static_cast<std::ptrdiff_t>(candidates),
                     ranks_before);
  std::sort(first, first + static_cast<std::ptrdiff_t>(kept),
            [](const ScoredCell& a, const ScoredCell& b) { return a.cell < b.cell; });
  out.channels = static_cast<int>(d);
  out.count = kept;
  for (std::size_t i = 0; i < kept; ++i) out.cells[i] = args.scratch[i].cell;
  quantise(f, out);
  return Status::ok();
}

platform::Expected<std::size_t, Status> pack_messages(const SparseFeatures& selection, const MessageHeader& header,
                                                      std::span<v2x::FeatureMessage> out) noexcept {
  const std::size_t n = messages_for(selection.count);
  const auto d = static_cast<std::size_t>(selection.channels);
  if (out.size() < n) return platform::unexpected(Status(Errc::kCapacityExceeded, "pack_messages: too few messages"));
  if (d == 0 || d > v2x::kMaxFeatureChannels) {
    return platform::unexpected(Status(Errc::kInvalidArgument, "pack_messages: channels out of range"));
  }
  for (std::size_t k = 0; k < n; ++k) {
    v2x::FeatureMessage& m = out[k];
    const std::size_t first = k * v2x::kMaxFeatureCells;
    const std::size_t cells = std::min(selection.count - std::min(first, selection.count), v2x::kMaxFeatureCells);
    m.sender = header.sender;
    m.requester = header.requester;
    m.sequence = header.first_sequence + static_cast<std::uint32_t>(k);
    m.generation_ns = header.generation_ns;
    m.predicted_for_ns = header.generation_ns;
    m.steps = 0;
    m.grid_rows = header.grid_rows;
    m.grid_cols = header.grid_cols;
    m.channels = static_cast<std::uint16_t>(d);
    m.quantisation = v2x::Quantisation::kInt8PerChannel;
    std::copy_n(selection.scales.begin(), d, m.scales.begin());
    m.cell_count = static_cast<std::uint32_t>(cells);
    std::copy_n(selection.cells.begin() + static_cast<std::ptrdiff_t>(first), cells, m.cell_indices.begin());
    std::copy_n(selection.values.begin() + static_cast<std::ptrdiff_t>(first * d), cells * d, m.values.begin());
  }
  return n;
}

void clear_received(kernels::Hwc features, kernels::Hwc confidence) noexcept {
  std::fill_n(features.data(), features.shape(0) * features.shape(1) * features.shape(2), 0.0F);
  std::fill_n(confidence.data(), confidence.shape(0) * confidence.shape(1), 0.0F);
}

Status scatter_message(const v2x::FeatureMessage& message, kernels::ConstHwc sender_confidence, kernels::Hwc features,
                       kernels::Hwc confidence) noexcept {
  const std::size_t d = message.channels;
  if (!same_plane(features, confidence) || !same_plane(features, sender_confidence) || confidence.shape(2) != 1 ||
      sender_confidence.shape(2) != 1 || static_cast<std::size_t>(features.shape(2)) != d || !is_dense(features) ||
      !is_dense(confidence) || !is_dense(sender_confidence)) {
    return Status(Errc::kInvalidArgument, "scatter_message: maps must be H x W x D and H x W x 1, dense");
  }
  const std::size_t cells = static_cast<std::size_t>(features.shape(0) * features.shape(1));
  if (message.grid_rows != features.shape(0) || message.grid_cols != features.shape(1) ||
      message.cell_count > v2x::kMaxFeatureCells) {
    return Status(Errc::kInvalidArgument, "scatter_message: the message's grid is not the receiver's");
  }
  for (std::size_t i = 0; i < message.cell_count; ++i) {
    const std::uint32_t cell = message.cell_indices[i];
    if (cell >= cells) return Status(Errc::kOutOfRange, "scatter_message: cell index outside the grid");
    float* v = features.data() + static_cast<std::size_t>(cell) * d;
    const std::int8_t* q = message.values.data() + i * d;
    for (std::size_t c = 0; c < d; ++c) v[c] = static_cast<float>(q[c]) * message.scales[c];
    confidence.data()[cell] = sender_confidence.data()[cell];
  }
  return Status::ok();
}

}  // namespace s2d::runtime::perception
