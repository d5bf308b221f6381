# Benchmarks print figures; they are built with the project but are not CTest tests
# (wall-clock figures on a shared machine are evidence, not pass/fail criteria).
add_executable(platform_bench platform_bench.cpp)
target_link_libraries(platform_bench PRIVATE s2d_runtime benchmark::benchmark s2d_warnings)
