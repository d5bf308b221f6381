#include "bench/cases_pillars.hpp"

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <fstream>
#include <memory>
#include <random>
#include <stdexcept>
#include <thread>

#include "s2d/kernels/pillars.hpp"
#include "s2d/platform/arena.hpp"

namespace s2d::tools::bench {

namespace {

using namespace s2d::kernels;

constexpr int kChannels = 64;
constexpr std::size_t kMaxSweepPoints = std::size_t{1} << 22;

// A barrier for the parts of one run. Spinning, because a stage lasts well under a
// millisecond and a futex wake-up would be a large share of it; it yields so that an
// oversubscribed machine still makes progress.
class SpinBarrier {
 public:
  void arrive_and_wait(int parts) noexcept {
    // Read the generation before arriving: it cannot move until this thread has arrived.
    const std::uint32_t generation = generation_.load(std::memory_order_acquire);
    if (arrived_.fetch_add(1, std::memory_order_acq_rel) + 1 == parts) {
      arrived_.store(0, std::memory_order_relaxed);
      generation_.fetch_add(1, std::memory_order_release);  // publishes every part's writes
      return;
    }
    while (generation_.load(std::memory_order_acquire) == generation) std::this_thread::yield();
  }

 private:
  std::atomic<int> arrived_{0};
  std::atomic<std::uint32_t> generation_{0};
};

std::vector<float> read_sweep(const std::string& file) {
  std::ifstream in(file, std::ios::binary | std::ios::ate);
  if (!in) throw std::runtime_error(file + ": cannot open the sweep (make it with tools/bench/peer_pillars.py --points-out)");
  const auto bytes = static_cast<std::size_t>(in.tellg());
  if (bytes == 0 || bytes % 16 != 0 || bytes / 16 > kMaxSweepPoints) {
    throw std::runtime_error(file + ": " + std::to_string(bytes) + " bytes is not a sweep of 1 to " +
                             std::to_string(kMaxSweepPoints) + " 16-byte points");
  }
  std::vector<float> xyzi(bytes / sizeof(float));
  in.seekg(0);
  in.read(reinterpret_cast<char*>(xyzi.data()), static_cast<std::streamsize>(bytes));
  if (!in) throw std::runtime_error(file + ": read failed");
  return xyzi;
}

struct PillarCase {
  platform::Arena arena;
  const KernelTable* table = nullptr;
  PillarGrid grid;  // the defaults are the paper grid
  PillarBuffers buffers;
  std::span<const float> xyzi;
  std::span<const float> weight, bias;
  std::span<float> features;
  Hwc canvas;
  ScatterState scatter;
  PillarStats stats;
  SpinBarrier barrier;

  explicit PillarCase(platform::Arena a) : arena(std::move(a)) {}

  void net(int begin, int end) noexcept {
    PillarNetArgs args;
    args.grid = &grid;
    args.buffers = &buffers;
    args.weight = weight;
    args.bias = bias;
    args.channels = kChannels;
    args.pillar_begin = begin;
    args.pillar_end = end;
    args.features = features;
    table->pillar_net(args);
  }

  void group() noexcept { stats = group_points(grid, xyzi, xyzi.size() / 4, buffers); }
  void scatter_all() noexcept { scatter_pillars(buffers, features, static_cast<int>(stats.pillars), canvas, scatter); }

