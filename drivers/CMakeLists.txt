s2d_add_library(s2d_drivers
  SOURCES
    src/lidar/recorded_scans.cpp
  PUBLIC_DEPS s2d_runtime)
