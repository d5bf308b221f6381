s2d_add_library(s2d_drivers
  SOURCES
    src/can/candump.cpp
    src/can/codec.cpp
    src/can/command_sender.cpp
    src/can/emulated_bus.cpp
    src/can/socketcan_bus.cpp
    src/can/safety_gate.cpp
    src/lidar/recorded_scans.cpp
  PUBLIC_DEPS s2d_runtime)

# The DBC the codec's static table mirrors; tools print it (s2d can dbc) and tests parse it.
target_compile_definitions(s2d_drivers PRIVATE S2D_DBC_SOURCE_PATH="${CMAKE_CURRENT_SOURCE_DIR}/can/select2drive.dbc")
