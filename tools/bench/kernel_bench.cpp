#include "bench/kernel_bench.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <unistd.h>
#include <thread>

#include "bench/cases_core.hpp"
#include "bench/cases_eigen.hpp"
#include "bench/cases_pillars.hpp"
#include "bench/cases_tail.hpp"
#include "bench/harness.hpp"
#include "bench/machine_limits.hpp"
#include "s2d/kernels/kernel_table.hpp"

namespace s2d::tools::bench {

namespace {


struct PeerTiming {
  double cold_ms = 0.0;
  double warm_ms = 0.0;
};
using PeerKey = std::pair<std::string, std::string>;  // name, shape
using PeerTable = std::map<PeerKey, std::map<std::string, PeerTiming>>;  // -> peer -> timing

// Runs tools/bench/peers.py once cold and once warm (under jemalloc when it is installed).
// Warm means jemalloc never returns freed memory (MALLOC_CONF decay -1): by default it gives
// allocations above 8 MiB (`oversize_threshold`) to an arena that purges at once, so each
// fresh 28 MB output was page-faulted anew and the "warm" conv, warps and pooling at
// 192 x 576 ran 3-20x slower than cold under glibc (measured 2026-12-22: conv 108 against
// 36 ms, max pooling 35 against 1.6 ms), which inflated their warm ratios.
bool torch_peers(const BenchOptions& options, PeerTable& table) {
  const std::string script = source_dir() + "/tools/bench/peers.py";
  std::string names;
  for (const std::string& n : options.only) names += (names.empty() ? "" : ",") + n;
  for (bool warm : {false, true}) {
    std::string command = "/usr/bin/python3 " + script + " --json" + (warm ? " --warm" : "") +
                          (options.quick ? " --quick" : "") + (names.empty() ? "" : " --names " + names);
    const char* jemalloc = "/usr/lib/x86_64-linux-gnu/libjemalloc.so.2";
    if (warm && std::ifstream(jemalloc).good()) {
      command = std::string("LD_PRELOAD=") + jemalloc + " MALLOC_CONF=dirty_decay_ms:-1,muzzy_decay_ms:-1 " + command;
    }
    const std::string output = output_of(command, "s2d bench kernels");
    if (output.empty()) return false;
    for (const auto& r : json::parse(output)) {
      PeerTiming& t = table[{r["name"], r["shape"]}][r["peer"]];
      (warm ? t.warm_ms : t.cold_ms) = r["ms"].get<double>();
    }
  }
  return true;
}

// The sweep of the pillar case comes from the PyTorch peer's generator, so the C++ case
// and the peer encode exactly the same points.
std::string make_pillar_sweep() {
  const std::string file = (std::filesystem::temp_directory_path() /
                            ("s2d-bench-sweep-" + std::to_string(::getpid()) + ".bin")).string();
  const std::string command = "/usr/bin/python3 " + source_dir() + "/tools/bench/peer_pillars.py --points-only --points-out " + file;
  if (output_of(command + " >/dev/null", "s2d bench kernels").empty() && !std::filesystem::exists(file)) return {};
  return file;
}

bool pillar_peer(PeerTable& table) {
  const std::string output = output_of("/usr/bin/python3 " + source_dir() + "/tools/bench/peer_pillars.py --json", "s2d bench kernels");
  if (output.empty()) return false;
  for (const auto& r : json::parse(output)) {
    table[{r["name"], r["shape"]}][r["peer"]] = {r["peer_cold_ms"].get<double>(), r["peer_ms"].get<double>()};
  }
  return true;
}

// cv::remap over the same 64 channels as the flow warp (bilinear, replicated border: the
// same sampling as grid_sample's border padding). Cold allocates the output every call.
void opencv_peers(const BenchOptions& options, PeerTable& table) {
  const int h = options.quick ? 96 : 192, w = options.quick ? 288 : 576, c = 64;
  cv::setNumThreads(1);
  cv::Mat src(h, w, CV_32FC(c)), map_x(h, w, CV_32FC1), map_y(h, w, CV_32FC1);
  cv::randu(src, -1.0, 1.0);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> flow(-3.0F, 3.0F);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      map_x.at<float>(y, x) = static_cast<float>(x) + flow(rng);
      map_y.at<float>(y, x) = static_cast<float>(y) + flow(rng);
    }
  }
  Team one(1);
  cv::Mat kept;
  PeerTiming t;
  t.cold_ms = median_ms(one, [&](int, int) {
    cv::Mat fresh;
    cv::remap(src, fresh, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  });
  t.warm_ms = median_ms(one, [&](int, int) { cv::remap(src, kept, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REPLICATE); });
  table[{"flow_warp_64", std::to_string(h) + "x" + std::to_string(w) + "x" + std::to_string(c)}]["opencv"] = t;
}

}  // namespace

