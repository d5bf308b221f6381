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

add_subdirectory(kernels)
if(S2D_KERNELS_ONLY)
  return()
endif()

s2d_add_test(runtime_unit_tests
  SOURCES
    runtime/config_test.cpp
    runtime/executor_test.cpp
    runtime/latency_histogram_test.cpp
    runtime/safetensors_test.cpp
    runtime/dtype_test.cpp
    runtime/sense_stage_test.cpp
  LIBS s2d_runtime
  LABELS unit runtime)

s2d_add_test(cycle_tests
  SOURCES
    runtime/cycle_loop_test.cpp
  LIBS s2d_drivers
  LABELS unit runtime)

s2d_add_test(drivers_unit_tests
  SOURCES
    drivers/recorded_scans_test.cpp
  LIBS s2d_drivers
  LABELS unit drivers
  SHARED_DATA)

s2d_add_test(sim_unit_tests
  SOURCES
    sim/dataset_test.cpp
    sim/geometry_test.cpp
    sim/lidar_test.cpp
    sim/localisation_test.cpp
    sim/metrics_test.cpp
    sim/random_test.cpp
    sim/render_test.cpp
    sim/road_network_test.cpp
    sim/town_test.cpp
    sim/traffic_models_test.cpp
    sim/vehicle_dynamics_test.cpp
  # OpenCV here only to read rendered PNGs back.
  LIBS s2d_sim_harness nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs
  LABELS unit sil)

# CAN: codec against the DBC, candump logs, safety gate, emulated bus and command sender.
s2d_add_test(can_unit_tests
  SOURCES
    can/candump_test.cpp
    can/codec_test.cpp
    can/command_sender_test.cpp
    can/dbc_table_test.cpp
    can/safety_gate_test.cpp
  LIBS s2d_drivers
  LABELS unit can)
