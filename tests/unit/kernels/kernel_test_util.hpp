#pragma once
// Shared by the kernel tests: the variants to test, random inputs, and output buffers
// poisoned with NaN everywhere a kernel must not write (guards before and after, padding
// between pixels and rows), so a stray store is caught, not just a wrong value.

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "s2d/kernels/kernel_table.hpp"
#include "s2d/kernels/tensor.hpp"

namespace s2d::kernels::test {

// Every SIMD variant this CPU runs (the scalar reference is what they are compared with).
inline std::vector<Variant> simd_variants() {
  std::vector<Variant> out;
  for (Variant v : supported_variants()) {
    if (v != Variant::kScalar) out.push_back(v);
  }
  return out;
}

inline std::string variant_param_name(const ::testing::TestParamInfo<Variant>& info) {
  return variant_name(info.param);
}

inline void fill_uniform(std::vector<float>& values, std::uint32_t seed, float lo = -1.0F, float hi = 1.0F) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> dist(lo, hi);
  for (float& v : values) v = dist(rng);
}

inline std::vector<float> uniform(std::size_t n, std::uint32_t seed, float lo = -1.0F, float hi = 1.0F) {
  std::vector<float> v(n);
  fill_uniform(v, seed, lo, hi);
  return v;
}

// A quiet NaN with a payload no arithmetic produces, so "still poison" means "never written".
inline constexpr std::uint32_t kPoisonBits = 0x7FC0DEADU;
inline float poison_value() {
  float f;
  std::memcpy(&f, &kPoisonBits, sizeof f);
  return f;
}
inline bool is_poison(float f) {
  std::uint32_t bits;
  std::memcpy(&bits, &f, sizeof bits);
  return bits == kPoisonBits;
}

// An H x W x C map inside a larger poisoned buffer: `pad_channels` poisoned floats after
// each pixel's channels, `pad_row` after each row, `guard` before and after the whole map.
class PoisonedMap {
 public:
  PoisonedMap(std::int64_t h, std::int64_t w, std::int64_t c, std::int64_t pad_channels = 3, std::int64_t pad_row = 5,
              std::int64_t guard = 64)
      : h_(h), w_(w), c_(c), pixel_stride_(c + pad_channels), row_stride_(w * (c + pad_channels) + pad_row),
        guard_(guard), storage_(static_cast<std::size_t>(2 * guard + h * row_stride_ + 16), poison_value()) {}

  [[nodiscard]] Hwc view() { return Hwc(storage_.data() + guard_, {h_, w_, c_}, {row_stride_, pixel_stride_, 1}); }
  [[nodiscard]] ConstHwc cview() const {
    return ConstHwc(storage_.data() + guard_, {h_, w_, c_}, {row_stride_, pixel_stride_, 1});
  }

  // Fills the map's own elements (not the poison around them).
  void fill(const std::vector<float>& values) {
    Hwc v = view();
    std::size_t i = 0;
    for (std::int64_t y = 0; y < h_; ++y)
      for (std::int64_t x = 0; x < w_; ++x)
        for (std::int64_t ch = 0; ch < c_; ++ch) v(y, x, ch) = values.at(i++);
  }

  // Counts elements outside the map that are no longer poison (must stay 0).
  [[nodiscard]] std::size_t poison_damage() const {
    std::size_t damaged = 0;
    for (std::size_t i = 0; i < storage_.size(); ++i) {
      if (!inside(static_cast<std::int64_t>(i)) && !is_poison(storage_[i])) ++damaged;
    }
    return damaged;
  }
  // Counts elements of the map still poison (a kernel that skipped an output).
  [[nodiscard]] std::size_t unwritten() const {
    std::size_t n = 0;
    const ConstHwc v = cview();
    for (std::int64_t y = 0; y < h_; ++y)
      for (std::int64_t x = 0; x < w_; ++x)
        for (std::int64_t ch = 0; ch < c_; ++ch) n += is_poison(v(y, x, ch)) ? 1U : 0U;
    return n;
  }

 private:
  [[nodiscard]] bool inside(std::int64_t index) const {
    const std::int64_t offset = index - guard_;
    if (offset < 0 || offset >= h_ * row_stride_) return false;
    const std::int64_t in_row = offset % row_stride_;
    return in_row < w_ * pixel_stride_ && in_row % pixel_stride_ < c_;
  }

  std::int64_t h_, w_, c_, pixel_stride_, row_stride_, guard_;
  std::vector<float> storage_;
};

// Largest |a - b| / (atol + rtol |b|) over two maps of equal shape; <= 1 means close.
inline double worst_ratio(const ConstHwc& a, const ConstHwc& b, double atol, double rtol) {
  double worst = 0.0;
  for (std::int64_t y = 0; y < a.shape(0); ++y)
    for (std::int64_t x = 0; x < a.shape(1); ++x)
      for (std::int64_t c = 0; c < a.shape(2); ++c) {
        const double va = a(y, x, c);
        const double vb = b(y, x, c);
        const double r = std::abs(va - vb) / (atol + rtol * std::abs(vb));
        if (!(r <= worst)) worst = std::isnan(r) ? 1e30 : r;
      }
  return worst;
}

}  // namespace s2d::kernels::test