int run_kernel_bench(const BenchOptions& options) {
  auto variant = kernels::parse_variant(options.variant);
  if (!variant) {
    std::fprintf(stderr, "s2d bench kernels: %s\n", variant.error().message.c_str());
    return 2;
  }
  std::FILE* table_out = options.json_path == "-" ? stderr : stdout;
  std::fprintf(stderr, "measuring the machine's limits ...\n");
  const MachineLimits one = measure_machine_limits(1);
  const MachineLimits many = options.threads > 1 ? measure_machine_limits(options.threads) : one;
  std::fprintf(table_out, "machine: FMA peak %.1f GFLOP/s (%s), copy %.1f GB/s on 1 thread", one.fma_gflops,
               one.fma_target, one.copy_gbps);
  if (options.threads > 1) {
    std::fprintf(table_out, "; %.1f GFLOP/s, %.1f GB/s on %d", many.fma_gflops, many.copy_gbps, options.threads);
  }
  std::fprintf(table_out, "\nkernels: %s\n", kernels::variant_name(*variant));

  const kernels::KernelTable& table = kernels::kernel_table(*variant);
  auto arena = platform::Arena::create(std::size_t{1536} << 20);
  if (!arena) {
    std::fprintf(stderr, "s2d bench kernels: %s\n", arena.error().message.c_str());
    return 1;
  }
  std::vector<BenchCase> cases = core_cases(table, *arena, options.quick);
  for (BenchCase& c : tail_cases(table)) cases.push_back(std::move(c));
  for (BenchCase& c : eigen_cases(options.quick)) cases.push_back(std::move(c));
  const auto wanted = [&](const char* name) {
    return options.only.empty() || std::find(options.only.begin(), options.only.end(), name) != options.only.end();
  };
  std::string sweep;
  if (wanted("pillars_paper")) {
    sweep = make_pillar_sweep();
    if (sweep.empty()) {
      std::fprintf(stderr, "s2d bench kernels: could not generate the pillar sweep (needs /usr/bin/python3 with numpy)\n");
      return 1;
    }
    for (BenchCase& c : pillar_cases(table, sweep)) cases.push_back(std::move(c));
  }
  std::erase_if(cases, [&](const BenchCase& c) { return !wanted(c.name.c_str()); });

  PeerTable peers;
  if (options.peers) {
    std::fprintf(stderr, "timing the peers (PyTorch, OpenCV) ...\n");
    if (!torch_peers(options, peers)) return 1;
    if (wanted("pillars_paper") && !pillar_peer(peers)) return 1;
    opencv_peers(options, peers);
  }

  json records = json::array();
  Team single(1);
  std::unique_ptr<Team> team = options.threads > 1 ? std::make_unique<Team>(options.threads) : nullptr;
  for (const BenchCase& bc : cases) {
    std::fprintf(stderr, "timing %s %s ...\n", bc.name.c_str(), bc.shape.c_str());
    const double ms = median_ms(single, bc.run);
    json base = record_of(bc, 1, kernels::variant_name(*variant), ms, one);
    const auto found = peers.find({bc.name, bc.shape});
    if (found == peers.end()) {
      records.push_back(base);
      print_row(table_out, base);
    } else {
      for (const auto& [peer, t] : found->second) {
        json r = base;
        r["peer"] = peer;
        r["peer_ms"] = t.warm_ms;
        r["speedup_vs_peer"] = t.warm_ms / ms;
        r["peer_cold_ms"] = t.cold_ms;
        r["speedup_vs_peer_cold"] = t.cold_ms / ms;
        records.push_back(r);
        print_row(table_out, r);
      }
    }
    if (team) {
      const double multi = median_ms(*team, bc.run);
      json r = record_of(bc, options.threads, kernels::variant_name(*variant), multi, many);
      r["speedup_vs_1thread"] = ms / multi;
      records.push_back(r);
      print_row(table_out, r);
    }
  }

  if (!sweep.empty()) std::filesystem::remove(sweep);
  // One list of records; the machine's limits lead it, as records of their own.
  json root = json::array();
  for (const MachineLimits* m : {&one, &many}) {
    if (m == &many && options.threads == 1) break;
    root.push_back({{"name", "machine_fma_peak"}, {"shape", m->fma_target}, {"threads", m->threads},
                    {"gflops", m->fma_gflops}, {"limit", "fma"}});
    root.push_back({{"name", "machine_copy_bandwidth"}, {"shape", "256 MiB per thread"}, {"threads", m->threads},
                    {"gbps", m->copy_gbps}, {"limit", "bandwidth"}});
  }
  for (const json& r : records) root.push_back(r);
  if (options.json_path == "-") {
    std::printf("%s\n", root.dump(2).c_str());
  } else if (!options.json_path.empty()) {
    std::ofstream out(options.json_path);
    out << root.dump(2) << "\n";
    if (!out) {
      std::fprintf(stderr, "s2d bench kernels: cannot write %s\n", options.json_path.c_str());
      return 1;
    }
  }
  return 0;
}

}  // namespace s2d::tools::bench
