#include "s2d/sim_harness/can_actuation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <variant>

namespace s2d::sim {

namespace {

platform::TimePoint at(double time_s) noexcept {
  return platform::TimePoint{platform::Duration{static_cast<std::int64_t>(std::llround(time_s * 1e9))}};
}

bool counter_accepted(drivers::can::CounterCheck c) noexcept {
  using drivers::can::CounterCheck;
  return c == CounterCheck::kInitial || c == CounterCheck::kOk || c == CounterCheck::kLost;
}

}  // namespace

CanActuatedEgo::CanActuatedEgo(const runtime::ControlConfig& control) noexcept
    : controller_(control), bus_(clock_), sender_(commands_, bus_.runtime_side(), {control.command_rate_hz, 5}) {}

platform::Expected<std::unique_ptr<CanActuatedEgo>, platform::InitError> CanActuatedEgo::create(
    const runtime::ControlConfig& control) {
  if (!(control.command_rate_hz >= 10.0 && control.command_rate_hz <= 100.0))
    return platform::unexpected(platform::InitError{"can actuation: command_rate_hz must be in [10, 100]"});
  return std::unique_ptr<CanActuatedEgo>(new CanActuatedEgo(control));
}

void CanActuatedEgo::decide(const ExpertOutput& plan, double speed_m_s, double time_s) noexcept {
  run_until(at(time_s));  // the world's time has come: the plan is not from the future
  runtime::Plan p;
  for (std::size_t k = 0; k < runtime::kPlanWaypoints; ++k) p.waypoints[k] = {plan.waypoints[k].x, plan.waypoints[k].y};
  runtime::ActuationCommand command;
  command.sequence = ++sequence_;
  command.plan_stamp = at(time_s);
  if (auto out = controller_.step(p, speed_m_s)) {
    command.plan_valid = true;
    command.steer = out->steer;
    command.throttle = out->throttle;
    command.brake = out->brake;
  } else {
    ++stats_.plans_refused;  // published as "no plan": the gate stops the vehicle
  }
  commands_.write(command);
  ++stats_.decisions;
}

VehicleControl CanActuatedEgo::step(double time_s) noexcept {
  run_until(at(time_s));
  return applied_;
}

void CanActuatedEgo::run_until(platform::TimePoint until) noexcept {
  // Every 1 ms slot up to `until`, polling the sender at each; it emits on its own grid.
  // The clock moves with the world, so the bus stamps and the gate's plan ages are on the
  // plans' timeline.
  while (true) {
    const platform::TimePoint now = clock_.now();
    sender_.poll(now);
    receive_frames();
    if (now >= until) break;
    clock_.advance(std::min<platform::Duration>(std::chrono::milliseconds(1), until - now));
  }
}

void CanActuatedEgo::receive_frames() noexcept {
  runtime::TimedCanFrame rx;
  while (bus_.vehicle_side().receive(rx).is_ok()) {
    auto decoded = drivers::can::decode(rx.frame);
    if (!decoded) {
      ++stats_.frames_rejected;
      continue;
    }
    if (const auto* s = std::get_if<drivers::can::SteeringCommandMsg>(&*decoded)) {
      if (!counter_accepted(steering_counter_.check(s->counter))) {
        ++stats_.frames_rejected;
        continue;
      }
      applied_.steer = s->steer;
      ++stats_.frames_applied;
    } else if (const auto* l = std::get_if<drivers::can::LongitudinalCommandMsg>(&*decoded)) {
      if (!counter_accepted(longitudinal_counter_.check(l->counter))) {
        ++stats_.frames_rejected;
        continue;
      }
      applied_.throttle = l->throttle;
      applied_.brake = l->brake;
      ++stats_.frames_applied;
    } else {
      ++stats_.status_frames;
    }
  }
}

CanActuationStats CanActuatedEgo::stats() const noexcept {
  CanActuationStats s = stats_;
  s.sender = sender_.stats();
  s.gate_interventions = sender_.gate().total_interventions();
  for (std::size_t k = 0; k < s.by_reason.size(); ++k)
    s.by_reason[k] = sender_.gate().count(static_cast<drivers::can::Intervention>(k));
  return s;
}

}  // namespace s2d::sim
