// Builds one KernelTable per supported variant, once. The scalar table comes from the
// reference implementations; each SIMD table from the Highway-compiled variants, fetched by
// pretending, for the moment of the fetch, that the CPU supports only that target (Highway's
// own test mechanism), so each table points at exactly one instruction set.

#include "s2d/kernels/kernel_table.hpp"

#include <hwy/targets.h>

#include <array>
#include <mutex>
#include <string>

#include "reference/reference.hpp"
#include "simd/simd.hpp"

namespace s2d::kernels {

namespace {

struct Registry {
  std::array<KernelTable, 4> tables{};
  std::array<bool, 4> present{};
  std::array<Variant, 4> supported{};
  std::size_t supported_count = 0;
};

constexpr std::int64_t hwy_target_of(Variant v) noexcept {
  switch (v) {
    case Variant::kAvx512: return HWY_AVX3;
    case Variant::kAvx2: return HWY_AVX2;
    case Variant::kNeon: return HWY_NEON;
    case Variant::kScalar: return 0;
  }
  return 0;
}

KernelTable scalar_table() {
  KernelTable t;
  t.variant = Variant::kScalar;
  reference::fill_conv(t);
  reference::fill_warp(t);
  reference::fill_attention(t);
  reference::fill_pooling(t);
  reference::fill_pillars(t);
  reference::fill_detection(t);
  reference::fill_confidence(t);
  reference::fill_dense(t);
  return t;
}

KernelTable simd_table(Variant v) {
  KernelTable t;
  t.variant = v;
  hwy::SetSupportedTargetsForTest(hwy_target_of(v));
  hwy::GetChosenTarget().Update(hwy::SupportedTargets());
  simd::fill_conv(t);
  simd::fill_warp(t);
  simd::fill_attention(t);
  simd::fill_pooling(t);
  simd::fill_pillars(t);
  simd::fill_detection(t);
  simd::fill_confidence(t);
  simd::fill_dense(t);
  hwy::SetSupportedTargetsForTest(0);
  hwy::GetChosenTarget().Update(hwy::SupportedTargets());
  return t;
}

const Registry& registry() {
  static Registry r;
  static std::once_flag once;
  std::call_once(once, [] {
    const std::int64_t cpu = hwy::SupportedTargets();
    for (Variant v : {Variant::kAvx512, Variant::kAvx2, Variant::kNeon}) {
      const std::int64_t target = hwy_target_of(v);
      // HWY_TARGETS: the targets compiled here, the same for every kernel source (one set
      // of compile flags for the library).
      if ((HWY_TARGETS & target) == 0 || (cpu & target) == 0) continue;
      r.tables[static_cast<std::size_t>(v)] = simd_table(v);
      r.present[static_cast<std::size_t>(v)] = true;
      r.supported[r.supported_count++] = v;
    }
    r.tables[static_cast<std::size_t>(Variant::kScalar)] = scalar_table();
    r.present[static_cast<std::size_t>(Variant::kScalar)] = true;
    r.supported[r.supported_count++] = Variant::kScalar;
  });
  return r;
}

}  // namespace

const char* variant_name(Variant variant) noexcept {
  switch (variant) {
    case Variant::kScalar: return "scalar";
    case Variant::kAvx2: return "avx2";
    case Variant::kAvx512: return "avx512";
    case Variant::kNeon: return "neon";
  }
  return "unknown";
}

std::span<const Variant> supported_variants() noexcept {
  const Registry& r = registry();
  return {r.supported.data(), r.supported_count};
}

Variant best_variant() noexcept { return supported_variants().front(); }

platform::Expected<Variant, platform::InitError> parse_variant(std::string_view name) {
  if (name == "auto") return best_variant();
  for (Variant v : {Variant::kScalar, Variant::kAvx2, Variant::kAvx512, Variant::kNeon}) {
    if (name != variant_name(v)) continue;
    for (Variant s : supported_variants()) {
      if (s == v) return v;
    }
    return platform::unexpected(platform::InitError{"kernel variant '" + std::string(name) +
                                                    "' is not supported by this build or CPU"});
  }
  return platform::unexpected(
      platform::InitError{"unknown kernel variant '" + std::string(name) + "' (auto, scalar, avx2, avx512, neon)"});
}

const KernelTable& kernel_table(Variant variant) noexcept {
  const Registry& r = registry();
  const auto index = static_cast<std::size_t>(variant);
  if (index >= r.tables.size() || !r.present[index]) platform::contract_violation("kernel variant not supported");
  return r.tables[index];
}

}  // namespace s2d::kernels
