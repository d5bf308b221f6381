#include "idl_mapping.hpp"

#include <dds/dds.h>

#include <algorithm>
#include <cstring>

namespace s2d::drivers::v2x::idl {

using runtime::v2x::Bsm;
using runtime::v2x::CompactMap;
using runtime::v2x::FeatureMessage;

static_assert(s2d_v2x_kMaxMapBytes == runtime::v2x::kMaxMapBytes);
static_assert(s2d_v2x_kMaxFeatureCells == runtime::v2x::kMaxFeatureCells);
static_assert(s2d_v2x_kMaxFeatureChannels == runtime::v2x::kMaxFeatureChannels);
static_assert(s2d_v2x_kMaxFeatureValues == runtime::v2x::kMaxFeatureValues);

namespace {

void map_out(const CompactMap& m, s2d_v2x_CompactMap& out) noexcept {
  out.rows = m.rows;
  out.cols = m.cols;
  out.cell_m = m.cell_m;
  out.encoding = static_cast<std::uint8_t>(m.encoding);
  out.bytes = {s2d_v2x_kMaxMapBytes, std::min<std::uint32_t>(m.size, s2d_v2x_kMaxMapBytes),
               const_cast<std::uint8_t*>(m.bytes.data()), false};
}

// Length into `length` (clamped to capacity); true if the buffer is not ours.
template <class Seq, class T>
bool settle(Seq& seq, T* ours, std::size_t capacity, std::uint32_t& length) noexcept {
  length = static_cast<std::uint32_t>(std::min<std::size_t>(seq._length, capacity));
  if (seq._buffer == ours) return false;
  if (seq._buffer != nullptr) std::memcpy(ours, seq._buffer, length * sizeof(T));
  if (seq._release) dds_free(seq._buffer);
  seq._buffer = ours;
  seq._release = false;
  return true;
}

bool map_in(s2d_v2x_CompactMap& idl, CompactMap& m) noexcept {
  m.rows = idl.rows;
  m.cols = idl.cols;
  m.cell_m = idl.cell_m;
  m.encoding = static_cast<runtime::v2x::MapEncoding>(idl.encoding);
  return settle(idl.bytes, m.bytes.data(), m.bytes.size(), m.size);
}

}  // namespace

void to_idl(const Bsm& b, s2d_v2x_Bsm& s) noexcept {
  s.sender = b.sender;
  s.seq = b.sequence;
  s.generation_ns = b.generation_ns;
  s.pose = {b.pose.x_m, b.pose.y_m, b.pose.yaw_rad, b.pose.speed_mps};
  map_out(b.confidence, s.confidence);
  s.request_kind = static_cast<std::uint8_t>(b.request_kind);
  s.waypoint_x_m = b.waypoint_x_m;
  s.waypoint_y_m = b.waypoint_y_m;
  s.focus_radius_m = b.focus_radius_m;
  map_out(b.request_map, s.request_map);
}

void to_idl(const FeatureMessage& m, s2d_v2x_FeatureMessage& s) noexcept {
  s.sender = m.sender;
  s.requester = m.requester;
  s.seq = m.sequence;
  s.generation_ns = m.generation_ns;
  s.predicted_for_ns = m.predicted_for_ns;
  s.steps = m.steps;
  s.grid_rows = m.grid_rows;
  s.grid_cols = m.grid_cols;
  s.channels = m.channels;
  s.quantisation = static_cast<std::uint8_t>(m.quantisation);
  s.scales = {s2d_v2x_kMaxFeatureChannels, std::min<std::uint32_t>(m.channels, s2d_v2x_kMaxFeatureChannels),
              const_cast<float*>(m.scales.data()), false};
  s.cell_indices = {s2d_v2x_kMaxFeatureCells, m.cell_count, const_cast<std::uint32_t*>(m.cell_indices.data()), false};
  s.values = {s2d_v2x_kMaxFeatureValues, static_cast<std::uint32_t>(m.value_count()),
              const_cast<std::int8_t*>(m.values.data()), false};
}

void prepare(Bsm& slot, s2d_v2x_Bsm& s) noexcept {
  s = s2d_v2x_Bsm{};
  s.confidence.bytes = {s2d_v2x_kMaxMapBytes, 0, slot.confidence.bytes.data(), false};
  s.request_map.bytes = {s2d_v2x_kMaxMapBytes, 0, slot.request_map.bytes.data(), false};
}

void prepare(FeatureMessage& slot, s2d_v2x_FeatureMessage& s) noexcept {
  s = s2d_v2x_FeatureMessage{};
  s.scales = {s2d_v2x_kMaxFeatureChannels, 0, slot.scales.data(), false};
  s.cell_indices = {s2d_v2x_kMaxFeatureCells, 0, slot.cell_indices.data(), false};
  s.values = {s2d_v2x_kMaxFeatureValues, 0, slot.values.data(), false};
}

bool finish(s2d_v2x_Bsm& s, Bsm& slot) noexcept {
  slot.sender = s.sender;
  slot.sequence = s.seq;
  slot.generation_ns = s.generation_ns;
  slot.pose = {s.pose.x_m, s.pose.y_m, s.pose.yaw_rad, s.pose.speed_mps};
  slot.request_kind = static_cast<runtime::v2x::RequestKind>(s.request_kind);
  slot.waypoint_x_m = s.waypoint_x_m;
  slot.waypoint_y_m = s.waypoint_y_m;
  slot.focus_radius_m = s.focus_radius_m;
  const bool a = map_in(s.confidence, slot.confidence);
  const bool b = map_in(s.request_map, slot.request_map);
  return a || b;
}

bool finish(s2d_v2x_FeatureMessage& s, FeatureMessage& slot) noexcept {
  slot.sender = s.sender;
  slot.requester = s.requester;
  slot.sequence = s.seq;
  slot.generation_ns = s.generation_ns;
  slot.predicted_for_ns = s.predicted_for_ns;
  slot.steps = s.steps;
  slot.grid_rows = s.grid_rows;
  slot.grid_cols = s.grid_cols;
  slot.quantisation = static_cast<runtime::v2x::Quantisation>(s.quantisation);
  std::uint32_t scales = 0, cells = 0, values = 0;
  bool moved = settle(s.scales, slot.scales.data(), slot.scales.size(), scales);
  moved = settle(s.cell_indices, slot.cell_indices.data(), slot.cell_indices.size(), cells) || moved;
  moved = settle(s.values, slot.values.data(), slot.values.size(), values) || moved;
  slot.cell_count = cells;
  slot.channels = s.channels;
  if (scales != s.channels || std::size_t{values} != std::size_t{cells} * s.channels) slot.channels = 0;
  return moved;
}

}  // namespace s2d::drivers::v2x::idl
