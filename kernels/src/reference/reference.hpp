#pragma once
// The scalar reference kernels: plain loops, written for clarity, that every SIMD variant is
// tested against (and that run where no SIMD variant does). One fill function per family.

#include "s2d/kernels/kernel_table.hpp"

namespace s2d::kernels::reference {

void fill_conv(KernelTable& table) noexcept;
void fill_warp(KernelTable& table) noexcept;
void fill_attention(KernelTable& table) noexcept;
void fill_pooling(KernelTable& table) noexcept;
void fill_pillars(KernelTable& table) noexcept;
void fill_detection(KernelTable& table) noexcept;
void fill_confidence(KernelTable& table) noexcept;
void fill_dense(KernelTable& table) noexcept;

}  // namespace s2d::kernels::reference
