s2d_add_test(kernels_unit_tests
  SOURCES
    conv_test.cpp
    pillars_test.cpp
    tensor_test.cpp
  LIBS s2d_kernels
  LABELS unit kernels
  SHARED_DATA)
