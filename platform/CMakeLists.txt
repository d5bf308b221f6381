s2d_add_library(s2d_platform
  SOURCES
    src/alloc_counter.cpp
    src/arena.cpp
    src/clock.cpp
    src/log.cpp
    src/periodic_timer.cpp
    src/random.cpp
    src/realtime.cpp
    src/status.cpp
  PUBLIC_DEPS Threads::Threads)

# Makes the allocation counters move by replacing malloc (or, in sanitizer builds, operator
# new). Linked only into executables that want the count: tests and s2d-runtime.
add_library(s2d_alloc_hooks OBJECT src/alloc_hooks.cpp)
target_link_libraries(s2d_alloc_hooks PUBLIC s2d_platform PRIVATE s2d_warnings)
