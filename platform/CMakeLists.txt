s2d_add_library(s2d_platform
  SOURCES
    src/arena.cpp
    src/clock.cpp
    src/log.cpp
    src/periodic_timer.cpp
    src/realtime.cpp
    src/status.cpp
  PUBLIC_DEPS Threads::Threads)

# Counts heap allocations by replacing operator new (and, outside sanitizer builds, malloc).
# Linked only into executables that want the count: tests and s2d-runtime.
add_library(s2d_alloc_counter OBJECT src/alloc_counter.cpp)
target_include_directories(s2d_alloc_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(s2d_alloc_counter PRIVATE s2d_warnings)
