s2d_add_test(platform_unit_tests
  SOURCES
    platform/arena_test.cpp
    platform/clock_test.cpp
    platform/log_test.cpp
    platform/mailbox_test.cpp
    platform/periodic_timer_test.cpp
    platform/random_test.cpp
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
    sim/detection_metrics_test.cpp
    sim/expert_test.cpp
    sim/geometry_test.cpp
    sim/lidar_test.cpp
    sim/localisation_test.cpp
    sim/metrics_test.cpp
    sim/path_corridor_test.cpp
    sim/render_test.cpp
    sim/road_network_test.cpp
    sim/scenario_test.cpp
    sim/town_test.cpp
    sim/traffic_models_test.cpp
    sim/vehicle_dynamics_test.cpp
    sim/world_test.cpp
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

# 100 % line coverage of the safety gate: its tests and sources (the gate and the codec it
# decodes with) compiled with --coverage into an executable of their own, so no other
# target carries instrumentation; gcovr then checks the gate's source (label coverage).
if(NOT S2D_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_executable(can_gate_coverage
    can/safety_gate_test.cpp
    ${PROJECT_SOURCE_DIR}/drivers/src/can/safety_gate.cpp
    ${PROJECT_SOURCE_DIR}/drivers/src/can/codec.cpp)
  target_include_directories(can_gate_coverage PRIVATE ${PROJECT_SOURCE_DIR}/drivers/include)
  target_compile_definitions(can_gate_coverage PRIVATE
    S2D_DBC_SOURCE_PATH="${PROJECT_SOURCE_DIR}/drivers/can/select2drive.dbc")
  target_compile_options(can_gate_coverage PRIVATE --coverage -O0)
  target_link_options(can_gate_coverage PRIVATE --coverage)
  target_link_libraries(can_gate_coverage PRIVATE s2d_runtime GTest::gtest GTest::gtest_main s2d_warnings)
  add_test(NAME can_gate_coverage
    COMMAND ${PROJECT_SOURCE_DIR}/tests/can/gate_coverage.sh $<TARGET_FILE:can_gate_coverage>
            ${CMAKE_CURRENT_BINARY_DIR}/CMakeFiles/can_gate_coverage.dir ${PROJECT_SOURCE_DIR})
  set_tests_properties(can_gate_coverage PROPERTIES LABELS "can;coverage")
endif()

# The codec's frames through an independent decoder (python-can + canmatrix + the DBC).
s2d_add_test(can_interop_tests
  SOURCES can/canmatrix_interop_test.cpp
  LIBS s2d_drivers
  LABELS can interop)

# The PID controllers, in closed loop with the SIL vehicle model.
s2d_add_test(control_tests
  SOURCES runtime/control_test.cpp runtime/control_config_test.cpp
  LIBS s2d_sim_harness
  LABELS unit control)

# The SocketCAN driver's logic over a datagram socketpair (any Linux kernel, so it runs in
# every preset), and the same driver on a real CAN_RAW socket on vcan0: skipped, and reported
# by CTest as skipped, where the kernel has no AF_CAN or no vcan0 (the HIL VM runs it too).
s2d_add_test(can_socketcan_tests
  SOURCES can/socketcan_bus_test.cpp
  LIBS s2d_drivers
  LABELS unit can)
s2d_add_test(can_vcan_tests
  SOURCES can/vcan_test.cpp
  LIBS s2d_drivers
  LABELS can vcan)
set_tests_properties(can_vcan_tests PROPERTIES SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")

# V2X: message codecs, channel model (hand values), latency estimate, validation, lockstep link.
s2d_add_test(v2x_unit_tests
  SOURCES
    v2x/channel_model_test.cpp
    v2x/compact_map_test.cpp
    v2x/latency_estimator_test.cpp
    v2x/lockstep_link_test.cpp
    v2x/validation_test.cpp
  LIBS s2d_drivers
  LABELS unit v2x)

# The Cyclone DDS link over loopback, in one process (label v2x; not unit: real sockets).
s2d_add_test(v2x_dds_tests
  SOURCES v2x/dds_link_test.cpp
  LIBS s2d_drivers
  LABELS v2x dds)

# Two processes over real DDS (this test and `s2d v2x echo`) through the channel
# emulator, content checked.
s2d_add_test(v2x_two_process_tests
  SOURCES v2x/two_process_test.cpp
  LIBS s2d_drivers
  LABELS v2x dds)
target_compile_definitions(v2x_two_process_tests PRIVATE S2D_TOOL_PATH="$<TARGET_FILE:s2d>")
add_dependencies(v2x_two_process_tests s2d)

# DDS Security: credentialed agents talk; an attacker with its own CA, or without security,
# neither reads features nor gets a BSM accepted (processes: this test and secure_peer).
add_executable(v2x_secure_peer v2x/secure_peer.cpp)
target_link_libraries(v2x_secure_peer PRIVATE s2d_drivers s2d_warnings)
s2d_add_test(v2x_security_tests
  SOURCES v2x/security_test.cpp
  LIBS s2d_drivers
  LABELS v2x dds security)
target_compile_definitions(v2x_security_tests PRIVATE S2D_SECURE_PEER="$<TARGET_FILE:v2x_secure_peer>")
add_dependencies(v2x_security_tests v2x_secure_peer)

# The perception graph (runtime/perception/): its plumbing on a small profile, and parity
# with the PyTorch mirror on the default profile with random, untrained weights written by
# tools/parity/gen_perception.py (a setup test, as the kernels' parity data).
s2d_add_test(perception_unit_tests
  SOURCES runtime/perception_test.cpp runtime/box_refinement_test.cpp runtime/collaboration_test.cpp
  LIBS s2d_runtime
  LABELS unit runtime perception)
set(S2D_PERCEPTION_PARITY_DIR ${CMAKE_CURRENT_BINARY_DIR}/parity/perception)
add_test(NAME perception_parity_data
  COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/parity/gen_perception.py --out ${S2D_PERCEPTION_PARITY_DIR})
set_tests_properties(perception_parity_data PROPERTIES LABELS "parity;perception" FIXTURES_SETUP perception_parity)
s2d_add_test(perception_parity_tests
  SOURCES runtime/perception_parity_test.cpp
  LIBS s2d_runtime
  LABELS unit parity perception)
set_tests_properties(perception_parity_tests PROPERTIES FIXTURES_REQUIRED perception_parity)
set_property(TEST perception_parity_tests APPEND PROPERTY ENVIRONMENT
  "S2D_PERCEPTION_PARITY_DIR=${S2D_PERCEPTION_PARITY_DIR}")
