# Build options shared by every target of the project.

set(S2D_SANITIZE "" CACHE STRING "Sanitizers for the whole build: '', 'address,undefined' or 'thread'")
set_property(CACHE S2D_SANITIZE PROPERTY STRINGS "" "address,undefined" "thread")

set(S2D_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Shared data beside the project (real LiDAR scans used as test input)")

# Warnings as errors for the project's own code only: third-party headers come in as
# SYSTEM includes through their imported targets, so they cannot break the build.
add_library(s2d_warnings INTERFACE)
target_compile_options(s2d_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Werror
  -Wshadow -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Wconversion -Wsign-conversion
  -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)

if(S2D_SANITIZE)
  add_compile_options(-fsanitize=${S2D_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${S2D_SANITIZE})
  # The allocation counter replaces malloc only where no sanitizer already intercepts it.
  add_compile_definitions(S2D_SANITIZER_BUILD=1)
endif()

# s2d_add_library(<name> <folder-target-deps...> SOURCES ...)
# A folder library with its public headers under <folder>/include/s2d/<folder>/.
function(s2d_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${name} ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE s2d_warnings ${ARG_PRIVATE_DEPS})
endfunction()
