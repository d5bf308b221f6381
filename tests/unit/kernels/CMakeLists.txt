s2d_add_test(kernels_unit_tests
  SOURCES
    attention_test.cpp
    conv_test.cpp
    pillars_test.cpp
    pooling_test.cpp
    tensor_test.cpp
    warp_test.cpp
  LIBS s2d_kernels
  LABELS unit kernels
  SHARED_DATA)
if(S2D_KERNELS_ONLY)
  return()
endif()

# Parity with PyTorch and OpenCV: a setup test writes PyTorch's outputs with
# tools/parity/gen_kernels.py (Debian's /usr/bin/python3 with python3-torch), then the test
# compares every variant with them.
set(S2D_PARITY_DIR ${CMAKE_CURRENT_BINARY_DIR}/parity)
add_test(NAME kernels_parity_reference
  COMMAND ${CMAKE_COMMAND} -E env /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/parity/gen_kernels.py
          ${S2D_PARITY_DIR}/kernels.safetensors)
set_tests_properties(kernels_parity_reference PROPERTIES LABELS "parity;kernels" FIXTURES_SETUP kernels_parity)
file(MAKE_DIRECTORY ${S2D_PARITY_DIR})

s2d_add_test(kernels_parity_tests
  SOURCES parity_test.cpp
  LIBS s2d_kernels s2d_runtime opencv_core opencv_imgproc
  LABELS parity kernels)
set_tests_properties(kernels_parity_tests PROPERTIES FIXTURES_REQUIRED kernels_parity)
set_property(TEST kernels_parity_tests APPEND PROPERTY ENVIRONMENT "S2D_PARITY_DIR=${S2D_PARITY_DIR}")
