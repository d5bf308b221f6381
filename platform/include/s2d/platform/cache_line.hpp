#pragma once
#include <cstddef>

namespace s2d::platform {

// 64 bytes on x86-64 and the Cortex-A cores of current ECUs. A fixed constant rather than
// std::hardware_destructive_interference_size, whose value may differ between translation
// units compiled with different -mtune and which GCC warns about in headers.
inline constexpr std::size_t kCacheLine = 64;

}  // namespace s2d::platform
