#pragma once
// Lanes of the test town that the sim tests stage their road users on.

#include <cmath>

#include "s2d/sim_harness/road_network.hpp"

namespace s2d::sim::test_lanes {

// A straight road lane with a same-direction lane on its left and room for a pass, or -1.
inline int straight_lane_with_a_left_lane(const RoadNetwork& net, double min_length) {
  for (const Lane& l : net.lanes()) {
    if (l.is_connector() || l.left_neighbour < 0 || l.length() < min_length) continue;
    if (norm(l.points.back() - l.points.front()) > l.length() - 0.5) return l.id;
  }
  return -1;
}

}  // namespace s2d::sim::test_lanes
