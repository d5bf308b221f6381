#include "s2d/sim_harness/frame_render.hpp"

#include <array>
#include <cmath>
#include <cstdio>
#include <vector>

namespace s2d::sim {

namespace {

// One colour per sweeping agent, in agent order (the ego first), distinct from the actors'.
constexpr std::array<Rgb, 6> kSweepColours = {{{255, 255, 255}, {255, 150, 40}, {255, 120, 220}, {120, 255, 255},
                                               {200, 200, 90}, {170, 140, 255}}};

Rgb class_colour(ActorClass c, const Palette& p) noexcept {
  switch (c) {
    case ActorClass::kVehicle: return p.vehicle;
    case ActorClass::kBicycle: return p.bicycle;
    case ActorClass::kPedestrian: return p.pedestrian;
  }
  return p.vehicle;
}

void draw_outline(Canvas& canvas, const Box3& box, Rgb colour, double grow) {
  Box3 b = box;
  b.length += grow;
  b.width += grow;
  const auto c = b.corners();
  canvas.draw_polyline(c, colour, 0.0, true);
}

// Outlines the road users the ego is blind to, by what the frame's sweeps counted on them.
void draw_hidden_outlines(Canvas& c, const SensedFrame& frame, int ego, const OcclusionRule& rule, const Palette& palette) {
  const AgentSweep* mine = frame.sweep_of(ego);
  if (!mine) return;
  for (std::size_t j = 0; j < frame.objects.size(); ++j) {
    const ObjectState& o = frame.objects[j];
    if ((o.agent && o.agent_index == ego) || o.parked || !rule.ego_blind(mine->object_hits[j])) continue;
    Box3 b = o.box;
    b.length += 1.2;
    b.width += 1.2;
    const bool covered = rule.supporter_sees(frame.most_hits_but(ego, j));
    c.draw_polyline(b.corners(), covered ? palette.hidden_covered : palette.hidden_from_all, 0.25, true);
  }
}

}  // namespace

void draw_frame(Canvas& c, const FrameView& view, const FrameRenderOptions& options) {
  const World& w = view.scenario.world;
  const Palette palette;
  const int ego = view.scenario.ego;
  draw_roads(c, w.network(), palette);
  for (const StaticObstacle& o : w.obstacles()) draw_obstacle(c, o, palette);
  c.draw_polyline(view.scenario.route.polyline, palette.route, 0.4);

  // Road users, then agents on top.
  for (const ObjectState& o : w.objects()) {
    if (o.agent) continue;
    c.draw_box(o.box, class_colour(o.cls, palette));
    if (o.event) draw_outline(c, o.box, {255, 255, 255}, 0.6);
  }
  if (view.frame) draw_hidden_outlines(c, *view.frame, ego, options.occlusion, palette);
  for (const Agent& a : w.agents()) {
    if (!a.active) continue;
    if (a.is_vehicle()) {
      c.draw_box(a.body(), a.index == ego ? palette.ego : palette.supporter);
    } else {
      c.draw_circle(a.rsu_pose.position(), 1.0, palette.rsu);
    }
  }
  // Each agent's points, in the world frame through the sensor's true pose.
  if (options.points && view.frame) {
    std::vector<Vec2> pts;
    for (const AgentSweep& s : view.frame->sweeps) {
      pts.clear();
      for (std::size_t i = 0; i < s.points.size(); ++i) {
        const bool ground = s.labels.empty() ? static_cast<double>(s.points[i].z) < -s.sensor_height + 0.15 : s.labels[i] == kGroundId;
        if (ground && !options.ground_points) continue;
        pts.push_back(s.true_pose.to_parent({static_cast<double>(s.points[i].x), static_cast<double>(s.points[i].y)}));
      }
      c.draw_points(pts, kSweepColours[static_cast<std::size_t>(s.agent) % kSweepColours.size()], 1);
    }
  }
  // The expert's plan.
  c.draw_polyline(view.ego_plan.planned_path, palette.waypoints);
  for (const Vec2& p : view.ego_plan.waypoints_world) c.draw_circle(p, 0.35, palette.waypoints);
  const Vec2 t = view.ego_plan.target_point_world;
  const Vec2 square[4] = {t + Vec2{-0.8, -0.8}, t + Vec2{0.8, -0.8}, t + Vec2{0.8, 0.8}, t + Vec2{-0.8, 0.8}};
  c.draw_polygon(square, palette.route);

  char caption[200];
  std::snprintf(caption, sizeof caption, "%s  t %.1f s  %.1f m/s  %s", view.scenario.spec.name.c_str(), w.time_s(),
                w.agent(ego).state.speed_m_s, std::string(to_string(view.ego_plan.reason)).c_str());
  c.draw_text({8.0, 20.0}, caption, {255, 255, 255}, 0.55);
  if (view.frame) c.draw_text({8.0, 40.0}, "red: hidden from the ego, seen by a supporter; grey: hidden from all", {255, 255, 255}, 0.45);
}

platform::Expected<void, InitError> render_frame_png(const FrameView& view, const std::string& path,
                                                     const FrameRenderOptions& options) {
  const Pose2 at = view.scenario.world.agent(view.scenario.ego).sensor_pose();
  const Vec2 centre = at.to_parent({0.25 * options.view_m, 0.0});
  const double half = 0.5 * options.view_m;
  auto canvas = Canvas::create({{centre.x - half, centre.y - half}, {centre.x + half, centre.y + half}}, options.metres_per_pixel);
  if (!canvas) return platform::unexpected(canvas.error());
  draw_frame(*canvas, view, options);
  return canvas->write_png(path);
}

}  // namespace s2d::sim
