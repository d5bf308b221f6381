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

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>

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

// When a head spans whole vectors (head size a multiple of the vector width, e.g. one head
// of 64 channels), the softmax runs with cells in lanes: a group of kLanes neighbouring
// cells gets one score vector per agent (lane n = cell n), so max, exp and the weights cost
// one vector operation per agent for the whole group instead of per cell, and the
// confidence maps are read as one vector per agent. A group at the end of a
// row shorter than kLanes repeats its last cell in the unused lanes (computed, never
// stored). Software prefetching of later groups was measured and made it slower: the
// hardware prefetchers follow these sequential streams.
template <std::size_t kAgents, std::size_t kChunks>
HWY_NOINLINE void AttendAcrossCells(const AttentionCoreArgs& a, int y, int x0, std::size_t count, std::size_t heads,
                                    std::size_t d_head, float scale, bool stream) {
  const D d;
  // kChunks != 0 is the common case made compile-time: one head of kChunks vectors and a
  // whole group of kLanes cells. Constant trip counts let the compiler unroll every loop
  // and fold the cell offsets into the addressing. Each instantiation is a function of its
  // own: inlined, all twelve made one function too large for GCC to keep the pointers and
  // accumulators in registers. Together 4.85 -> 4.2-4.5 ms on the bench's five-map case (Zen 5,
  // 2026-12-22).
  constexpr bool kFixed = kChunks != 0;
  const std::size_t chunks = kFixed ? kChunks : d_head / kLanes;
  const std::size_t head_count = kFixed ? 1 : heads;
  const std::size_t cells = kFixed ? kLanes : count;
  // Cell n of the group is at base + n * stride in every map (the last cell repeated in
  // the lanes beyond `count`); agents are compile-time so their accumulators and pointers
  // stay in registers.
  const auto last = static_cast<std::int64_t>(cells - 1);
  const auto cell = [last](std::size_t n) { return std::min(static_cast<std::int64_t>(n), last); };
  const float* q = &a.query(y, x0, 0);
  const std::int64_t q_step = a.query.stride(1);
  float* out = &a.output(y, x0, 0);
  const std::int64_t out_step = a.output.stride(1);
  const float* k[kAgents];
  const float* v[kAgents];
  std::int64_t k_step[kAgents], v_step[kAgents];
  V confidence[kAgents];
  HWY_UNROLL(16)
  for (std::size_t j = 0; j < kAgents; ++j) {
    k[j] = &a.keys[j](y, x0, 0);
    v[j] = &a.values[j](y, x0, 0);
    k_step[j] = a.keys[j].stride(1);
    v_step[j] = a.values[j].stride(1);
    const ConstHwc& map = a.confidence[j];
    if (map.empty()) {
      confidence[j] = hn::Set(d, 1.0F);
    } else if (map.stride(1) == 1 && cells == kLanes) {
      confidence[j] = hn::LoadU(d, &map(y, x0, 0));
    } else {
      alignas(64) float c[kLanes];
      for (std::size_t n = 0; n < kLanes; ++n) c[n] = map(y, x0 + static_cast<int>(cell(n)), 0);
      confidence[j] = hn::Load(d, c);
    }
  }
  alignas(64) float weight[kAgents][kLanes];
  for (std::size_t h = 0; h < head_count; ++h) {
    const std::size_t first = h * chunks * kLanes;
    // Dot products cell by cell, all agents at once (their accumulators in registers); each
    // cell's sums are blended into lane n of one score vector per agent. (Stored as scalars
    // and reloaded as vectors, they stalled on store forwarding once per agent and group:
    // 4.5 -> 4.25 ms on the bench's five maps, Zen 5, 2026-12-22. Keeping all kLanes x
    // kAgents accumulators for one transposed reduction spilled them and measured slower.)
    V score[kAgents];
    HWY_UNROLL(16)
    for (std::size_t j = 0; j < kAgents; ++j) score[j] = hn::Zero(d);
    const V lane_index = hn::Iota(d, 0.0F);
    for (std::size_t n = 0; n < kLanes; ++n) {
      const std::int64_t m = cell(n);
      const auto here = hn::Eq(lane_index, hn::Set(d, static_cast<float>(n)));
      V acc[kAgents];
      HWY_UNROLL(16)
      for (std::size_t j = 0; j < kAgents; ++j) acc[j] = hn::Zero(d);
      HWY_UNROLL(16)
      for (std::size_t c = 0; c < chunks; ++c) {
        const std::size_t i = first + c * kLanes;
        const V qv = hn::LoadU(d, q + m * q_step + static_cast<std::int64_t>(i));
        HWY_UNROLL(16)
        for (std::size_t j = 0; j < kAgents; ++j) {
          acc[j] = hn::MulAdd(qv, hn::LoadU(d, k[j] + m * k_step[j] + static_cast<std::int64_t>(i)), acc[j]);
        }
      }
      HWY_UNROLL(16)
      for (std::size_t j = 0; j < kAgents; ++j) score[j] = hn::IfThenElse(here, hn::SumOfLanes(d, acc[j]), score[j]);
    }
    HWY_UNROLL(16)
    for (std::size_t j = 0; j < kAgents; ++j) score[j] = hn::Mul(score[j], hn::Set(d, scale));
    V top = score[0];
    HWY_UNROLL(16)
    for (std::size_t j = 1; j < kAgents; ++j) top = hn::Max(top, score[j]);
    V e[kAgents];
    V sum = hn::Zero(d);
    HWY_UNROLL(16)
    for (std::size_t j = 0; j < kAgents; ++j) {
      // Clamped so no result is denormal (see SoftmaxWeights).
      e[j] = hn::Exp(d, hn::Max(hn::Sub(score[j], top), hn::Set(d, -80.0F)));
      sum = hn::Add(sum, e[j]);
    }
    const V inv = hn::Div(hn::Set(d, 1.0F), sum);
    HWY_UNROLL(16)
    for (std::size_t j = 0; j < kAgents; ++j) hn::Store(hn::Mul(hn::Mul(e[j], inv), confidence[j]), d, weight[j]);
    for (std::size_t n = 0; n < cells; ++n) {
      const auto m = static_cast<std::int64_t>(n);
      float* o = out + m * out_step + static_cast<std::int64_t>(first);
      HWY_UNROLL(16)
      for (std::size_t c = 0; c < chunks; ++c) {
        const auto i = static_cast<std::int64_t>(first + c * kLanes);
        V acc = hn::Mul(hn::Set(d, weight[0][n]), hn::LoadU(d, v[0] + m * v_step[0] + i));
        HWY_UNROLL(16)
        for (std::size_t j = 1; j < kAgents; ++j) acc = hn::MulAdd(hn::Set(d, weight[j][n]), hn::LoadU(d, v[j] + m * v_step[j] + i), acc);
        if (stream) {
          hn::Stream(acc, d, o + c * kLanes);
        } else {
          hn::StoreU(acc, d, o + c * kLanes);
        }
      }
    }
  }
}

