// Writes valid CDR samples of both types (the seed corpus) into the two directories given.

#include <dds/ddsi/ddsi_cdrstream.h>

#include <cstdio>
#include <memory>
#include <string>

#include "idl_mapping.hpp"
#include "s2d/runtime/v2x/compact_map.hpp"

namespace {

using namespace s2d::runtime::v2x;
namespace idl = s2d::drivers::v2x::idl;

template <class Sample>
bool write(const std::string& path, const Sample& sample, const dds_topic_descriptor_t& desc) {
  dds_ostream_t os;
  dds_ostream_init(&os, 0, 1);
  (void)dds_stream_write(&os, reinterpret_cast<const char*>(&sample), desc.m_ops);
  std::FILE* f = std::fopen(path.c_str(), "wb");
  const bool ok = f != nullptr && std::fwrite(os.m_buffer, 1, os.m_index, f) == os.m_index;
  if (f != nullptr) std::fclose(f);
  dds_ostream_fini(&os);
  return ok;
}

Bsm bsm(std::uint32_t sender, RequestKind kind, std::uint16_t rows, std::uint16_t cols) {
  Bsm b;
  b.sender = sender;
  b.sequence = 7;
  b.generation_ns = 1'000'000'000'000;
  b.pose = {120.5, -33.0, 0.7F, 9.0F};
  static float conf[kMaxMapBytes];
  for (std::size_t i = 0; i < std::size_t{rows} * cols; ++i) conf[i] = (i % 11 == 0) ? 0.9F : 0.0F;
  (void)encode_map(conf, rows, cols, 0.5F, b.confidence);
  b.request_kind = kind;
  b.waypoint_x_m = 130.0F;
  b.waypoint_y_m = -30.0F;
  b.focus_radius_m = 15.0F;
  if (kind == RequestKind::kWhere2CommMap) (void)encode_map(conf, rows, cols, 0.5F, b.request_map);
  return b;
}

std::unique_ptr<FeatureMessage> features(std::uint32_t cells, std::uint16_t channels) {
  auto m = std::make_unique<FeatureMessage>();
  m->sender = 2;
  m->requester = 1;
  m->sequence = 3;
  m->generation_ns = 1'000'000'000'000;
  m->steps = 1;
  m->predicted_for_ns = m->generation_ns + 100'000'000;
  m->grid_rows = 192;
  m->grid_cols = 576;
  m->channels = channels;
  for (std::size_t c = 0; c < channels; ++c) m->scales[c] = 0.02F;
  m->cell_count = cells;
  for (std::uint32_t k = 0; k < cells; ++k) m->cell_indices[k] = k * 17 + 1;
  for (std::size_t i = 0; i < m->value_count(); ++i) m->values[i] = static_cast<std::int8_t>(i % 200 - 100);
  return m;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: fuzz_seedgen BSM_DIR FEATURES_DIR\n");
    return 2;
  }
  const std::string bsm_dir = argv[1], feature_dir = argv[2];
  bool ok = true;
  const std::pair<const char*, Bsm> bsms[] = {{"apc", bsm(2, RequestKind::kApcWaypoint, 48, 144)},
                                              {"where2comm", bsm(3, RequestKind::kWhere2CommMap, 24, 72)},
                                              {"none_raw", bsm(4, RequestKind::kNone, 2, 3)}};
  for (const auto& [name, b] : bsms) {
    s2d_v2x_Bsm s;
    idl::to_idl(b, s);
    ok = write(bsm_dir + "/" + name + ".cdr", s, s2d_v2x_Bsm_desc) && ok;
  }
  const std::pair<const char*, std::unique_ptr<FeatureMessage>> feats[] = {
      {"small", features(3, 64)}, {"wrong_channels", features(5, 8)}, {"empty", features(0, 64)}};
  for (const auto& [name, m] : feats) {
    s2d_v2x_FeatureMessage s;
    idl::to_idl(*m, s);
    ok = write(feature_dir + "/" + name + ".cdr", s, s2d_v2x_FeatureMessage_desc) && ok;
  }
  return ok ? 0 : 1;
}
