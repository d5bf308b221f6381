include(GoogleTest)

# s2d_add_test(<name> SOURCES ... LIBS ... LABELS ... [SHARED_DATA])
# One test executable, registered with CTest as one test carrying the given labels. With
# SHARED_DATA, its test suites named *SharedData* (they read ../shared/data beside the
# project) are registered apart as <name>_shared_data, label `data`, which CTest reports as
# skipped, not passed, when the data is not there.
#
# In a cross build every test also carries the label of its target architecture (`arm`),
# and runs under the toolchain's emulator (CMAKE_CROSSCOMPILING_EMULATOR).
function(s2d_add_test name)
  cmake_parse_arguments(ARG "SHARED_DATA" "" "SOURCES;LIBS;LABELS" ${ARGN})
  if(CMAKE_CROSSCOMPILING AND CMAKE_SYSTEM_PROCESSOR STREQUAL "aarch64")
    list(APPEND ARG_LABELS arm)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} s2d_test_support s2d_alloc_hooks GTest::gtest GTest::gtest_main s2d_warnings)
  if(S2D_SANITIZE MATCHES "address")
    # gtest's assertion macros make thousands of scoped temporaries; instrumenting each for
    # use-after-scope doubled the tests' compile time under ASan (docs/architecture.md,
    # Tests). The code under test keeps the check.
    target_compile_options(${name} PRIVATE -fno-sanitize-address-use-after-scope)
  endif()
  set(environment "S2D_SOURCE_DIR=${PROJECT_SOURCE_DIR};S2D_SHARED_DATA_DIR=${S2D_SHARED_DATA_DIR}")
  add_test(NAME ${name} COMMAND ${name} --gtest_filter=-*SharedData*)
  set_tests_properties(${name} PROPERTIES LABELS "${ARG_LABELS}" ENVIRONMENT "${environment}")
  if(ARG_SHARED_DATA)
    add_test(NAME ${name}_shared_data COMMAND ${name} --gtest_filter=*SharedData*)
    set_tests_properties(${name}_shared_data PROPERTIES LABELS "${ARG_LABELS};data" ENVIRONMENT "${environment}"
      SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
  endif()
endfunction()

add_library(s2d_test_support STATIC support/scan_files.cpp support/test_paths.cpp)
target_include_directories(s2d_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(s2d_test_support PRIVATE s2d_warnings)

add_subdirectory(unit)
if(S2D_KERNELS_ONLY)
  return()
endif()

add_test(NAME cli_behaviour COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/cli_test.sh $<TARGET_FILE_DIR:s2d> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_behaviour PROPERTIES LABELS "unit;cli")

add_test(NAME can_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/can/can_cli_test.sh $<TARGET_FILE_DIR:s2d> ${PROJECT_SOURCE_DIR})
set_tests_properties(can_cli PROPERTIES LABELS "can;cli")

add_test(NAME sil_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/sil/sil_cli_test.sh $<TARGET_FILE_DIR:s2d> ${PROJECT_SOURCE_DIR})
set_tests_properties(sil_cli PROPERTIES LABELS "sil;cli")
add_test(NAME perception_eval_cli
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/perception/eval_cli_test.sh $<TARGET_FILE_DIR:s2d> ${PROJECT_SOURCE_DIR})
set_tests_properties(perception_eval_cli PROPERTIES LABELS "perception;cli")
# The training mirror's warp against the C++ convention (tools/train/test_fusion_warp.py).
add_test(NAME perception_fusion_warp_mirror COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/train/test_fusion_warp.py)
set_tests_properties(perception_fusion_warp_mirror PROPERTIES LABELS "perception;parity")
# Growing a trained detector by a backbone block starts from the same outputs (tools/train/test_grow.py).
add_test(NAME perception_grow_mirror COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/train/test_grow.py)
set_tests_properties(perception_grow_mirror PROPERTIES LABELS "perception")
# The heading coded as an axis: targets, decoding, both stages' rotation augmentation, and the fusion stage's refusal of older files (tools/train/test_heading.py).
add_test(NAME perception_heading_mirror COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/train/test_heading.py)
set_tests_properties(perception_heading_mirror PROPERTIES LABELS "perception")
# The fusion stage's weighting of the boxes hidden from the ego (tools/train/test_hidden_weight.py).
add_test(NAME perception_hidden_weight COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/train/test_hidden_weight.py)
set_tests_properties(perception_hidden_weight PROPERTIES LABELS "perception")
# The fusion stage's cache of the frozen detector's maps (tools/train/test_feature_cache.py).
add_test(NAME perception_feature_cache COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/train/test_feature_cache.py)
set_tests_properties(perception_feature_cache PROPERTIES LABELS "perception")
# The training mirror's fast forms (flat pillar net, stride-2 convolutions) against the textbook ones (tools/train/test_fast_forms.py).
add_test(NAME perception_fast_forms_mirror COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/train/test_fast_forms.py)
set_tests_properties(perception_fast_forms_mirror PROPERTIES LABELS "perception")
# The model card's evaluation table and its fusion gains (tools/train/test_card_eval.py).
add_test(NAME perception_card_eval COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/train/test_card_eval.py)
set_tests_properties(perception_card_eval PROPERTIES LABELS "perception")
# The checker of the kernel speed targets over bench JSON (tools/bench/check_targets.py).
add_test(NAME bench_check_targets COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/bench/test_check_targets.py)
set_tests_properties(bench_check_targets PROPERTIES LABELS "kernels;cli")
add_test(NAME perception_kitti_shared_data
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/perception/kitti_test.sh $<TARGET_FILE_DIR:s2d> ${PROJECT_SOURCE_DIR})
set_tests_properties(perception_kitti_shared_data PROPERTIES LABELS "perception;cli" SKIP_RETURN_CODE 77)

add_test(NAME layering COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/lint/layering_check.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(layering PROPERTIES LABELS "unit;lint")

if(S2D_SANITIZE)
  add_executable(sanitizer_canary sanitizer/canary.cpp)
  add_test(NAME sanitizer_canary COMMAND sanitizer_canary)
  if(S2D_SANITIZE MATCHES "thread")
    set(canary_report "ThreadSanitizer: data race")
  else()
    set(canary_report "AddressSanitizer: heap-use-after-free")
  endif()
  # The report is what passes the test; the sanitizer must exit, not abort (a signal fails
  # a CTest test whatever its output).
  set_tests_properties(sanitizer_canary PROPERTIES LABELS "unit;sanitizer" PASS_REGULAR_EXPRESSION "${canary_report}"
    ENVIRONMENT "ASAN_OPTIONS=abort_on_error=0")
endif()
add_subdirectory(bench)

# vcan hardware-in-loop: Debian's kernel in qemu-system-x86_64 (TCG, no KVM) runs s2d-runtime
# on vcan0 with candump recording; the capture is decoded on the host (tests/hil). Alone, so
# the guest's 50 Hz sender is not starved by parallel tests on a small CI machine.
add_test(NAME hil_vcan
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/hil/run_hil.sh $<TARGET_FILE:s2d-runtime> $<TARGET_FILE:can_vcan_tests>
          ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/hil)
set_tests_properties(hil_vcan PROPERTIES LABELS "hil" TIMEOUT 180 RUN_SERIAL TRUE)

add_test(NAME v2x_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/v2x/v2x_cli_test.sh $<TARGET_FILE_DIR:s2d>)
set_tests_properties(v2x_cli PROPERTIES LABELS "unit;v2x;cli")

add_test(NAME v2x_loopback_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/v2x/v2x_loopback_test.sh $<TARGET_FILE_DIR:s2d>)
set_tests_properties(v2x_loopback_cli PROPERTIES LABELS "v2x;cli;dds")

# libFuzzer over the V2X receive path (clang-14, a build of its own under build/<preset>/fuzz),
# 20 s per target over the corpus kept in tests/fuzz/corpus.
find_program(S2D_CLANGXX_14 clang++-14)
if(S2D_CLANGXX_14 AND NOT S2D_SANITIZE)
  add_test(NAME v2x_fuzz COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/run_fuzz.sh ${PROJECT_SOURCE_DIR}
                                 ${CMAKE_BINARY_DIR}/fuzz 20)
  set_tests_properties(v2x_fuzz PROPERTIES LABELS "fuzz;v2x" TIMEOUT 300)
endif()
