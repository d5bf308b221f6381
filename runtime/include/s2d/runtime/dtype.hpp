#pragma once
// Element types of stored tensors (weights files, datasets), with the spelling of the
// safetensors format.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>

namespace s2d::runtime {

// Element types of tensors, with the spelling of the safetensors format.
enum class DType : std::uint8_t { kF32, kF16, kBF16, kF64, kI8, kU8, kI16, kI32, kI64, kBool };

// Bytes per element; every size is a power of two, which the safetensors writer relies on to
// keep each tensor aligned without padding.
[[nodiscard]] constexpr std::size_t dtype_size(DType dtype) noexcept {
  switch (dtype) {
    case DType::kF64:
    case DType::kI64: return 8;
    case DType::kF32:
    case DType::kI32: return 4;
    case DType::kF16:
    case DType::kBF16:
    case DType::kI16: return 2;
    case DType::kI8:
    case DType::kU8:
    case DType::kBool: return 1;
  }
  return 1;
}

[[nodiscard]] constexpr const char* dtype_name(DType dtype) noexcept {
  switch (dtype) {
    case DType::kF32: return "F32";
    case DType::kF16: return "F16";
    case DType::kBF16: return "BF16";
    case DType::kF64: return "F64";
    case DType::kI8: return "I8";
    case DType::kU8: return "U8";
    case DType::kI16: return "I16";
    case DType::kI32: return "I32";
    case DType::kI64: return "I64";
    case DType::kBool: return "BOOL";
  }
  return "?";
}

// Inverse of dtype_name; exact, case-sensitive match, as the format spells them.
[[nodiscard]] constexpr std::optional<DType> parse_dtype(std::string_view name) noexcept {
  constexpr std::array kAll{DType::kF32, DType::kF16, DType::kBF16, DType::kF64, DType::kI8,
                            DType::kU8,  DType::kI16, DType::kI32,  DType::kI64, DType::kBool};
  for (DType dtype : kAll) {
    if (name == dtype_name(dtype)) return dtype;
  }
  return std::nullopt;
}

}  // namespace s2d::runtime
