include(GoogleTest)

# s2d_add_test(<name> SOURCES ... LIBS ... LABELS ...)
# One test executable, registered with CTest as one test carrying the given labels.
function(s2d_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;LABELS;ENVIRONMENT" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} s2d_test_support GTest::gtest GTest::gtest_main s2d_warnings)
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS "${ARG_LABELS}" ENVIRONMENT
    "S2D_SOURCE_DIR=${PROJECT_SOURCE_DIR};S2D_SHARED_DATA_DIR=${S2D_SHARED_DATA_DIR};${ARG_ENVIRONMENT}")
endfunction()

add_library(s2d_test_support STATIC support/test_paths.cpp)
target_include_directories(s2d_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(s2d_test_support PUBLIC s2d_alloc_counter PRIVATE s2d_warnings)

add_subdirectory(unit)
