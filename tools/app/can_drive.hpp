#pragma once
// s2d-runtime's CAN mode: a scripted drive on a SocketCAN interface.
//
//   decision thread, every cycle.period (100 ms)         sender thread, control.command_rate_hz
//   plan script line k -> WaypointController.step   ==Mailbox==>  CommandSender.poll
//   -> ActuationCommand {sequence, stamp, values}                 (safety gate, codec, check_tx)
//                                                                  -> SocketCanBus.send
//                                                                  SocketCanBus.receive -> report
//
// When the script runs out the planner has stalled. How that shows is chosen by PlanEnd:
// kStale keeps the decision cycle's heartbeat going with the last plan and its old stamp (the
// gate must stop on the plan's age, not keep the frozen command); kSilent stops publishing
// (the gate stops on the lost heartbeat). Either way the drive goes on for after_plan_cycles
// decision periods so the controlled stop is on the wire, then ends.
//
// Frames received from the bus are decoded with the DBC and reported (log line per frame of
// ours, counts per kind); the runtime's own frames are not echoed back by SocketCAN, so a
// status frame received here came from another node.

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "app/plan_script.hpp"
#include "s2d/drivers/can/command_sender.hpp"
#include "s2d/drivers/can/socketcan_bus.hpp"
#include "s2d/platform/log.hpp"
#include "s2d/runtime/config.hpp"

namespace s2d::tools {

enum class PlanEnd { kStale, kSilent };

struct CanDriveOptions {
  std::string interface;
  std::vector<PlanStep> script;
  std::uint64_t after_plan_cycles = 20;
  PlanEnd plan_end = PlanEnd::kStale;
};

// What came in from the bus, by kind. Written by the sender thread only.
struct RxReport {
  std::uint64_t status_frames = 0;   // S2D_RuntimeStatus from another node
  std::uint64_t command_frames = 0;  // our command ids from another node (a second sender!)
  std::uint64_t undecodable = 0;     // our ids that failed the DBC checks (CRC, range, ...)
  std::uint64_t other = 0;           // ids outside the DBC
};

struct DriveReport {
  std::uint64_t decision_cycles = 0;
  std::uint64_t plan_cycles = 0;
  std::uint64_t controller_refusals = 0;
  std::uint64_t skipped_releases = 0;
  drivers::can::SenderStats sender;
  RxReport rx;
};

class CanDrive {
 public:
  struct CreateError {
    int exit_code = 1;  // 2: the user's input (name, missing interface); 1: the machine
    std::string message;
  };
  [[nodiscard]] static platform::Expected<std::unique_ptr<CanDrive>, CreateError> create(
      const runtime::RuntimeConfig& config, CanDriveOptions options, platform::Logger& logger);

  // Runs the drive on the calling thread (the decision thread) and the sender thread it
  // starts; returns when the script and the after-plan cycles are done or `stop` is set.
  DriveReport run(const std::atomic<bool>& stop);

  void print_report(std::FILE* out, const DriveReport& report) const;

 private:
  CanDrive(const runtime::RuntimeConfig& config, CanDriveOptions options, platform::Logger& logger);
  void sender_loop(const std::atomic<bool>& done);
  void take_received() noexcept;
  void report_frame(const runtime::TimedCanFrame& rx) noexcept;
  [[nodiscard]] bool publish(std::uint64_t cycle, platform::TimePoint now) noexcept;

  runtime::RuntimeConfig config_;
  CanDriveOptions options_;
  platform::Logger& logger_;
  platform::SteadyClock clock_;
  std::unique_ptr<drivers::can::SocketCanBus> bus_;
  platform::Mailbox<runtime::ActuationCommand> commands_;
  std::unique_ptr<drivers::can::CommandSender> sender_;
  runtime::WaypointController controller_;
  runtime::ActuationCommand last_{};
  std::uint64_t controller_refusals_ = 0;
  RxReport rx_;
};

}  // namespace s2d::tools
