#pragma once
// A row of zeros that kernels read in place of pixels outside their input (zero padding),
// so inner loops need no bounds branches. Long enough for the widest supported channel count.

#include "s2d/kernels/conv.hpp"

namespace s2d::kernels {

alignas(64) inline constexpr float kZeroRow[kMaxConvChannels] = {};

}  // namespace s2d::kernels
