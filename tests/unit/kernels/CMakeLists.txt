s2d_add_test(kernels_unit_tests
  SOURCES
    attention_test.cpp
    conv_test.cpp
    pooling_test.cpp
    warp_test.cpp
    tensor_test.cpp
  LIBS s2d_kernels
  LABELS unit kernels)
