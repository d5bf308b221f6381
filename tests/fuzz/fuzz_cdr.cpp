// One received sample, as bytes off the wire (CDR, little endian, XCDR1): Cyclone's
// normaliser checks it against the type (bounds included), its deserialiser reads it into
// our pre-allocated slot, and the runtime's validator judges it. The target fails on any
// crash or sanitizer report, if the deserialiser ever moves a sequence out of our slot (the
// receive path's zero-allocation promise), and if the validator accepts a message that an
// independent check of the invariants fusion relies on refuses.

#include <dds/ddsi/ddsi_cdrstream.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>

#include "idl_mapping.hpp"
#include "s2d/runtime/v2x/compact_map.hpp"
#include "s2d/runtime/v2x/validation.hpp"

namespace {

using namespace s2d::runtime::v2x;
namespace idl = s2d::drivers::v2x::idl;

constexpr std::size_t kMaxInput = 1u << 20;
constexpr std::uint32_t kXcdr1 = 1;

ValidatorParams params() {
  ValidatorParams p;
  p.self_id = 1;
  return p;
}

// Time "now" near the sample's own generation time, so that freshness passes for most
// inputs and the fuzzer reaches the checks behind it; the low input bits move it around.
s2d::platform::TimePoint now_for(std::int64_t generation_ns, std::size_t size) {
  const std::int64_t offset = static_cast<std::int64_t>(size % 64) * 5'000'000 - 20'000'000;
  std::int64_t t = 0;
  if (__builtin_add_overflow(generation_ns, offset, &t)) t = generation_ns;
  return s2d::platform::TimePoint{s2d::platform::Duration{t}};
}

[[noreturn]] void finding(const char* what) {
  std::fprintf(stderr, "fuzz finding: %s\n", what);
  __builtin_trap();
}

#if defined(S2D_FUZZ_FEATURES)
const dds_topic_descriptor_t& kDesc = s2d_v2x_FeatureMessage_desc;
using Sample = s2d_v2x_FeatureMessage;
using Message = FeatureMessage;

void check_accepted(const FeatureMessage& m, const ValidatorParams& p) {
  if (m.requester != p.self_id || m.grid_rows != p.grid_rows || m.grid_cols != p.grid_cols || m.channels != p.channels ||
      m.cell_count > kMaxFeatureCells) {
    finding("accepted a feature message of the wrong shape");
  }
  for (std::size_t c = 0; c < m.channels; ++c) {
    if (!std::isfinite(m.scales[c]) || !(m.scales[c] > 0.0F)) finding("accepted a bad scale");
  }
  for (std::size_t i = 0; i < m.cell_count; ++i) {
    if (m.cell_indices[i] >= std::uint32_t{m.grid_rows} * m.grid_cols) finding("accepted an index out of range");
    if (i > 0 && m.cell_indices[i] <= m.cell_indices[i - 1]) finding("accepted indices out of order");
  }
  for (std::size_t i = 0; i < m.value_count(); ++i) {
    if (m.values[i] == -128) finding("accepted -128");
  }
}
#else
const dds_topic_descriptor_t& kDesc = s2d_v2x_Bsm_desc;
using Sample = s2d_v2x_Bsm;
using Message = Bsm;

void check_accepted(const Bsm& b, const ValidatorParams& p) {
  static float cells[kMaxMapBytes];
  if (b.sender == p.self_id) finding("accepted our own id");
  if (!decode_map(b.confidence, cells, kMaxMapBytes).is_ok()) finding("accepted a confidence map that does not decode");
  if (!std::isfinite(b.pose.x_m) || !std::isfinite(b.pose.y_m) || !std::isfinite(b.pose.yaw_rad)) {
    finding("accepted a non-finite pose");
  }
  if (b.request_kind == RequestKind::kWhere2CommMap && !decode_map(b.request_map, cells, kMaxMapBytes).is_ok()) {
    finding("accepted a request map that does not decode");
  }
}
#endif

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > kMaxInput) return 0;
  alignas(8) static unsigned char buffer[kMaxInput];
  static auto* slot = new Message;
  std::memcpy(buffer, data, size);
  std::uint32_t offset = 0;
  const auto n = static_cast<std::uint32_t>(size);
  if (dds_stream_normalize_data(reinterpret_cast<char*>(buffer), &offset, n, false, kXcdr1, kDesc.m_ops) == nullptr) {
    return 0;  // Cyclone drops it before any reader sees it
  }
  Sample sample;
  idl::prepare(*slot, sample);
  dds_istream_t is;
  dds_istream_init(&is, n, buffer, kXcdr1);
  (void)dds_stream_read(&is, reinterpret_cast<char*>(&sample), kDesc.m_ops);
  dds_istream_fini(&is);
  if (idl::finish(sample, *slot)) finding("the deserialiser moved a sequence out of our slot");
  Validator validator(params());
  if (validator.check(*slot, now_for(slot->generation_ns, size)).is_ok()) check_accepted(*slot, params());
  return 0;
}
