#pragma once
// Kernel variants: the plain scalar reference, and the SIMD variants compiled with Highway
// for the instruction sets this build targets. The variant is chosen once at init (the best
// the CPU supports, or one named by configuration for tests and comparisons).

#include <cstdint>
#include <span>
#include <string_view>

#include "s2d/platform/status.hpp"

namespace s2d::kernels {

enum class Variant : std::uint8_t {
  kScalar,  // plain C++, the reference every SIMD variant is tested against
  kAvx2,    // x86-64 AVX2 + FMA, 8 float lanes
  kAvx512,  // x86-64 AVX-512 (F, VL, DQ, BW), 16 float lanes
  kNeon,    // AArch64 Advanced SIMD, 4 float lanes
};

[[nodiscard]] const char* variant_name(Variant variant) noexcept;

// The variants this build contains and this CPU can run, best first; scalar is always last.
[[nodiscard]] std::span<const Variant> supported_variants() noexcept;
[[nodiscard]] Variant best_variant() noexcept;

// "auto" (the best supported), "scalar", "avx2", "avx512" or "neon". A named variant the
// CPU or the build lacks is an error, not a silent fallback.
[[nodiscard]] platform::Expected<Variant, platform::InitError> parse_variant(std::string_view name);

}  // namespace s2d::kernels
