# The software-in-loop world: town, actors, dynamics, LiDAR, scenarios, expert, metrics,
# datasets. It drives runtimes; nothing below it may include it.
s2d_add_library(s2d_sim_harness
  SOURCES
    src/actors.cpp
    src/can_actuation.cpp
    src/dataset.cpp
    src/dataset_recorder.cpp
    src/detection_metrics.cpp
    src/perception_eval.cpp
    src/expert.cpp
    src/frame_render.cpp
    src/geometry.cpp
    src/lidar.cpp
    src/localisation.cpp
    src/metrics.cpp
    src/path_corridor.cpp
    src/render.cpp
    src/right_of_way.cpp
    src/scenario.cpp
    src/suite.cpp
    src/road_network.cpp
    src/town.cpp
    src/traffic_models.cpp
    src/vehicle_dynamics.cpp
    src/world.cpp
  PUBLIC_DEPS s2d_drivers
  # OpenCV for rendering only; the public headers do not expose it.
  PRIVATE_DEPS nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs)
