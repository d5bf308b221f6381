s2d_add_library(s2d_drivers
  SOURCES
    src/can/candump.cpp
    src/can/codec.cpp
    src/can/command_sender.cpp
    src/can/emulated_bus.cpp
    src/can/socketcan_bus.cpp
    src/can/safety_gate.cpp
    src/lidar/recorded_scans.cpp
    src/v2x/channel_emulator.cpp
    src/v2x/dds_link.cpp
    src/v2x/idl_mapping.cpp
    src/v2x/lockstep_link.cpp
  PUBLIC_DEPS s2d_runtime)

# The DBC the codec's static table mirrors; tools print it (s2d can dbc) and tests parse it.
target_compile_definitions(s2d_drivers PRIVATE S2D_DBC_SOURCE_PATH="${CMAKE_CURRENT_SOURCE_DIR}/can/select2drive.dbc")

# The V2X wire types, compiled by Cyclone's idlc into C (type descriptors and structs). The
# generated C is compiled in a library of its own, without the project's warnings (it is
# not ours to fix); drivers/src/v2x maps it onto the runtime's message structs.
idlc_generate(TARGET s2d_v2x_idl FILES idl/s2d_v2x.idl)
add_library(s2d_v2x_types STATIC)
target_link_libraries(s2d_v2x_types PRIVATE s2d_v2x_idl PUBLIC CycloneDDS::ddsc)
target_include_directories(s2d_v2x_types PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(s2d_drivers PRIVATE s2d_v2x_types)

# The DDS Security plugins of Debian's Cyclone live outside the loader's path
# (/usr/lib/<triplet>/libddsc0debian/): the link names them by full path.
target_compile_definitions(s2d_drivers PRIVATE
  S2D_DDS_SECURITY_AUTH="$<TARGET_FILE:CycloneDDS::dds_security_auth>"
  S2D_DDS_SECURITY_CRYPTO="$<TARGET_FILE:CycloneDDS::dds_security_crypto>"
  S2D_DDS_SECURITY_AC="$<TARGET_FILE:CycloneDDS::dds_security_ac>")