// One head of 64 channels (the fusion without projections), in vectors.
constexpr std::size_t kChunksOf64Channels = 64 / kLanes;

template <std::size_t... kAgents>
HWY_INLINE void AttendAcrossCellsFor(std::size_t agents, const AttentionCoreArgs& a, int y, int x0, std::size_t count,
                                     std::size_t heads, std::size_t d_head, float scale, bool stream,
                                     std::index_sequence<kAgents...>) {
  if (heads == 1 && d_head == kChunksOf64Channels * kLanes && count == kLanes) {
    ((agents == kAgents + 1 ? AttendAcrossCells<kAgents + 1, kChunksOf64Channels>(a, y, x0, count, heads, d_head, scale, stream) : void()), ...);
  } else {
    ((agents == kAgents + 1 ? AttendAcrossCells<kAgents + 1, 0>(a, y, x0, count, heads, d_head, scale, stream) : void()), ...);
  }
}

#if HWY_MAX_BYTES >= 32
// Heads narrower than a vector (e.g. 8 heads of 8 channels in 16 lanes) as whole vectors.
// Per agent, the products q * k of all channels are summed pairwise in lane order (lane l of
// the sums of lo and hi is lo[2l] + lo[2l + 1], the upper half hi's) until each lane holds a
// run of one head's channels; then agents' vectors are summed the same way, so that a vector
// ends up holding whole dot products of `slots` agents, agent-major and head-minor. The
// softmax over agents runs on these packed vectors: a lane's maximum and sum over the
// agents in the same vector come from butterflies (lane l against lane l ^ (heads << k)),
// and each value chunk gets its heads' weights by one table lookup per agent. Everything
// stays in registers: a first version stored the scores and reloaded each agent's heads
// from an offset, and the reload, stalled on store forwarding, took half of the time. The
// figures against the four-cell path below: docs/architecture.md, Attention.
HWY_INLINE V PairSums(D d, V lo, V hi) { return hn::Add(hn::ConcatEven(d, hi, lo), hn::ConcatOdd(d, hi, lo)); }

// Halves the lane sequence held by v[0..n) by pair sums; an odd count pairs the last vector
// with itself, whose upper half then lies beyond the sequence. Returns the new count.
HWY_INLINE std::size_t HalveLanes(D d, V* v, std::size_t n) {
  for (std::size_t i = 0; 2 * i < n; ++i) v[i] = PairSums(d, v[2 * i], v[std::min(2 * i + 1, n - 1)]);
  return (n + 1) / 2;
}

