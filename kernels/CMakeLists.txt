# Pure compute on caller-owned memory (pillars, convolutions, warp, attention, NMS, ...).
# Header and source files arrive with the kernels issue; the target exists now so that the
# dependency chain platform <- kernels <- runtime is in place from the first commit.
add_library(s2d_kernels INTERFACE)
target_link_libraries(s2d_kernels INTERFACE s2d_platform)
