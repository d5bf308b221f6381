#pragma once
// Well-formed V2X messages for tests; each test breaks one thing at a time.

#include <chrono>
#include <cstdint>
#include <memory>

#include "s2d/platform/clock.hpp"
#include "s2d/runtime/v2x/compact_map.hpp"
#include "s2d/runtime/v2x/messages.hpp"

namespace s2d::test {

inline std::int64_t ns(std::chrono::nanoseconds d) { return d.count(); }

inline runtime::v2x::Bsm make_bsm(std::uint32_t sender, std::uint32_t sequence, std::int64_t generation_ns) {
  runtime::v2x::Bsm b;
  b.sender = sender;
  b.sequence = sequence;
  b.generation_ns = generation_ns;
  b.pose = {100.0 + sender, 50.0, 0.5F, 8.0F};
  float conf[48 * 144] = {};
  for (int i = 0; i < 48 * 144; i += 97) conf[i] = 0.8F;
  if (!runtime::v2x::encode_map(conf, 48, 144, 0.5F, b.confidence).is_ok()) std::abort();
  b.request_kind = runtime::v2x::RequestKind::kApcWaypoint;
  b.waypoint_x_m = 120.0F;
  b.waypoint_y_m = 52.0F;
  b.focus_radius_m = 15.0F;
  return b;
}

// `cells` cells with a recognisable pattern: value(cell k, channel c) = (k * 7 + c) % 255 - 127.
inline std::unique_ptr<runtime::v2x::FeatureMessage> make_features(std::uint32_t sender, std::uint32_t requester,
                                                                   std::uint32_t sequence, std::int64_t generation_ns,
                                                                   std::uint32_t cells = 100,
                                                                   std::uint16_t channels = 64) {
  auto m = std::make_unique<runtime::v2x::FeatureMessage>();
  m->sender = sender;
  m->requester = requester;
  m->sequence = sequence;
  m->generation_ns = generation_ns;
  m->steps = 2;
  m->predicted_for_ns = generation_ns + 2 * ns(std::chrono::milliseconds(100));
  m->grid_rows = 192;
  m->grid_cols = 576;
  m->channels = channels;
  for (std::size_t c = 0; c < channels; ++c) m->scales[c] = 0.01F * static_cast<float>(c + 1);
  m->cell_count = cells;
  for (std::uint32_t k = 0; k < cells; ++k) {
    m->cell_indices[k] = k * 13 + 5;
    for (std::size_t c = 0; c < channels; ++c) {
      m->values[k * channels + c] = static_cast<std::int8_t>(static_cast<int>((k * 7 + c) % 255) - 127);
    }
  }
  return m;
}

}  // namespace s2d::test
