s2d_add_test(kernels_unit_tests
  SOURCES
    attention_test.cpp
    confidence_test.cpp
    conv_test.cpp
    dense_test.cpp
    detection_test.cpp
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

# Parity with PyTorch and OpenCV. Setup tests write PyTorch's outputs into the build tree
# with the PyTorch of this machine (Debian's /usr/bin/python3 with python3-torch):
# tools/parity/gen_kernels.py (convolutions, warps, attention, pooling, resize) and
# tools/parity/gen_dense.py (nn.Linear, nn.GRUCell); the test then compares every variant
# with them, and with OpenCV (cv::remap, cv::warpAffine, cv::filter2D), which only this
# test executable links.
set(S2D_PARITY_DIR ${CMAKE_CURRENT_BINARY_DIR}/parity)
file(MAKE_DIRECTORY ${S2D_PARITY_DIR})
add_test(NAME kernels_parity_reference
  COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/parity/gen_kernels.py ${S2D_PARITY_DIR}/kernels.safetensors)
add_test(NAME kernels_parity_dense_data
  COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/parity/gen_dense.py --out ${S2D_PARITY_DIR}/dense_parity.safetensors)
set_tests_properties(kernels_parity_reference kernels_parity_dense_data PROPERTIES
  LABELS "parity;kernels" FIXTURES_SETUP kernels_parity)

s2d_add_test(kernels_parity_tests
  SOURCES
    dense_parity_test.cpp
    gaussian_parity_test.cpp
    parity_test.cpp
  LIBS s2d_kernels s2d_runtime opencv_core opencv_imgproc
  LABELS parity kernels)
set_tests_properties(kernels_parity_tests PROPERTIES FIXTURES_REQUIRED kernels_parity)
set_property(TEST kernels_parity_tests APPEND PROPERTY ENVIRONMENT
  "S2D_PARITY_DIR=${S2D_PARITY_DIR}" "S2D_DENSE_PARITY_FILE=${S2D_PARITY_DIR}/dense_parity.safetensors")