  void run(int part, int parts) noexcept {
    if (parts == 1) {
      group();
      net(0, static_cast<int>(stats.pillars));
      scatter_all();
      return;
    }
    if (part == 0) group();
    barrier.arrive_and_wait(parts);  // the pillars exist
    const auto [begin, end] = share(static_cast<int>(stats.pillars), part, parts);
    net(begin, end);
    barrier.arrive_and_wait(parts);  // every share of the features is written
    if (part == 0) scatter_all();
    // The next run's first barrier keeps the other parts off the buffers until part 0 has
    // scattered these features and grouped the next sweep.
  }
};

template <class T>
std::span<T> take(platform::Arena& arena, std::size_t n) {
  std::span<T> s = arena.allocate_array<T>(n);
  if (s.size() != n) throw std::runtime_error("pillars_paper: arena too small");
  return s;
}

std::shared_ptr<PillarCase> make_case(const KernelTable& table, const std::vector<float>& sweep) {
  const PillarGrid grid;
  const PillarBufferSizes sizes = pillar_buffer_sizes(grid);
  const auto canvas_floats =
      static_cast<std::size_t>(grid.rows()) * static_cast<std::size_t>(grid.cols()) * kChannels;
  const std::size_t net_floats = sizes.pillar_slots * kChannels + kChannels * (kPillarFeatures + 1);
  const std::size_t bytes = sizes.cell_to_pillar * 4 + sizes.pillar_slots * 4 * 3 + sizes.points * 4 + canvas_floats * 4 +
                            net_floats * 4 + sweep.size() * 4 + 16 * 64;  // + alignment of 16 buffers
  auto arena = platform::Arena::create(bytes);
  if (!arena) throw std::runtime_error("pillars_paper: " + arena.error().message);
  auto c = std::make_shared<PillarCase>(std::move(*arena));
  platform::Arena& a = c->arena;
  c->table = &table;
  c->grid = grid;
  c->buffers = {take<std::int32_t>(a, sizes.cell_to_pillar), take<std::int32_t>(a, sizes.pillar_slots),
                take<std::int32_t>(a, sizes.pillar_slots), take<float>(a, sizes.points)};
  prepare_pillar_buffers(c->buffers);
  std::span<float> xyzi = take<float>(a, sweep.size());
  std::copy(sweep.begin(), sweep.end(), xyzi.begin());
  c->xyzi = xyzi;
  // Folded weights of a trained-looking layer; the timing does not depend on their values.
  std::mt19937 rng(2019);
  std::uniform_real_distribution<float> w(-0.3F, 0.3F), b(-0.5F, 0.5F);
  std::span<float> weight = take<float>(a, kChannels * kPillarFeatures);
  std::span<float> bias = take<float>(a, kChannels);
  for (float& v : weight) v = w(rng);
  for (float& v : bias) v = b(rng);
  c->weight = weight;
  c->bias = bias;
  c->features = take<float>(a, sizes.pillar_slots * kChannels);
  c->canvas = channels_last(take<float>(a, canvas_floats).data(), grid.rows(), grid.cols(), kChannels);  // zeroed
  c->scatter = {take<std::int32_t>(a, sizes.pillar_slots), 0};
  a.seal();
  c->run(0, 1);  // one encode: the counts for the byte estimate, and the canvas in steady state
  return c;
}

}  // namespace

std::vector<BenchCase> pillar_cases(const KernelTable& table, const std::string& points_file) {
  const std::vector<float> sweep = read_sweep(points_file);
  std::shared_ptr<PillarCase> c = make_case(table, sweep);
  const PillarGrid& g = c->grid;
  const double points = static_cast<double>(sweep.size() / 4);
  const double kept = c->stats.points_kept;
  const double feature_bytes = static_cast<double>(c->stats.pillars) * kChannels * 4.0;
  BenchCase bc;
  bc.name = "pillars_paper";
  bc.shape = std::to_string(sweep.size() / 4) + " points -> " + std::to_string(g.rows()) + "x" + std::to_string(g.cols()) +
             "x" + std::to_string(kChannels);
  bc.limit = "bandwidth";
  // State bytes moved per run: the sweep read, the kept points written to their slots and
  // read back by the net, the cell map touched once per point and once per pillar (4 bytes
  // each), the features written and read, and the canvas cells cleared and written (the
  // previous sweep's pillars are this sweep's: the bench encodes the same sweep each run).
  bc.bytes = points * 16.0 + kept * 32.0 + (points + static_cast<double>(c->stats.pillars)) * 4.0 + feature_bytes * 4.0;
  bc.run = [c](int part, int parts) { c->run(part, parts); };
  return {bc};
}

}  // namespace s2d::tools::bench
