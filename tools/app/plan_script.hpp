#pragma once
// A scripted drive for s2d-runtime's CAN mode: a recorded sequence of decision-cycle plans
// that stands in for perception and planning (the HIL test and bench runs against a real
// bus use it). Text, one decision cycle per line, '#' starts a comment, blank lines skipped:
//
//   speed_m_s  x0 y0  x1 y1  ...  x9 y9
//
// the ego speed measured at that cycle (the controller's feedback, recorded with the plan)
// and the planner's 10 waypoints in the ego frame (x forward, y left, metres), waypoint k
// (k + 1) x control.waypoint_period_s ahead. Every value must be finite, the speed >= 0 and
// every waypoint within WaypointController::kMaxWaypointRangeM: a bad line is refused with
// the file, line and reason, never skipped (a gap would be a stall in the recording).
//
// Read once at start-up (allocates); the drive loop then only indexes it.

#include <filesystem>
#include <string>
#include <vector>

#include "s2d/platform/status.hpp"
#include "s2d/runtime/control/waypoint_controller.hpp"

namespace s2d::tools {

struct PlanStep {
  double speed_m_s = 0.0;
  runtime::Plan plan;
};

// Values per line: the speed and 10 (x, y) pairs.
inline constexpr std::size_t kPlanLineValues = 1 + 2 * runtime::kPlanWaypoints;

[[nodiscard]] platform::Expected<std::vector<PlanStep>, platform::InitError> parse_plan_script(
    const std::string& text, const std::string& origin);
[[nodiscard]] platform::Expected<std::vector<PlanStep>, platform::InitError> load_plan_script(
    const std::filesystem::path& file);

}  // namespace s2d::tools
