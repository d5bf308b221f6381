#pragma once
// Entry points of the Highway-compiled kernels, one fill function per family. Each
// src/simd/*.cpp is compiled once per target by hwy/foreach_target.h; its fill function
// takes the variant Highway currently dispatches to (kernel_table.cpp selects one target at
// a time).

#include "s2d/kernels/kernel_table.hpp"

namespace s2d::kernels::simd {

void fill_conv(KernelTable& table) noexcept;
void fill_warp(KernelTable& table) noexcept;
void fill_attention(KernelTable& table) noexcept;
void fill_pooling(KernelTable& table) noexcept;
void fill_pillars(KernelTable& table) noexcept;
void fill_detection(KernelTable& table) noexcept;
void fill_confidence(KernelTable& table) noexcept;
void fill_dense(KernelTable& table) noexcept;

}  // namespace s2d::kernels::simd