using Lookup = decltype(hn::SetTableIndices(D(), static_cast<const std::int32_t*>(nullptr)));
// Array bounds: chunks <= d_head < kLanes, and slots = kLanes / heads with heads >= 2.
constexpr std::size_t kMaxSegmented = kLanes / 2;

struct SegmentedShape {
  std::size_t agents, heads, chunks;
  std::size_t slots;        // agents per packed score vector: kLanes / heads
  std::size_t butterflies;  // log2(slots)
  float scale;
  Lookup partner[kMaxSegmented];                   // butterfly k: lane l -> l ^ (heads << k)
  Lookup weight_of[kMaxSegmented][kMaxSegmented];  // [slot][chunk]: lane -> slot * heads + the lane's head
  hn::Mask<D> in_slot[kMaxSegmented];              // the lanes of each slot
};

// The shape the segmented path takes, when it applies: whole vectors of channels, a
// power-of-two number of them, and heads narrower than a vector.
constexpr bool SegmentedApplies(std::size_t channels, std::size_t heads) {
  if (channels % kLanes != 0) return false;
  const std::size_t chunks = channels / kLanes;
  const std::size_t d_head = channels / heads;
  return d_head < kLanes && (chunks & (chunks - 1)) == 0 && d_head % chunks == 0;
}

HWY_INLINE void PrepareSegmented(std::size_t channels, std::size_t agents, std::size_t heads, SegmentedShape& s) {
  const D d;
  s.agents = agents;
  s.heads = heads;
  s.chunks = channels / kLanes;
  s.slots = kLanes / heads;
  s.butterflies = hwy::CeilLog2(s.slots);
  const std::size_t d_head = channels / heads;
  s.scale = 1.0F / std::sqrt(static_cast<float>(d_head));
  alignas(64) std::int32_t index[kLanes];
  for (std::size_t k = 0; k < s.butterflies; ++k) {
    for (std::size_t l = 0; l < kLanes; ++l) index[l] = static_cast<std::int32_t>(l ^ (heads << k));
    s.partner[k] = hn::SetTableIndices(d, index);
  }
  for (std::size_t slot = 0; slot < s.slots; ++slot) {
    for (std::size_t c = 0; c < s.chunks; ++c) {
      for (std::size_t l = 0; l < kLanes; ++l) index[l] = static_cast<std::int32_t>(slot * heads + (c * kLanes + l) / d_head);
      s.weight_of[slot][c] = hn::SetTableIndices(d, index);
    }
    s.in_slot[slot] = hn::AndNot(hn::FirstN(d, slot * heads), hn::FirstN(d, (slot + 1) * heads));
  }
}

// kAgents != 0 fixes agents, chunks and heads at compile time (as AttendAcrossCells does), so
// that the loops unroll and the packed vectors stay in registers; 0 takes them from `s`.
template <std::size_t kAgents, std::size_t kChunks, std::size_t kHeads>
HWY_INLINE void AttendSegmentedCell(const Cell& cell, const SegmentedShape& s, bool stream) {
  const D d;
  constexpr bool kFixed = kAgents != 0;
  const std::size_t agents = kFixed ? kAgents : s.agents;
  const std::size_t chunks = kFixed ? kChunks : s.chunks;
  const std::size_t heads = kFixed ? kHeads : s.heads;
  const std::size_t slots = kFixed ? kLanes / kHeads : s.slots;
  const std::size_t butterflies = kFixed ? hwy::CeilLog2(kLanes / kHeads) : s.butterflies;
  V packed[kMaxAgents];
  for (std::size_t j = 0; j < agents; ++j) {
    V products[kMaxSegmented];
    for (std::size_t c = 0; c < chunks; ++c) {
      products[c] = hn::Mul(hn::LoadU(d, cell.q + c * kLanes), hn::LoadU(d, cell.k[j] + c * kLanes));
    }
    for (std::size_t n = chunks; n > 1;) n = HalveLanes(d, products, n);
    packed[j] = products[0];
  }
  std::size_t vectors = agents;
  for (std::size_t k = 0; k < butterflies; ++k) vectors = HalveLanes(d, packed, vectors);

  // Lanes past the last agent (an odd count's self-pairing) are masked out of max and sum.
  hn::Mask<D> valid[kMaxAgents];
  V top = hn::Set(d, -INFINITY);
  for (std::size_t i = 0; i < vectors; ++i) {
    valid[i] = hn::FirstN(d, (agents - i * slots) * heads);
    packed[i] = hn::IfThenElse(valid[i], hn::Mul(packed[i], hn::Set(d, s.scale)), hn::Set(d, -INFINITY));
    top = hn::Max(top, packed[i]);
  }
  for (std::size_t k = 0; k < butterflies; ++k) top = hn::Max(top, hn::TableLookupLanes(top, s.partner[k]));
  V sum = hn::Zero(d);
  for (std::size_t i = 0; i < vectors; ++i) {
    // Clamped so no result is denormal (see SoftmaxWeights).
    packed[i] = hn::IfThenElseZero(valid[i], hn::Exp(d, hn::Max(hn::Sub(packed[i], top), hn::Set(d, -80.0F))));
    sum = hn::Add(sum, packed[i]);
  }
  for (std::size_t k = 0; k < butterflies; ++k) sum = hn::Add(sum, hn::TableLookupLanes(sum, s.partner[k]));
  const V inv = hn::Div(hn::Set(d, 1.0F), sum);
  for (std::size_t i = 0; i < vectors; ++i) {
    V confidence = hn::Zero(d);
    for (std::size_t slot = 0; slot < slots && i * slots + slot < agents; ++slot) {
      confidence = hn::IfThenElse(s.in_slot[slot], hn::Set(d, cell.confidence[i * slots + slot]), confidence);
    }
    packed[i] = hn::Mul(hn::Mul(packed[i], inv), confidence);
  }

  for (std::size_t c = 0; c < chunks; ++c) {
    V acc = hn::Zero(d);
    for (std::size_t j = 0; j < agents; ++j) {
      const V weight = hn::TableLookupLanes(packed[j / slots], s.weight_of[j % slots][c]);
      acc = hn::MulAdd(weight, hn::LoadU(d, cell.v[j] + c * kLanes), acc);
    }
    if (stream) {
      hn::Stream(acc, d, cell.out + c * kLanes);
    } else {
      hn::StoreU(acc, d, cell.out + c * kLanes);
    }
  }
}

