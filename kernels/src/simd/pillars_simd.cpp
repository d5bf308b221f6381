// The pillar feature net (pillars.hpp) with Highway, compiled once per target.
//
// The linear layer is folded with the decoration. With means m and cell centre c,
//   W f + b = (W0 + W4 + W7) x + (W1 + W5 + W8) y + (W2 + W6 + W9) z + W3 i
//           + b - W4 mx - W5 my - W6 mz - W7 cx - W8 cy - W9 cz,
// a per-point part with four folded weights and a per-pillar offset o. ReLU and + o are
// monotonic, so max over points of relu(t_k + o) = relu(max_k t_k + o): per point and
// vector of channels the kernel does 4 FMAs (coordinates broadcast straight from the pillar
// buffer) and one max, instead of 10 broadcasts and 10 FMAs over the decorated features;
// the offset (5 FMAs), the empty slots (which give b) and the ReLU cost once per pillar.
// The result differs from the reference by float rounding only: both round products of
// absolute coordinates with the weights, so errors are of the same order.

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "simd/pillars_simd.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <algorithm>
#include <cassert>

#include "simd/simd.hpp"

HWY_BEFORE_NAMESPACE();
namespace s2d::kernels::simd {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using D = hn::ScalableTag<float>;
using V = hn::Vec<D>;

constexpr int kLanes = static_cast<int>(hn::MaxLanes(D()));

// Channel vectors per pass over a pillar's points: folded weights and maxima stay in
// registers (16 on AVX2, 32 elsewhere).
#if HWY_TARGET == HWY_AVX2
constexpr int kMaxVectors = 2;  // 8 weights + 2 maxima + broadcasts
#else
constexpr int kMaxVectors = 4;  // 16 weights + 4 maxima + broadcasts
#endif

// Per-channel constants, padded with zeros to whole vectors.
struct Folded {
  HWY_ALIGN float ax[kMaxPillarChannels];  // W0 + W4 + W7
  HWY_ALIGN float ay[kMaxPillarChannels];  // W1 + W5 + W8
  HWY_ALIGN float az[kMaxPillarChannels];  // W2 + W6 + W9
  HWY_ALIGN float ai[kMaxPillarChannels];  // W3
  HWY_ALIGN float mx[kMaxPillarChannels];  // -W4
  HWY_ALIGN float my[kMaxPillarChannels];  // -W5
  HWY_ALIGN float mz[kMaxPillarChannels];  // -W6
  HWY_ALIGN float cx[kMaxPillarChannels];  // -W7
  HWY_ALIGN float cy[kMaxPillarChannels];  // -W8
  HWY_ALIGN float base[kMaxPillarChannels];  // b - W9 centre_z (the same for every pillar)
  HWY_ALIGN float bias[kMaxPillarChannels];  // b: what an empty slot gives
};

void Fold(const PillarNetArgs& args, float centre_z, int padded, Folded& f) {
  for (int c = 0; c < padded; ++c) {
    const auto uc = static_cast<std::size_t>(c);
    if (c >= args.channels) {
      f.ax[c] = f.ay[c] = f.az[c] = f.ai[c] = f.mx[c] = f.my[c] = f.mz[c] = f.cx[c] = f.cy[c] = 0.0F;
      f.base[c] = f.bias[c] = 0.0F;
      continue;
    }
    const float* w = args.weight.data() + uc * kPillarFeatures;
    f.ax[c] = w[0] + w[4] + w[7];
    f.ay[c] = w[1] + w[5] + w[8];
    f.az[c] = w[2] + w[6] + w[9];
    f.ai[c] = w[3];
    f.mx[c] = -w[4];
    f.my[c] = -w[5];
    f.mz[c] = -w[6];
    f.cx[c] = -w[7];
    f.cy[c] = -w[8];
    f.bias[c] = args.bias[uc];
    f.base[c] = args.bias[uc] - w[9] * centre_z;
  }
}

struct PillarGeometry {
  const float* points;  // count records of x, y, z, i
  int count;
  bool has_empty_slot;
  float mean_x, mean_y, mean_z, centre_x, centre_y;
};

// Channels [v0 * kLanes, (v0 + kVectors) * kLanes) of one pillar.
template <int kVectors>
HWY_INLINE void Channels(const Folded& f, const PillarGeometry& g, int v0, int channels, float* out) {
  const D d;
  const int c0 = v0 * kLanes;
  constexpr auto kN = static_cast<std::size_t>(kVectors);
  V ax[kN], ay[kN], az[kN], ai[kN], best[kN];
  for (int v = 0; v < kVectors; ++v) {
    const int c = c0 + v * kLanes;
    ax[v] = hn::Load(d, f.ax + c);
    ay[v] = hn::Load(d, f.ay + c);
    az[v] = hn::Load(d, f.az + c);
    ai[v] = hn::Load(d, f.ai + c);
  }
  const auto point_part = [&](const float* p, int v) {
    V t = hn::Mul(hn::Set(d, p[0]), ax[v]);
    t = hn::MulAdd(hn::Set(d, p[1]), ay[v], t);
    t = hn::MulAdd(hn::Set(d, p[2]), az[v], t);
    return hn::MulAdd(hn::Set(d, p[3]), ai[v], t);
  };
  for (int v = 0; v < kVectors; ++v) best[v] = point_part(g.points, v);
  for (int k = 1; k < g.count; ++k) {
    const float* p = g.points + 4 * k;
    for (int v = 0; v < kVectors; ++v) best[v] = hn::Max(best[v], point_part(p, v));
  }

  const V mx = hn::Set(d, g.mean_x), my = hn::Set(d, g.mean_y), mz = hn::Set(d, g.mean_z);
  const V cx = hn::Set(d, g.centre_x), cy = hn::Set(d, g.centre_y);
  for (int v = 0; v < kVectors; ++v) {
    const int c = c0 + v * kLanes;
    V o = hn::MulAdd(mx, hn::Load(d, f.mx + c), hn::Load(d, f.base + c));
    o = hn::MulAdd(my, hn::Load(d, f.my + c), o);
    o = hn::MulAdd(mz, hn::Load(d, f.mz + c), o);
    o = hn::MulAdd(cx, hn::Load(d, f.cx + c), o);
    o = hn::MulAdd(cy, hn::Load(d, f.cy + c), o);
    V y = hn::Add(best[v], o);
    if (g.has_empty_slot) y = hn::Max(y, hn::Load(d, f.bias + c));
    y = hn::Max(y, hn::Zero(d));
    if (c + kLanes <= channels) {
      hn::StoreU(y, d, out + c);
    } else {
      // The tail of an odd channel count: a plain copy of the valid lanes, because a
      // blended store may read and rewrite the next pillar's channels, which another
      // thread can be writing.
      HWY_ALIGN float lanes[kLanes];
      hn::Store(y, d, lanes);
      const int valid = std::min(channels - c, kLanes);
      for (int l = 0; l < valid; ++l) out[c + l] = lanes[l];
    }
  }
}

void PillarNet(const PillarNetArgs& args) noexcept {
  const PillarGrid& grid = *args.grid;
  const PillarBuffers& buffers = *args.buffers;
  const int channels = args.channels;
  const int vectors = (channels + kLanes - 1) / kLanes;
  const int cols = grid.cols();
  const float centre_z = grid.z_min + 0.5F * (grid.z_max - grid.z_min);
  const auto uc = static_cast<std::size_t>(channels);
  assert(channels >= 1 && channels <= kMaxPillarChannels);
  assert(args.weight.size() >= uc * kPillarFeatures && args.bias.size() >= uc);
  assert(args.pillar_begin >= 0 && args.features.size() >= static_cast<std::size_t>(args.pillar_end) * uc);
  Folded folded;
  Fold(args, centre_z, vectors * kLanes, folded);

  for (int p = args.pillar_begin; p < args.pillar_end; ++p) {
    const auto up = static_cast<std::size_t>(p);
    PillarGeometry g;
    g.count = buffers.pillar_count[up];
    g.points = buffers.points.data() + static_cast<std::ptrdiff_t>(p) * grid.max_points_per_pillar * 4;
    g.has_empty_slot = g.count < grid.max_points_per_pillar;
    float sx = 0.0F, sy = 0.0F, sz = 0.0F;  // in the reference's order, so the means agree
    for (int k = 0; k < g.count; ++k) {
      sx += g.points[4 * k];
      sy += g.points[4 * k + 1];
      sz += g.points[4 * k + 2];
    }
    const float n = static_cast<float>(g.count);
    g.mean_x = sx / n;
    g.mean_y = sy / n;
    g.mean_z = sz / n;
    const int cell = buffers.pillar_cell[up];
    g.centre_x = grid.x_min + (static_cast<float>(cell % cols) + 0.5F) * grid.cell;
    g.centre_y = grid.y_min + (static_cast<float>(cell / cols) + 0.5F) * grid.cell;

    float* out = args.features.data() + up * uc;
    for (int v0 = 0; v0 < vectors; v0 += kMaxVectors) {
      switch (std::min(kMaxVectors, vectors - v0)) {
        case 1: Channels<1>(folded, g, v0, channels, out); break;
        case 2: Channels<2>(folded, g, v0, channels, out); break;
#if HWY_TARGET != HWY_AVX2
        case 3: Channels<3>(folded, g, v0, channels, out); break;
        case 4: Channels<4>(folded, g, v0, channels, out); break;
#endif
        default: break;
      }
    }
  }
}

void FillPillars(KernelTable* table) { table->pillar_net = &PillarNet; }

// NOLINTNEXTLINE(google-readability-namespace-comments)
}  // namespace HWY_NAMESPACE
}  // namespace s2d::kernels::simd
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace s2d::kernels::simd {
HWY_EXPORT(FillPillars);
void fill_pillars(KernelTable& table) noexcept { HWY_DYNAMIC_DISPATCH(FillPillars)(&table); }
}  // namespace s2d::kernels::simd
#endif
