s2d_add_library(s2d_runtime
  SOURCES
    src/config.cpp
    src/control/waypoint_controller.cpp
    src/control/window_pid.cpp
    src/executor.cpp
    src/cycle_loop.cpp
    src/latency_histogram.cpp
    src/perception/box_refinement.cpp
    src/perception/collaboration.cpp
    src/perception/perception_model.cpp
    src/perception/profile.cpp
    src/point_cloud.cpp
    src/safetensors.cpp
    src/stages/sense_stage.cpp
    src/stats_report.cpp
    src/v2x/channel_model.cpp
    src/v2x/compact_map.cpp
    src/v2x/latency_estimator.cpp
    src/v2x/messages.cpp
    src/v2x/validation.cpp
  PUBLIC_DEPS s2d_kernels
  PRIVATE_DEPS yaml-cpp nlohmann_json::nlohmann_json)
