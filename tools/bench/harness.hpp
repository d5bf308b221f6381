#pragma once
// The timing harness shared by the bench commands: a team of threads that runs a case's
// parts together, the median-of-rounds timing, and the JSON record and table row of a case.

#include <atomic>
#include <cstdio>
#include <functional>
#include <string>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "bench/bench_case.hpp"
#include "bench/machine_limits.hpp"

namespace s2d::tools::bench {

using json = nlohmann::ordered_json;

// N threads that run one round of parts [0, N) together: the caller is part 0. Between
// rounds the others sleep in atomic wait (a futex), not spinning, so a team that exists
// while single-thread cases are timed takes no CPU from them.
class Team {
 public:
  explicit Team(int threads);
  Team(const Team&) = delete;
  Team& operator=(const Team&) = delete;
  ~Team();

  // Runs fn(part, threads) on every thread; returns the wall time of the round in ms.
  double run(const std::function<void(int, int)>& fn);

 private:
  void work(int part);

  int threads_;
  std::vector<std::thread> workers_;
  const std::function<void(int, int)>* job_ = nullptr;
  std::atomic<long> round_{0};
  std::atomic<int> done_{0};
  std::atomic<bool> stop_{false};
};

// Median over at least 7 rounds and 0.3 s, after 2 warm-up rounds.
[[nodiscard]] double median_ms(Team& team, const std::function<void(int, int)>& fn);

// The record of one timing: name, shape, threads, variant, ms, and GFLOP/s or GB/s with the
// share of the machine limit that binds the case.
[[nodiscard]] json record_of(const BenchCase& bc, int threads, const char* variant, double ms, const MachineLimits& limits);
void print_row(std::FILE* out, const json& record);

// The project's source tree (S2D_SOURCE_DIR, else the one this was built from): where the
// Python peers live.
[[nodiscard]] std::string source_dir();

// A command's standard output; empty, with a line naming `program` on stderr, when it fails.
[[nodiscard]] std::string output_of(const std::string& command, const char* program);

}  // namespace s2d::tools::bench
