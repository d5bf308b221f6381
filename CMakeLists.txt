cmake_minimum_required(VERSION 3.25)
project(select2drive VERSION 0.1.0 LANGUAGES C CXX)

# One library target per top-level folder; each links only the folder below it, so the
# dependency direction of DESIGN.md section 3 is enforced by the build:
#   platform <- kernels <- runtime <- drivers <- sim_harness <- tools
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(cmake/s2d_options.cmake)

# Cross builds for ECUs (the arm64 preset) take platform/ and kernels/ with their tests only:
# the layers an ECU port starts from, and the ones with architecture-specific code.
option(S2D_KERNELS_ONLY "Build only platform/ and kernels/ and their tests" OFF)

find_package(Threads REQUIRED)
find_package(hwy REQUIRED)
find_package(GTest REQUIRED)
if(NOT S2D_KERNELS_ONLY)
  find_package(Eigen3 3.4 REQUIRED NO_MODULE)
  find_package(CycloneDDS REQUIRED)
  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
  find_package(yaml-cpp REQUIRED)
  find_package(nlohmann_json 3.10 REQUIRED)
  find_package(benchmark REQUIRED)
endif()

enable_testing()

add_subdirectory(platform)
add_subdirectory(kernels)
if(NOT S2D_KERNELS_ONLY)
  add_subdirectory(runtime)
  add_subdirectory(drivers)
  add_subdirectory(sim_harness)
  add_subdirectory(tools)
endif()
add_subdirectory(tests)
