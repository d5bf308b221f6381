#include "bench/perception_bench.hpp"

#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "bench/harness.hpp"
#include "s2d/kernels/kernel_table.hpp"
#include "s2d/runtime/perception/box_refinement.hpp"
#include "s2d/runtime/perception/perception_model.hpp"

namespace s2d::tools::bench {
namespace {

namespace rp = s2d::runtime::perception;

constexpr int kSupporters = 4;
constexpr const char* kNoPeer = nullptr;  // a stage the PyTorch mirror has no counterpart of

std::vector<float> read_floats(const std::string& file) {
  std::ifstream in(file, std::ios::binary | std::ios::ate);
  if (!in) return {};
  const auto bytes = static_cast<std::size_t>(in.tellg());
  std::vector<float> v(bytes / sizeof(float));
  in.seekg(0);
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(float)));
  return in ? v : std::vector<float>{};
}

struct CppTimes {
  double encode = 0, decode = 0, encode_decode = 0, fusion = 0, max_fusion = 0, refinement = 0;
  std::uint32_t pillars = 0;
  std::size_t detections = 0;
};

// The worst case of box_refinement.hpp: as many fused boxes as the profile keeps, spread over
// the grid, every one seen better by a supporter (confidence 1 against the ego's 0), with
// four supporters to compare.
double time_refinement(rp::PerceptionModel& model, const rp::PerceptionProfile& p, kernels::ConstHwc supporter_map,
                       const kernels::KernelTable& table, bool& ok) {
  const std::size_t cells = static_cast<std::size_t>(p.rows() * p.cols());
  const std::vector<float> zero(cells, 0.0F), one_everywhere(cells, 1.0F);
  const auto plane = [&](const std::vector<float>& v) {
    return kernels::channels_last<const float>(v.data(), p.rows(), p.cols(), 1);
  };
  std::array<rp::ReceivedView, kSupporters> views{};
  for (int j = 0; j < kSupporters; ++j) {
    views[static_cast<std::size_t>(j)] = {supporter_map, plane(one_everywhere), {1.0 * j, 0.5 * j, 0.3F * static_cast<float>(j), 0.0F}};
  }
  const auto n = static_cast<std::size_t>(p.max_detections);
  std::vector<kernels::Detection> fused(n), boxes(n);
  for (std::size_t i = 0; i < n; ++i) {
    fused[i].x = p.grid.x_min + (p.grid.x_max - p.grid.x_min) * (static_cast<float>(i % 16) + 0.5F) / 16.0F;
    fused[i].y = p.grid.y_min + (p.grid.y_max - p.grid.y_min) * (static_cast<float>(i / 16) + 0.5F) / static_cast<float>((n + 15) / 16);
    fused[i].length = fused[i].width = fused[i].height = 1.0F;
    fused[i].score = 1.0F - static_cast<float>(i) / static_cast<float>(n);
    fused[i].cls = static_cast<std::int32_t>(i % 3);
  }
  std::vector<std::int32_t> kept(n);
  Team one(1);
  return median_ms(one, [&](int, int) {
    boxes = fused;
    ok = ok && rp::refine_boxes(model, table, {boxes, plane(zero), {}, views, kept}).has_value();
  });
}

// Every buffer is the model's (one arena); the supporters' maps are copies of the ego's,
// held outside the timing, as the receive path would hold them.
bool time_cpp(const rp::PerceptionProfile& profile, const std::string& weights_path, const std::vector<float>& xyzi,
              const kernels::KernelTable& table, CppTimes& t) {
  auto weights = runtime::SafetensorsFile::open(weights_path);
  if (!weights) {
    std::fprintf(stderr, "%s\n", weights.error().message.c_str());
    return false;
  }
  auto arena = platform::Arena::create(rp::arena_bytes_for(profile));
  if (!arena) {
    std::fprintf(stderr, "%s\n", arena.error().message.c_str());
    return false;
  }
  auto model = rp::PerceptionModel::create(profile, *weights, table, *arena);
  if (!model) {
    std::fprintf(stderr, "%s\n", model.error().message.c_str());
    return false;
  }
  const std::size_t n = xyzi.size() / 4;
  Team one(1);
  bool ok = true;
  const auto check = [&](platform::Status s) { ok = ok && s.is_ok(); };
  t.encode = median_ms(one, [&](int, int) { check(model->encode(xyzi, n)); });
  t.decode = median_ms(one, [&](int, int) { check(model->decode(model->features())); });
  t.encode_decode = median_ms(one, [&](int, int) {
    check(model->encode(xyzi, n));
    check(model->decode(model->features()));
  });
  t.pillars = model->pillar_stats().pillars;
  t.detections = model->detections().size();
  std::vector<float> f(model->features().data(), model->features().data() + model->features().size());
  std::vector<float> c(model->confidence().data(), model->confidence().data() + model->confidence().size());
  const std::int64_t h = profile.rows(), w = profile.cols(), d = profile.feature_channels;
  kernels::ConstHwc maps[1 + kSupporters], confs[1 + kSupporters];
  for (int j = 0; j <= kSupporters; ++j) {
    maps[j] = kernels::channels_last<const float>(f.data(), h, w, d);
    confs[j] = kernels::channels_last<const float>(c.data(), h, w, 1);
  }
  const rp::FusionInputs inputs{1 + kSupporters, maps, confs};
  t.fusion = median_ms(one, [&](int, int) { check(model->fuse_attention(inputs)); });
  t.max_fusion = median_ms(one, [&](int, int) { check(model->fuse_max(inputs)); });
  t.refinement = time_refinement(*model, profile, maps[1], table, ok);
  if (!ok) std::fprintf(stderr, "s2d bench perception: a forward pass failed\n");
  return ok;
}