template <std::size_t kAgents, std::size_t kChunks, std::size_t kHeads>
HWY_NOINLINE void AttendSegmentedRowsOf(const AttentionCoreArgs& a, const SegmentedShape& shape, bool stream) {
  for (int y = a.row_begin; y < a.row_end; ++y) {
    for (int x = 0; x < static_cast<int>(a.query.shape(1)); ++x) {
      Cell cell;
      LocateCell(a, y, x, cell);
      AttendSegmentedCell<kAgents, kChunks, kHeads>(cell, shape, stream);
    }
  }
}

// nn.MultiheadAttention(64, 8)'s shape, the bench's case with projections, made compile-time.
constexpr std::size_t kFixedChannels = 64;
constexpr std::size_t kFixedHeads = 8;

template <std::size_t... kAgents>
HWY_INLINE void AttendSegmentedRowsFor(const AttentionCoreArgs& a, const SegmentedShape& shape, bool stream,
                                       std::index_sequence<kAgents...>) {
  constexpr std::size_t kChunks = kFixedChannels / kLanes;
  ((shape.agents == kAgents + 1 ? AttendSegmentedRowsOf<kAgents + 1, kChunks, kFixedHeads>(a, shape, stream) : void()), ...);
}

// Returns false, having done nothing, where the shape does not apply.
HWY_INLINE bool AttendSegmentedRows(const AttentionCoreArgs& a) {
  const auto channels = static_cast<std::size_t>(a.query.shape(2));
  const auto heads = static_cast<std::size_t>(a.heads);
  if (!SegmentedApplies(channels, heads)) return false;
  // Whole vectors are streamed here, so the output must be aligned to a whole vector, not
  // only to a head as the other paths need.
  const bool stream = a.output.stride(1) % static_cast<std::int64_t>(kLanes) == 0 &&
                      reinterpret_cast<std::uintptr_t>(a.output.data()) % (kLanes * sizeof(float)) == 0;
  SegmentedShape shape;
  PrepareSegmented(channels, static_cast<std::size_t>(a.agents), heads, shape);
  if constexpr (SegmentedApplies(kFixedChannels, kFixedHeads)) {
    if (channels == kFixedChannels && heads == kFixedHeads) {
      AttendSegmentedRowsFor(a, shape, stream, std::make_index_sequence<kMaxAgents>());
      return true;
    }
  }
  AttendSegmentedRowsOf<0, 0, 0>(a, shape, stream);
  return true;
}
#else
// Four lanes or fewer (NEON, SSE, scalar): a head, at least 4 channels, fills whole vectors.
HWY_INLINE bool AttendSegmentedRows(const AttentionCoreArgs&) { return false; }
#endif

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
  if (d_head % kLanes == 0 && kHeadLanes >= kLanes) {
    for (int y = a.row_begin; y < a.row_end; ++y) {
      for (int x = 0; x < width; x += static_cast<int>(kLanes)) {
        const std::size_t count = std::min<std::size_t>(kLanes, static_cast<std::size_t>(width - x));
        AttendAcrossCellsFor(agents, a, y, x, count, heads, d_head, scale, stream,
                             std::make_index_sequence<kMaxAgents>());
      }
    }
    return;
  }
  if (AttendSegmentedRows(a)) return;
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
