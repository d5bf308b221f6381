#pragma once
// What the 10 Hz decision cycle hands to the command sender (a driver thread that puts
// frames on the bus at 50 Hz) through a platform::Mailbox: the newest command, the time of
// the data the plan was made from, and a heartbeat sequence. The sender never trusts it
// blindly: the safety gate checks every field and turns a stale plan, a missing heartbeat
// or a bad value into a controlled stop.

#include <cstdint>

#include "s2d/platform/clock.hpp"

namespace s2d::runtime {

// Health bits the decision cycle reports (bits 0..3 of the runtime status frame's flags;
// the sender and its safety gate own bits 4..7, see drivers/can/codec.hpp).
namespace health {
inline constexpr std::uint8_t kLidarInvalid = 1U << 0;    // the sense stage rejected this cycle's sweep
inline constexpr std::uint8_t kV2xDegraded = 1U << 1;     // ego-only perception this cycle
inline constexpr std::uint8_t kDeadlineMissed = 1U << 2;  // the previous cycle missed its deadline
inline constexpr std::uint8_t kPlanInvalid = 1U << 3;     // no usable plan this cycle
inline constexpr std::uint8_t kCycleMask = 0x0F;
}  // namespace health

struct ActuationCommand {
  // Decision-cycle heartbeat: +1 for every command the cycle publishes, with or without a
  // plan. A value that does not increase is a fault in the writer.
  std::uint64_t sequence = 0;
  // When the plan's input data was taken (the sweep's time stamp): the plan's age is
  // measured from here, not from when the cycle happened to finish.
  platform::TimePoint plan_stamp{};
  // False when this cycle produced no usable plan; the values below are then ignored.
  bool plan_valid = false;

  double steer = 0.0;     // [-1, 1], fraction of full lock, positive = LEFT (ISO 8855)
  double throttle = 0.0;  // [0, 1]
  double brake = 0.0;     // [0, 1]; the PID sends 0 or 1 (binary, as the paper)

  // For the runtime status frame.
  std::uint64_t cycle = 0;            // release index of the decision cycle
  std::uint64_t deadline_misses = 0;  // since start
  std::uint8_t health_flags = 0;      // health::k* bits
};

}  // namespace s2d::runtime
