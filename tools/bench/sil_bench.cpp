#include "bench/sil_bench.hpp"

#include <fstream>
#include <memory>

#include "bench/cases_lidar.hpp"
#include "bench/cases_world.hpp"
#include "bench/harness.hpp"

namespace s2d::tools::bench {

int run_sil_bench(const SilBenchOptions& options) {
  std::FILE* table_out = options.json_path == "-" ? stderr : stdout;
  const MachineLimits none;  // the SIL cases carry no flops or bytes: no share of a peak
  json records = json::array();
  Team single(1);
  std::unique_ptr<Team> team = options.threads > 1 ? std::make_unique<Team>(options.threads) : nullptr;
  for (const BenchCase& bc : lidar_cases()) {
    std::fprintf(stderr, "timing %s %s ...\n", bc.name.c_str(), bc.shape.c_str());
    const double ms = median_ms(single, bc.run);
    json one = record_of(bc, 1, "scalar", ms, none);
    records.push_back(one);
    print_row(table_out, one);
    if (team) {
      const double multi = median_ms(*team, bc.run);
      json r = record_of(bc, options.threads, "scalar", multi, none);
      r["speedup_vs_1thread"] = ms / multi;
      records.push_back(r);
      print_row(table_out, r);
    }
  }
  for (const BenchCase& bc : world_cases()) {  // sequential: one thread only
    std::fprintf(stderr, "timing %s %s ...\n", bc.name.c_str(), bc.shape.c_str());
    const double ms = median_ms(single, bc.run);
    json one = record_of(bc, 1, "scalar", ms, none);
    one["real_time_factor"] = 50.0 / ms;  // a step is 0.05 s of simulated time
    records.push_back(one);
    print_row(table_out, one);
    std::fprintf(table_out, "  the world steps %.0fx faster than real time\n", 50.0 / ms);
  }
  if (options.json_path == "-") {
    std::printf("%s\n", records.dump(2).c_str());
  } else if (!options.json_path.empty()) {
    std::ofstream out(options.json_path);
    out << records.dump(2) << "\n";
    if (!out) {
      std::fprintf(stderr, "s2d bench sil: cannot write %s\n", options.json_path.c_str());
      return 1;
    }
  }
  return 0;
}

}  // namespace s2d::tools::bench
