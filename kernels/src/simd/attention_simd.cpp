// The attention core (attention.hpp) with Highway, compiled once per target.
//
// Channels-last keeps one cell's channels adjacent, so the work is per cell: per head and
// agent one dot product (vectors of min(head size, lanes) floats, then one horizontal sum),
// the softmax of all heads x agents scores with one vector exp per lanes-many scores, and per
// head the confidence-weighted sum of the agents' value vectors. Head sizes below the vector
// width use a narrower vector (CappedTag) instead of segmented shuffles.

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/attention_simd.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/cache_control.h>
#include <hwy/highway.h>
#include <hwy/contrib/math/math-inl.h>

#include <cmath>
#include <cstdint>

#include "simd/simd.hpp"

HWY_BEFORE_NAMESPACE();
namespace s2d::kernels::simd {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using D = hn::ScalableTag<float>;
using V = hn::Vec<D>;
constexpr std::size_t kLanes = hn::MaxLanes(D());

// Score vectors per head: lane l of vector i is agent i * kLanes + l (one vector on AVX2 and
// AVX-512, two for NEON's 4 lanes and 6 agents).
constexpr std::size_t kScoreVectors = (kMaxAgents + kLanes - 1) / kLanes;

// The softmax weights of one head, computed in registers: the scores are blended into
// vectors rather than stored as scalars and reloaded as a vector, which would stall on
// store-to-load forwarding every cell. exp's input is clamped to -80 so every result is a
// normal float: a denormal costs a microcode assist of a hundred cycles or more on x86, and
// exp(-80) is already nothing next to the maximum's exp(0) = 1.
HWY_INLINE void SoftmaxWeights(D d, V (&scores)[kScoreVectors], std::size_t agents, float* weight) {
  V top = hn::Set(d, -INFINITY);
  for (std::size_t i = 0; i * kLanes < agents; ++i) {
    const auto valid = hn::FirstN(d, agents - i * kLanes);
    scores[i] = hn::IfThenElse(valid, scores[i], hn::Set(d, -INFINITY));
    top = hn::Max(top, hn::MaxOfLanes(d, scores[i]));
  }
  V sum = hn::Zero(d);
  for (std::size_t i = 0; i * kLanes < agents; ++i) {
    const auto valid = hn::FirstN(d, agents - i * kLanes);
    scores[i] = hn::IfThenElseZero(valid, hn::Exp(d, hn::Max(hn::Sub(scores[i], top), hn::Set(d, -80.0F))));
    sum = hn::Add(sum, hn::SumOfLanes(d, scores[i]));
  }
  for (std::size_t i = 0; i * kLanes < agents; ++i) hn::Store(hn::Div(scores[i], sum), d, weight + i * kLanes);
}

struct Cell {
  const float* q;
  const float* k[kMaxAgents];
  const float* v[kMaxAgents];
  float confidence[kMaxAgents];
  float* out;
};

HWY_INLINE void LocateCell(const AttentionCoreArgs& a, int y, int x, Cell& cell) {
  cell.q = &a.query(y, x, 0);
  for (std::size_t j = 0; j < static_cast<std::size_t>(a.agents); ++j) {
    cell.k[j] = &a.keys[j](y, x, 0);
    cell.v[j] = &a.values[j](y, x, 0);
    cell.confidence[j] = a.confidence[j].empty() ? 1.0F : a.confidence[j](y, x, 0);
  }
  cell.out = &a.output(y, x, 0);
}

// kCells cells at once, each phase for all of them before the next: one cell alone is a
// chain of dependent latencies (dot product, horizontal sum, max, exp, sum, weighted sum),
// and interleaving independent cells keeps the FMA and shuffle units busy meanwhile.
// Output rows are written with non-temporal stores when aligned: a 192 x 576 x 64 map is
// 28 MB, far beyond the caches, and a streaming store skips the read for ownership.
template <std::size_t kHeadLanes, std::size_t kCells>
HWY_INLINE void AttendCells(const Cell (&cells)[kCells], std::size_t agents, std::size_t heads, std::size_t d_head,
                            float scale, bool stream) {
  const D d;
  const hn::CappedTag<float, kHeadLanes> dh;
  const std::size_t lanes = hn::Lanes(dh);
  const std::size_t chunks = d_head / lanes;
  const V lane_index = hn::Iota(d, 0.0F);
  alignas(64) float weight[kCells][kScoreVectors * kLanes];
  for (std::size_t h = 0; h < heads; ++h) {
    const std::size_t first = h * d_head;
    V scores[kCells][kScoreVectors];
    for (std::size_t n = 0; n < kCells; ++n) {
      for (V& sv : scores[n]) sv = hn::Zero(d);
    }
    for (std::size_t j = 0; j < agents; ++j) {
      const auto lane_j = hn::Eq(lane_index, hn::Set(d, static_cast<float>(j % kLanes)));
      for (std::size_t n = 0; n < kCells; ++n) {
        auto acc = hn::Zero(dh);
        for (std::size_t c = 0; c < chunks; ++c) {
          acc = hn::MulAdd(hn::LoadU(dh, cells[n].q + first + c * lanes), hn::LoadU(dh, cells[n].k[j] + first + c * lanes), acc);
        }
        const float s = hn::GetLane(hn::SumOfLanes(dh, acc)) * scale;
        V& sv = scores[n][j / kLanes];
        sv = hn::IfThenElse(lane_j, hn::Set(d, s), sv);
      }
    }
    for (std::size_t n = 0; n < kCells; ++n) {
      SoftmaxWeights(d, scores[n], agents, weight[n]);
      for (std::size_t j = 0; j < agents; ++j) weight[n][j] *= cells[n].confidence[j];
    }
    for (std::size_t c = 0; c < chunks; ++c) {
      const std::size_t i = first + c * lanes;
      for (std::size_t n = 0; n < kCells; ++n) {
        auto acc = hn::Zero(dh);
        for (std::size_t j = 0; j < agents; ++j) acc = hn::MulAdd(hn::Set(dh, weight[n][j]), hn::LoadU(dh, cells[n].v[j] + i), acc);
        if (stream) {
          hn::Stream(acc, dh, cells[n].out + i);
        } else {
          hn::StoreU(acc, dh, cells[n].out + i);
        }
      }
    }
  }
}

// Software prefetch this many cells ahead on every input stream: with the ego query, up to
// six key and six value maps and the output, more concurrent streams than the hardware
// prefetchers follow reliably.
constexpr int kPrefetchCells = 8;

HWY_INLINE void PrefetchCell(const AttentionCoreArgs& a, int y, int x) {
  if (x >= static_cast<int>(a.query.shape(1))) return;
  hwy::Prefetch(&a.query(y, x, 0));
  for (std::size_t j = 0; j < static_cast<std::size_t>(a.agents); ++j) {
    hwy::Prefetch(&a.keys[j](y, x, 0));
    if (a.values[j].data() != a.keys[j].data()) hwy::Prefetch(&a.values[j](y, x, 0));
  }
}

template <std::size_t kHeadLanes>
void AttentionRows(const AttentionCoreArgs& a) {
  constexpr std::size_t kGroup = 4;
  const hn::CappedTag<float, kHeadLanes> dh;
  const bool stream = a.output.stride(1) % static_cast<std::int64_t>(hn::Lanes(dh)) == 0 &&
                      reinterpret_cast<std::uintptr_t>(a.output.data()) % (hn::Lanes(dh) * sizeof(float)) == 0;
  const auto agents = static_cast<std::size_t>(a.agents);
  const auto heads = static_cast<std::size_t>(a.heads);
  const std::size_t d_head = static_cast<std::size_t>(a.query.shape(2)) / heads;
  const float scale = 1.0F / std::sqrt(static_cast<float>(d_head));
  const auto width = static_cast<int>(a.query.shape(1));
  for (int y = a.row_begin; y < a.row_end; ++y) {
    int x = 0;
    for (; x + static_cast<int>(kGroup) <= width; x += static_cast<int>(kGroup)) {
      Cell group[kGroup];
      for (std::size_t n = 0; n < kGroup; ++n) LocateCell(a, y, x + static_cast<int>(n), group[n]);
      PrefetchCell(a, y, x + kPrefetchCells);
      AttendCells<kHeadLanes>(group, agents, heads, d_head, scale, stream);
    }
    for (; x < width; ++x) {
      Cell single[1];
      LocateCell(a, y, x, single[0]);
      AttendCells<kHeadLanes>(single, agents, heads, d_head, scale, stream);
    }
  }
}

void Attention(const AttentionCoreArgs& a) noexcept {
  const auto d = static_cast<std::size_t>(a.query.shape(2) / a.heads);
  if (d >= 16) {
    AttentionRows<16>(a);
  } else if (d >= 8) {
    AttentionRows<8>(a);
  } else {
    AttentionRows<4>(a);
  }
}

void FillAttention(KernelTable* table) { table->attention = &Attention; }

// NOLINTNEXTLINE(google-readability-namespace-comments)
}  // namespace HWY_NAMESPACE
}  // namespace s2d::kernels::simd
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace s2d::kernels::simd {
HWY_EXPORT(FillAttention);
void fill_attention(KernelTable& table) noexcept { HWY_DYNAMIC_DISPATCH(FillAttention)(&table); }
}  // namespace s2d::kernels::simd
#endif
