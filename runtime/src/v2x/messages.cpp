#include "s2d/runtime/v2x/messages.hpp"

#include <algorithm>

namespace s2d::runtime::v2x {

namespace {

void copy_map(const CompactMap& from, CompactMap& to) noexcept {
  to.rows = from.rows;
  to.cols = from.cols;
  to.cell_m = from.cell_m;
  to.encoding = from.encoding;
  to.size = std::min<std::uint32_t>(from.size, kMaxMapBytes);
  std::copy_n(from.bytes.begin(), to.size, to.bytes.begin());
}

// CDR: 4-byte length before each sequence, elements aligned to their size.
constexpr std::size_t kMapHeader = 2 + 2 + 4 + 1 + 3 + 4;
// Fixed fields padded to 40 bytes, then three sequence lengths.
constexpr std::size_t kFeatureHeader = 40 + 3 * 4;

}  // namespace

void copy_message(const Bsm& from, Bsm& to) noexcept {
  to.sender = from.sender;
  to.sequence = from.sequence;
  to.generation_ns = from.generation_ns;
  to.pose = from.pose;
  copy_map(from.confidence, to.confidence);
  to.request_kind = from.request_kind;
  to.waypoint_x_m = from.waypoint_x_m;
  to.waypoint_y_m = from.waypoint_y_m;
  to.focus_radius_m = from.focus_radius_m;
  copy_map(from.request_map, to.request_map);
}

void copy_message(const FeatureMessage& from, FeatureMessage& to) noexcept {
  to.sender = from.sender;
  to.requester = from.requester;
  to.sequence = from.sequence;
  to.generation_ns = from.generation_ns;
  to.predicted_for_ns = from.predicted_for_ns;
  to.steps = from.steps;
  to.grid_rows = from.grid_rows;
  to.grid_cols = from.grid_cols;
  to.channels = std::min<std::uint16_t>(from.channels, kMaxFeatureChannels);
  to.quantisation = from.quantisation;
  to.scales = from.scales;
  to.cell_count = std::min<std::uint32_t>(from.cell_count, kMaxFeatureCells);
  std::copy_n(from.cell_indices.begin(), to.cell_count, to.cell_indices.begin());
  std::copy_n(from.values.begin(), to.value_count(), to.values.begin());
}

std::size_t feature_wire_bytes(std::size_t cells, std::size_t channels) noexcept {
  return kFeatureHeader + 4 * channels + 4 * cells + cells * channels;
}

std::size_t wire_bytes(const FeatureMessage& message) noexcept {
  return feature_wire_bytes(message.cell_count, message.channels);
}

std::size_t wire_bytes(const Bsm& message) noexcept {
  constexpr std::size_t kFixed = 4 + 4 + 8 + 24 + 1 + 3 * 4;
  return kFixed + 2 * kMapHeader + message.confidence.size + message.request_map.size;
}

}  // namespace s2d::runtime::v2x
