s2d_add_test(platform_unit_tests
  SOURCES
    platform/arena_test.cpp
    platform/clock_test.cpp
    platform/log_test.cpp
    platform/mailbox_test.cpp
    platform/periodic_timer_test.cpp
    platform/realtime_test.cpp
    platform/spsc_ring_test.cpp
    platform/status_test.cpp
    platform/alloc_counter_test.cpp
  LIBS s2d_platform
  LABELS unit platform)

s2d_add_test(platform_concurrency_tests
  SOURCES
    platform/concurrency_stress_test.cpp
  LIBS s2d_platform
  LABELS unit platform concurrency)
