configure_file(cli/s2d_version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/s2d_version.hpp @ONLY)

# Argument parsing shared by every executable.
add_library(s2d_cli STATIC cli/arg_parser.cpp)
target_include_directories(s2d_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(s2d_cli PRIVATE s2d_warnings)

# The composition root of a runtime process: runtime + drivers, never the simulator.
add_library(s2d_runtime_app STATIC app/runtime_app.cpp app/can_drive.cpp app/plan_script.cpp)
target_include_directories(s2d_runtime_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(s2d_runtime_app PUBLIC s2d_drivers PRIVATE s2d_warnings)

add_executable(s2d-runtime s2d_runtime/main.cpp)
target_link_libraries(s2d-runtime PRIVATE s2d_runtime_app s2d_cli s2d_alloc_hooks s2d_warnings)

# The benchmarks behind `s2d bench kernels`: cases, the machine's limits, and the peers.
add_library(s2d_bench STATIC bench/cases_core.cpp bench/cases_eigen.cpp bench/cases_lidar.cpp bench/cases_world.cpp bench/cases_pillars.cpp
  bench/cases_tail.cpp bench/perception_bench.cpp
  bench/harness.cpp bench/kernel_bench.cpp bench/sil_bench.cpp
  bench/machine_limits.cpp)
target_include_directories(s2d_bench PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(s2d_bench PRIVATE S2D_DEFAULT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(s2d_bench PUBLIC s2d_kernels s2d_sim_harness PRIVATE hwy::hwy opencv_core opencv_imgproc
  nlohmann_json::nlohmann_json Eigen3::Eigen s2d_warnings)
# Eigen's packet math is fixed at compile time: build the comparison for AVX-512 (it only
# runs where the CPU has it), so Eigen is measured at its best on this machine. GCC 12 warns
# falsely inside its own avx512fintrin.h as inlined into Eigen (maybe-uninitialized).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set_source_files_properties(bench/cases_eigen.cpp PROPERTIES COMPILE_OPTIONS "-march=x86-64-v4;-Wno-maybe-uninitialized")
endif()

add_executable(s2d s2d/main.cpp s2d/can_commands.cpp s2d/command_support.cpp s2d/eval_commands.cpp s2d/sil_commands.cpp s2d/v2x_latency.cpp s2d/v2x_loopback.cpp)
target_link_libraries(s2d PRIVATE s2d_runtime_app s2d_sim_harness s2d_bench s2d_cli s2d_alloc_hooks s2d_warnings)
target_compile_definitions(s2d PRIVATE
  S2D_DEFAULT_PERCEPTION_WEIGHTS="${PROJECT_SOURCE_DIR}/runtime/models/perception_default.safetensors")