json record(const rp::PerceptionProfile& p, const char* stage, const char* variant, double ms, const json& peer,
            const char* peer_key, std::size_t points, const CppTimes& t) {
  json r = {{"name", std::string("perception_") + std::string(p.name) + "_" + stage},
            {"profile", std::string(p.name)},
            {"shape", std::to_string(p.rows()) + "x" + std::to_string(p.cols()) + "x" + std::to_string(p.feature_channels)},
            {"threads", 1},
            {"variant", variant},
            {"ms", ms},
            {"weights", "random (untrained)"},
            {"points", points},
            {"pillars", t.pillars},
            {"arena_mib", static_cast<double>(rp::arena_bytes_for(p)) / (1 << 20)}};
  if (std::string(stage).find("fusion") != std::string::npos) r["supporters"] = kSupporters;
  if (std::string(stage) == "box_refinement") {
    r["supporters"] = kSupporters;
    r["boxes"] = p.max_detections;
  }
  if (peer_key != kNoPeer && peer.is_object() && peer.contains(peer_key)) {
    const double peer_ms = peer[peer_key].get<double>();
    r["peer"] = "torch";
    r["peer_ms"] = peer_ms;
    r["speedup_vs_peer"] = peer_ms / ms;
  }
  return r;
}

}  // namespace

int run_perception_bench(const PerceptionBenchOptions& options) {
  auto variant = kernels::parse_variant(options.variant);
  if (!variant) {
    std::fprintf(stderr, "s2d bench perception: %s\n", variant.error().message.c_str());
    return 2;
  }
  std::vector<rp::PerceptionProfile> profiles;
  for (const std::string& name : options.profiles) {
    auto profile = rp::find_profile(name);
    if (!profile) {
      std::fprintf(stderr, "s2d bench perception: %s\n", profile.error().message.c_str());
      return 2;
    }
    profiles.push_back(*profile);
  }
  const kernels::KernelTable& table = kernels::kernel_table(*variant);
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("s2d-bench-perception-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string sweep = (dir / "sweep.bin").string();
  // The sweep of `s2d bench kernels`' pillar case: a 64-beam scan of cars and building fronts.
  (void)output_of("/usr/bin/python3 " + source_dir() + "/tools/bench/peer_pillars.py --points-only --points-out " + sweep +
                  " >/dev/null", "s2d bench perception");
  const std::vector<float> xyzi = read_floats(sweep);
  if (xyzi.empty()) {
    std::fprintf(stderr, "s2d bench perception: no sweep (tools/bench/peer_pillars.py --points-only failed)\n");
    return 1;
  }
  json records = json::array();
  std::FILE* table_out = options.json_path == "-" ? stderr : stdout;
  std::fprintf(table_out, "%-38s %-12s %9s %9s %8s\n", "case", "shape", "ms", "torch ms", "speedup");
  for (const rp::PerceptionProfile& p : profiles) {
    const rp::PerceptionProfile* profile = &p;
    const std::string name(p.name);
    const std::string weights = (dir / (name + "_random.safetensors")).string();
    if (auto written = rp::write_random_weights(*profile, weights, 1); !written) {
      std::fprintf(stderr, "%s\n", written.error().message.c_str());
      return 1;
    }
    CppTimes t;
    if (!time_cpp(*profile, weights, xyzi, table, t)) return 1;
    json peer;
    if (options.peer) {
      const std::string out = output_of("/usr/bin/python3 " + source_dir() + "/tools/train/bench_perception.py --weights " +
                                        weights + " --points " + sweep + " --supporters " + std::to_string(kSupporters), "s2d bench perception");
      if (!out.empty()) peer = json::parse(out);
    }
    const char* v = kernels::variant_name(*variant);
    const std::size_t points = xyzi.size() / 4;
    for (const auto& [stage, ms, key] : {std::tuple{"encode", t.encode, "encode_ms"}, std::tuple{"decode", t.decode, "decode_ms"},
                                         std::tuple{"encode_decode", t.encode_decode, "encode_decode_ms"},
                                         std::tuple{"attention_fusion", t.fusion, "fusion_ms"},
                                         std::tuple{"max_fusion", t.max_fusion, "max_fusion_ms"},
                                         std::tuple{"box_refinement", t.refinement, kNoPeer}}) {
      json r = record(*profile, stage, v, ms, peer, key, points, t);
      std::fprintf(table_out, "%-38s %-12s %9.2f %9s %8s\n", r["name"].get<std::string>().c_str(),
                   r["shape"].get<std::string>().c_str(), ms,
                   r.contains("peer_ms") ? std::to_string(r["peer_ms"].get<double>()).substr(0, 7).c_str() : "-",
                   r.contains("speedup_vs_peer") ? std::to_string(r["speedup_vs_peer"].get<double>()).substr(0, 5).c_str() : "-");
      records.push_back(std::move(r));
    }
  }
  std::fprintf(table_out, "weights: random (untrained) for every profile; decode includes top-k, box decoding and NMS in C++, "
                          "the heads and confidence map only in PyTorch\n");
  std::filesystem::remove_all(dir);
  if (!options.json_path.empty()) {
    const std::string text = records.dump(2);
    if (options.json_path == "-") {
      std::printf("%s\n", text.c_str());
    } else {
      std::ofstream out(options.json_path);
      out << text << "\n";
      if (!out) {
        std::fprintf(stderr, "cannot write %s\n", options.json_path.c_str());
        return 1;
      }
    }
  }
  return 0;
}

}  // namespace s2d::tools::bench
