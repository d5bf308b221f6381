# Synthetic world, LiDAR ray casting, dynamics, scenarios, metrics (the SIL harness issue).
# The target exists now so that the chain drivers <- sim_harness <- tools is in place.
add_library(s2d_sim_harness INTERFACE)
target_link_libraries(s2d_sim_harness INTERFACE s2d_drivers)
