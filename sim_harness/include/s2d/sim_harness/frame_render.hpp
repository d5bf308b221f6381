#pragma once
// A BEV picture of one simulation frame: the roads, the world's static obstacles, the road
// users by class (event actors outlined; on sensed frames, those the ego is blind to outlined
// by the occlusion rule), the agents (ego, supporters, RSUs), each agent's LiDAR points in a
// colour of its own, the ego's route, the expert's planned path, its 10 waypoints and its
// navigation target, with a caption.

#include <string>

#include "s2d/platform/status.hpp"
#include "s2d/sim_harness/render.hpp"
#include "s2d/sim_harness/suite.hpp"

namespace s2d::sim {

struct FrameRenderOptions {
  double metres_per_pixel = 0.125;
  double view_m = 100.0;    // side of the square around the ego, which sits a quarter below the centre
  bool points = true;
  bool ground_points = false;  // the ground returns of every sweep (many, and they hide the roads)
  OcclusionRule occlusion;     // which road users the outlines call hidden
};

// Draws the frame onto a canvas the caller made (render_frame_png's picture, for tests).
void draw_frame(Canvas& canvas, const FrameView& view, const FrameRenderOptions& options = {});

[[nodiscard]] platform::Expected<void, InitError> render_frame_png(const FrameView& view, const std::string& path,
                                                                   const FrameRenderOptions& options = {});

}  // namespace s2d::sim
