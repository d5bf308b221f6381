#include "plan_script.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

namespace s2d::tools {

using platform::Expected;
using platform::InitError;
using platform::unexpected;

namespace {

// Splits on blanks and parses each token as a finite double; the error names the token.
Expected<std::vector<double>, std::string> numbers(const std::string& line) {
  std::vector<double> values;
  std::istringstream in(line);
  std::string token;
  while (in >> token) {
    double v = 0.0;
    const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
    if (ec != std::errc() || end != token.data() + token.size() || !std::isfinite(v)) {
      return unexpected("'" + token + "' is not a finite number");
    }
    values.push_back(v);
  }
  return values;
}

Expected<PlanStep, std::string> step_from(const std::vector<double>& v) {
  if (v.size() != kPlanLineValues) {
    return unexpected("expected " + std::to_string(kPlanLineValues) + " numbers (speed, then 10 waypoints x y), got " +
                      std::to_string(v.size()));
  }
  PlanStep step;
  step.speed_m_s = v[0];
  if (step.speed_m_s < 0.0) return unexpected(std::string("speed must not be negative"));
  for (std::size_t k = 0; k < runtime::kPlanWaypoints; ++k) {
    runtime::Waypoint& w = step.plan.waypoints[k];
    w.x_m = v[1 + 2 * k];
    w.y_m = v[2 + 2 * k];
    if (std::hypot(w.x_m, w.y_m) > runtime::WaypointController::kMaxWaypointRangeM) {
      return unexpected("waypoint " + std::to_string(k) + " is farther than " +
                        std::to_string(static_cast<int>(runtime::WaypointController::kMaxWaypointRangeM)) + " m");
    }
  }
  return step;
}

}  // namespace

Expected<std::vector<PlanStep>, InitError> parse_plan_script(const std::string& text, const std::string& origin) {
  std::vector<PlanStep> steps;
  std::istringstream in(text);
  std::string line;
  for (std::size_t number = 1; std::getline(in, line); ++number) {
    if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    auto values = numbers(line);
    auto step = values ? step_from(*values) : unexpected(values.error());
    if (!step) return unexpected(InitError{origin + ":" + std::to_string(number) + ": " + step.error()});
    steps.push_back(*step);
  }
  if (steps.empty()) return unexpected(InitError{origin + ": no plan lines (one decision cycle per line)"});
  return steps;
}

Expected<std::vector<PlanStep>, InitError> load_plan_script(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) return unexpected(InitError{file.string() + ": cannot open the plan file"});
  std::ostringstream text;
  text << in.rdbuf();
  return parse_plan_script(text.str(), file.string());
}

}  // namespace s2d::tools
