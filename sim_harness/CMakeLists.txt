# The software-in-loop world: town, actors, dynamics, LiDAR, scenarios, expert, metrics,
# datasets. It drives runtimes; nothing below it may include it.
s2d_add_library(s2d_sim_harness
  SOURCES
    src/geometry.cpp
    src/random.cpp
    src/render.cpp
    src/road_network.cpp
    src/town.cpp
  PUBLIC_DEPS s2d_drivers
  # Rendering only; the public headers do not expose OpenCV.
  PRIVATE_DEPS opencv_core opencv_imgproc opencv_imgcodecs)
