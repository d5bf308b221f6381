#pragma once
// The ego driven the way the runtime drives a real vehicle, for the SIL closed loop of the
// actuation issue:
//
//   expert's 10 waypoints --(10 Hz)--> WaypointController (PID) --> ActuationCommand in a
//   Mailbox --> CommandSender (safety gate, codec, 50 Hz) --> EmulatedBus --> the vehicle's
//   side: decode (CRC), check each message's counter, apply the newest accepted steering and
//   longitudinal commands --> VehicleControl of the vehicle dynamics.
//
// The world steps at 0.05 s, the sender at 0.02 s: step() polls the sender on its own grid
// through the step and applies the newest accepted frames, so the vehicle samples the bus at
// the world's rate (as a vehicle ECU with a 20 Hz control loop would). Time is a SimClock
// moved to the world's time; the gate's plan age is measured against it.
//
// Everything is built once (create); decide() and step() do not allocate.

#include <array>
#include <cstdint>
#include <memory>

#include "s2d/drivers/can/codec.hpp"
#include "s2d/drivers/can/command_sender.hpp"
#include "s2d/drivers/can/emulated_bus.hpp"
#include "s2d/platform/clock.hpp"
#include "s2d/platform/mailbox.hpp"
#include "s2d/platform/status.hpp"
#include "s2d/runtime/control/waypoint_controller.hpp"
#include "s2d/sim_harness/expert.hpp"
#include "s2d/sim_harness/vehicle_dynamics.hpp"

namespace s2d::sim {

struct CanActuationStats {
  std::uint64_t decisions = 0;
  std::uint64_t plans_refused = 0;      // the controller refused the plan (sent as "no plan")
  std::uint64_t frames_applied = 0;     // command frames the vehicle accepted
  std::uint64_t frames_rejected = 0;    // failed decoding (CRC, range) or the counter check
  std::uint64_t status_frames = 0;
  drivers::can::SenderStats sender;
  std::uint64_t gate_interventions = 0;
  std::array<std::uint64_t, static_cast<std::size_t>(drivers::can::Intervention::kCount)> by_reason{};
};

class CanActuatedEgo {
 public:
  [[nodiscard]] static platform::Expected<std::unique_ptr<CanActuatedEgo>, platform::InitError> create(
      const runtime::ControlConfig& control);

  // The 10 Hz decision: the plan's waypoints through the PID, published for the sender.
  // `speed_m_s` is the ego's measured speed, `time_s` the world's time of the plan's data.
  void decide(const ExpertOutput& plan, double speed_m_s, double time_s) noexcept;

  // Runs the bus from the last call up to `time_s` (the start of the next world step) and
  // returns the control the vehicle applies during that step. Times never go backwards.
  [[nodiscard]] VehicleControl step(double time_s) noexcept;

  [[nodiscard]] CanActuationStats stats() const noexcept;

 private:
  explicit CanActuatedEgo(const runtime::ControlConfig& control) noexcept;
  void run_until(platform::TimePoint until) noexcept;
  void receive_frames() noexcept;

  runtime::WaypointController controller_;
  platform::SimClock clock_;
  platform::Mailbox<runtime::ActuationCommand> commands_;
  drivers::can::EmulatedBus bus_;
  drivers::can::CommandSender sender_;
  drivers::can::CounterMonitor steering_counter_{2};
  drivers::can::CounterMonitor longitudinal_counter_{2};
  std::uint64_t sequence_ = 0;
  VehicleControl applied_{0.0, 0.0, 1.0};  // brake held until the first accepted command
  CanActuationStats stats_;
};

}  // namespace s2d::sim
