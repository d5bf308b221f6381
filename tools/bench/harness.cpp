#include "bench/harness.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace s2d::tools::bench {

namespace {
using Clock = std::chrono::steady_clock;
}

Team::Team(int threads) : threads_(threads) {
  for (int t = 1; t < threads; ++t) workers_.emplace_back([this, t] { work(t); });
}

Team::~Team() {
  stop_.store(true);
  round_.fetch_add(1);
  round_.notify_all();
  for (auto& w : workers_) w.join();
}

double Team::run(const std::function<void(int, int)>& fn) {
  job_ = &fn;
  done_.store(0);
  const auto start = Clock::now();
  round_.fetch_add(1);
  round_.notify_all();
  fn(0, threads_);
  for (int done = done_.load(); done < threads_ - 1; done = done_.load()) done_.wait(done);
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

void Team::work(int part) {
  long seen = 0;
  for (;;) {
    round_.wait(seen);
    seen = round_.load();
    if (stop_.load()) return;
    (*job_)(part, threads_);
    done_.fetch_add(1);
    done_.notify_one();
  }
}

double median_ms(Team& team, const std::function<void(int, int)>& fn) {
  (void)team.run(fn);
  (void)team.run(fn);
  std::vector<double> times;
  const auto start = Clock::now();
  while (times.size() < 7 ||
         (std::chrono::duration<double>(Clock::now() - start).count() < 0.3 && times.size() < 50)) {
    times.push_back(team.run(fn));
  }
  std::sort(times.begin(), times.end());
  return times[times.size() / 2];
}

json record_of(const BenchCase& bc, int threads, const char* variant, double ms, const MachineLimits& limits) {
  json r = {{"name", bc.name}, {"shape", bc.shape}, {"threads", threads}, {"variant", variant}, {"ms", ms}};
  if (bc.flops > 0) r["gflops"] = bc.flops / ms * 1e-6;
  if (bc.bytes > 0) r["gbps"] = bc.bytes / ms * 1e-6;
  r["limit"] = bc.limit;
  const bool fma = std::string(bc.limit) == "fma";
  const double achieved = fma ? bc.flops / ms * 1e-6 : bc.bytes / ms * 1e-6;
  const double peak = fma ? limits.fma_gflops : limits.copy_gbps;
  if (achieved > 0 && peak > 0) r["share_of_peak"] = achieved / peak;
  return r;
}

void print_row(std::FILE* out, const json& r) {
  std::fprintf(out, "%-32s %-22s %2d %8.3f", r["name"].get<std::string>().c_str(), r["shape"].get<std::string>().c_str(),
               r["threads"].get<int>(), r["ms"].get<double>());
  if (r.contains("gflops")) std::fprintf(out, " %7.1f GF/s", r["gflops"].get<double>());
  if (r.contains("gbps")) std::fprintf(out, " %6.1f GB/s", r["gbps"].get<double>());
  if (r.contains("share_of_peak")) {
    std::fprintf(out, "  %3.0f%% of %s", 100 * r["share_of_peak"].get<double>(), r["limit"].get<std::string>().c_str());
  }
  if (r.contains("peer")) {
    std::fprintf(out, "  %s %.2f ms warm (x%.1f), %.2f ms cold (x%.1f)", r["peer"].get<std::string>().c_str(),
                 r["peer_ms"].get<double>(), r["speedup_vs_peer"].get<double>(), r["peer_cold_ms"].get<double>(),
                 r["speedup_vs_peer_cold"].get<double>());
  }
  if (r.contains("speedup_vs_1thread")) std::fprintf(out, "  x%.2f vs 1 thread", r["speedup_vs_1thread"].get<double>());
  std::fprintf(out, "\n");
}

std::string source_dir() {
  const char* env = std::getenv("S2D_SOURCE_DIR");
  return env != nullptr && *env != '\0' ? env : S2D_DEFAULT_SOURCE_DIR;
}

std::string output_of(const std::string& command, const char* program) {
  std::FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return {};
  std::string output;
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe) != nullptr) output += buffer;
  if (pclose(pipe) != 0) {
    std::fprintf(stderr, "%s: failed: %s\n", program, command.c_str());
    return {};
  }
  return output;
}

}  // namespace s2d::tools::bench
