#include "bench/cases_tail.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <random>

namespace s2d::tools::bench {

namespace {

using kernels::Candidate;
using kernels::Detection;
using kernels::KernelTable;

constexpr int kHeight = 192;
constexpr int kWidth = 576;
constexpr int kClasses = 3;
constexpr std::size_t kTopK = 500;

// A heatmap of logits like a trained head's: background around -7, and 150 objects whose
// peaks (up to +3, score 0.95) spread over a few cells, so a few thousand cells pass 0.1.
std::vector<float> heatmap(std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> noise(-1.5F, 1.5F);
  std::vector<float> logits(static_cast<std::size_t>(kHeight * kWidth * kClasses));
  for (float& v : logits) v = -7.0F + noise(rng);
  std::uniform_int_distribution<int> row(0, kHeight - 1), col(0, kWidth - 1), cls(0, kClasses - 1);
  for (int object = 0; object < 150; ++object) {
    const int r0 = row(rng), c0 = col(rng), c = cls(rng);
    for (int dr = -6; dr <= 6; ++dr)
      for (int dc = -6; dc <= 6; ++dc) {
        const int r = r0 + dr, q = c0 + dc;
        if (r < 0 || r >= kHeight || q < 0 || q >= kWidth) continue;
        const auto i = static_cast<std::size_t>((r * kWidth + q) * kClasses + c);
        logits[i] = std::max(logits[i], -7.0F + 10.0F * std::exp(-static_cast<float>(dr * dr + dc * dc) / 18.0F));
      }
  }
  return logits;
}

BenchCase topk_case(const KernelTable& table) {
  struct State {
    std::vector<float> logits = heatmap(11);
  };
  auto state = std::make_shared<State>();
  BenchCase c;
  c.name = "topk_192x576x3";
  c.shape = "192x576x3 k=500 min_score=0.1";
  c.bytes = static_cast<double>(state->logits.size() * sizeof(float));  // one read of the logits
  c.limit = "bandwidth";
  c.run = [&table, state](int part, int parts) {
    // A part selects the top k of its band of rows; merging the parts' lists (k log parts)
    // is left out.
    thread_local std::vector<Candidate> out(kTopK);
    const auto [begin, end] = share(kHeight, part, parts);
    kernels::TopKArgs args;
    args.logits = kernels::channels_last<const float>(state->logits.data() + static_cast<std::ptrdiff_t>(begin) * kWidth * kClasses,
                                                      end - begin, kWidth, kClasses);
    args.min_score = 0.1F;
    args.out = out;
    static_cast<void>(table.top_k(args));
  };
  return c;
}

// 500 candidates of 3 classes, the way a detector produces them: 100 objects, each detected
// five times with jittered centre, size and heading, sorted by descending score.
std::vector<Detection> scene(std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> x(-36.0F, 36.0F), y(-12.0F, 12.0F), yaw(-std::numbers::pi_v<float>, std::numbers::pi_v<float>);
  std::uniform_real_distribution<float> jitter(-0.4F, 0.4F), score(0.1F, 1.0F);
  constexpr float kLength[kClasses] = {4.5F, 1.8F, 0.6F};
  constexpr float kWidthM[kClasses] = {1.9F, 0.6F, 0.6F};
  std::vector<Detection> boxes;
  for (int object = 0; object < 100; ++object) {
    const int cls = object % kClasses;
    const float cx = x(rng), cy = y(rng), heading = yaw(rng);
    for (int copy = 0; copy < 5; ++copy) {
      Detection d;
      d.x = cx + jitter(rng);
      d.y = cy + jitter(rng);
      d.length = kLength[cls] * (1.0F + 0.3F * jitter(rng));
      d.width = kWidthM[cls] * (1.0F + 0.3F * jitter(rng));
      d.height = 1.5F;
      d.yaw = heading + 0.5F * jitter(rng);
      d.score = score(rng);
      d.cls = cls;
      boxes.push_back(d);
    }
  }
  std::sort(boxes.begin(), boxes.end(), [](const Detection& a, const Detection& b) { return a.score > b.score; });
  return boxes;
}

BenchCase nms_case(const KernelTable& table) {
  struct State {
    std::vector<Detection> all = scene(12);
    std::vector<std::int32_t> kept = std::vector<std::int32_t>(all.size());
    // The same boxes split by class (NMS never crosses classes), for the threaded figure.
    std::vector<std::vector<Detection>> by_class = std::vector<std::vector<Detection>>(kClasses);
    std::vector<std::vector<std::int32_t>> kept_by_class = std::vector<std::vector<std::int32_t>>(kClasses);
  };
  auto state = std::make_shared<State>();
  for (const Detection& d : state->all) state->by_class[static_cast<std::size_t>(d.cls)].push_back(d);
  for (int k = 0; k < kClasses; ++k) {
    state->kept_by_class[static_cast<std::size_t>(k)].resize(state->by_class[static_cast<std::size_t>(k)].size());
  }
  BenchCase c;
  c.name = "nms_500";
  c.shape = "500 boxes 3 classes iou>0.1";
  c.flops = 0.0;  // branchy geometry on a few hundred pairs: no FMA roofline applies
  c.limit = "fma";
  c.run = [&table, state](int part, int parts) {
    if (parts == 1) {
      static_cast<void>(table.nms({state->all, 0.1F, state->kept}));
      return;
    }
    // Greedy NMS is sequential within a class: parts take whole classes (at most 3 busy).
    const auto [begin, end] = share(kClasses, part, parts);
    for (int k = begin; k < end; ++k) {
      const auto uk = static_cast<std::size_t>(k);
      static_cast<void>(table.nms({state->by_class[uk], 0.1F, state->kept_by_class[uk]}));
    }
  };
  return c;
}

BenchCase confidence_case(const KernelTable& table) {
  struct State {
    std::vector<float> logits = heatmap(13);
    std::vector<float> confidence = std::vector<float>(static_cast<std::size_t>(kHeight * kWidth));
    std::vector<float> smoothed = std::vector<float>(static_cast<std::size_t>(kHeight * kWidth));
    kernels::GaussianKernel kernel = kernels::where2comm_gaussian(1.0F);
  };
  auto state = std::make_shared<State>();
  BenchCase c;
  c.name = "confidence_192x576";
  c.shape = "192x576x3 -> 192x576";
  // Read the logits, write and read back the confidence, write the smoothed map.
  c.bytes = static_cast<double>(sizeof(float)) * kHeight * kWidth * (kClasses + 1 + 1 + 1);
  c.limit = "bandwidth";
  c.run = [&table, state](int part, int parts) {
    const auto [begin, end] = share(kHeight, part, parts);
    // The Gaussian of rows [begin, end) reads two rows beyond: a part computes the
    // confidence of those rows itself, into a buffer of its own, so parts never read what
    // another is writing (the halo costs 4 rows per part).
    const int lo = std::max(begin - 2, 0), hi = std::min(end + 2, kHeight);
    float* confidence = state->confidence.data() + static_cast<std::ptrdiff_t>(lo) * kWidth;
    thread_local std::vector<float> own;
    if (parts > 1) {
      own.resize(static_cast<std::size_t>((hi - lo) * kWidth));
      confidence = own.data();
    }
    const kernels::Hwc band = kernels::channels_last(confidence, hi - lo, kWidth, 1);
    table.channel_max_sigmoid(
        {kernels::channels_last<const float>(state->logits.data() + static_cast<std::ptrdiff_t>(lo) * kWidth * kClasses, hi - lo, kWidth,
                                             kClasses),
         band});
    kernels::Gaussian5Args g;
    g.in = band;
    g.out = kernels::channels_last(state->smoothed.data() + static_cast<std::ptrdiff_t>(lo) * kWidth, hi - lo, kWidth, 1);
    g.kernel = &state->kernel;
    g.row_begin = begin - lo;
    g.row_end = end - lo;
    table.gaussian5(g);
  };
  return c;
}

}  // namespace

std::vector<BenchCase> tail_cases(const KernelTable& table) {
  std::vector<BenchCase> cases;
  cases.push_back(nms_case(table));
  cases.push_back(confidence_case(table));
  cases.push_back(topk_case(table));
  return cases;
}

}  // namespace s2d::tools::bench
