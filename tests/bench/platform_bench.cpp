// Cost of the cycle-path building blocks: what one push, one mailbox hand-over, one log
// record, one histogram sample and one executor stage cost. Figures, not assertions:
//   build/release/tests/bench/platform_bench

#include <benchmark/benchmark.h>

#include <atomic>
#include <memory>
#include <thread>

#include "s2d/platform/log.hpp"
#include "s2d/platform/mailbox.hpp"
#include "s2d/platform/spsc_ring.hpp"
#include "s2d/runtime/executor.hpp"

namespace {

using namespace s2d;

struct Payload {
  std::uint64_t values[8];
};

void BM_SpscRing_PushPop_OneThread(benchmark::State& state) {
  auto ring = std::make_unique<platform::SpscRing<Payload, 1024>>();
  Payload p{};
  for (auto _ : state) {
    benchmark::DoNotOptimize(ring->try_push(p));
    benchmark::DoNotOptimize(ring->try_pop(p));
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_SpscRing_PushPop_OneThread);

void BM_SpscRing_TwoThreads(benchmark::State& state) {
  auto ring = std::make_unique<platform::SpscRing<Payload, 1024>>();
  std::atomic<bool> done{false};
  std::thread consumer([&] {
    Payload p{};
    while (!done.load(std::memory_order_relaxed)) {
      if (!ring->try_pop(p)) std::this_thread::yield();
    }
  });
  Payload p{};
  std::int64_t pushed = 0;
  for (auto _ : state) {
    while (!ring->try_push(p)) {
    }
    ++pushed;
  }
  done.store(true);
  consumer.join();
  state.SetItemsProcessed(pushed);
  state.SetBytesProcessed(pushed * static_cast<std::int64_t>(sizeof(Payload)));
}
BENCHMARK(BM_SpscRing_TwoThreads)->UseRealTime();

void BM_Mailbox_WriteRefresh(benchmark::State& state) {
  auto box = std::make_unique<platform::Mailbox<Payload>>();
  Payload p{};
  for (auto _ : state) {
    box->write(p);
    benchmark::DoNotOptimize(box->refresh());
    benchmark::DoNotOptimize(box->value().values[0]);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_Mailbox_WriteRefresh);

// One formatted record into the thread's channel, plus its share of draining the channel
// (every 128 records, well before the 256-record channel fills, so nothing is dropped).
void BM_Logger_RecordAndDrain(benchmark::State& state) {
  platform::Logger logger(platform::LogLevel::kInfo, [](const platform::LogRecord&) {});
  (void)logger.attach_current_thread();
  std::uint64_t i = 0;
  for (auto _ : state) {
    logger.log(platform::LogLevel::kInfo, "bench", "cycle %llu stage %s took %.3f ms", static_cast<unsigned long long>(i),
               "sense", 0.125);
    if (++i % 128 == 0) logger.drain_now();
  }
  logger.detach_current_thread();
  state.counters["dropped"] = static_cast<double>(logger.records_dropped());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_Logger_RecordAndDrain);

void BM_Logger_FilteredOut(benchmark::State& state) {
  platform::Logger logger(platform::LogLevel::kWarn, [](const platform::LogRecord&) {});
  for (auto _ : state) S2D_LOG(logger, platform::LogLevel::kDebug, "bench", "%d", 1);
}
BENCHMARK(BM_Logger_FilteredOut);

void BM_Histogram_Record(benchmark::State& state) {
  auto h = std::make_unique<runtime::LatencyHistogram>();
  std::int64_t v = 12345;
  for (auto _ : state) {
    h->record(platform::Duration{v});
    v = (v * 1103515245 + 12345) & 0xFFFFFFF;
  }
  benchmark::DoNotOptimize(h->count());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_Histogram_Record);

class EmptyStage final : public runtime::Stage {
 public:
  explicit EmptyStage(std::string name) : name_(std::move(name)) {}
  std::string_view name() const noexcept override { return name_; }
  platform::Status run(const runtime::CycleContext&) noexcept override { return platform::Status::ok(); }

 private:
  std::string name_;
};

// Executor overhead per cycle with N empty stages: two clock reads and bookkeeping each.
void BM_Executor_Cycle(benchmark::State& state) {
  platform::SteadyClock clock;
  auto executor = std::make_unique<runtime::CycleExecutor>(clock, std::chrono::milliseconds(100));
  std::vector<std::unique_ptr<EmptyStage>> stages;
  for (std::int64_t i = 0; i < state.range(0); ++i) {
    stages.push_back(std::make_unique<EmptyStage>("stage" + std::to_string(i)));
    (void)executor->add_stage(*stages.back(), std::chrono::milliseconds(1), runtime::StageKind::kOptional);
  }
  runtime::CycleContext context;
  for (auto _ : state) {
    benchmark::DoNotOptimize(executor->run_cycle(context));
    ++context.cycle;
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * state.range(0));
}
BENCHMARK(BM_Executor_Cycle)->Arg(1)->Arg(9)->Arg(16);

}  // namespace

BENCHMARK_MAIN();
