# Pure compute on caller-owned memory: a scalar reference per kernel (src/reference/) and
# Highway variants (src/simd/) compiled for AVX2, AVX-512 and NEON, chosen once at init.
s2d_add_library(s2d_kernels
  SOURCES
    src/attention.cpp
    src/confidence.cpp
    src/conv_pack.cpp
    src/detection.cpp
    src/kernel_table.cpp
    src/pillars.cpp
    src/reference/attention_ref.cpp
    src/reference/confidence_ref.cpp
    src/reference/conv_ref.cpp
    src/reference/dense_ref.cpp
    src/reference/detection_ref.cpp
    src/reference/pillars_ref.cpp
    src/reference/pooling_ref.cpp
    src/reference/warp_ref.cpp
    src/simd/attention_simd.cpp
    src/simd/confidence_simd.cpp
    src/simd/conv_simd.cpp
    src/simd/dense_simd.cpp
    src/simd/detection_simd.cpp
    src/simd/pillars_simd.cpp
    src/simd/pooling_simd.cpp
    src/simd/warp_simd.cpp
    src/warp.cpp
  PUBLIC_DEPS s2d_platform
  PRIVATE_DEPS hwy::hwy)
target_include_directories(s2d_kernels PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
# Only the targets the project tests and ships: AVX2, AVX-512 (and Highway's static
# baseline) on x86-64, NEON on AArch64. SSSE3/SSE4 and SVE would multiply compile time for
# machines this runtime does not target.
target_compile_definitions(s2d_kernels PRIVATE
  "HWY_DISABLED_TARGETS=(HWY_SSSE3|HWY_SSE4|HWY_SVE|HWY_SVE2|HWY_SVE_256|HWY_SVE2_128)")
