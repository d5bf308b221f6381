#include "can_drive.hpp"

#include <time.h>

#include <thread>
#include <variant>

#include "s2d/platform/periodic_timer.hpp"
#include "s2d/platform/realtime.hpp"

namespace s2d::tools {

namespace can = drivers::can;
using platform::Expected;
using platform::LogLevel;
using platform::TimePoint;
using platform::unexpected;

namespace {

int exit_code_for(platform::Errc code) {
  return code == platform::Errc::kInvalidArgument || code == platform::Errc::kNotFound ? 2 : 1;
}

// candump -L stamps frames with the wall clock, the runtime logs on the monotonic one: one
// line with both lets a recording be laid beside the log.
void log_clocks(platform::Logger& logger) {
  timespec mono{};
  timespec wall{};
  ::clock_gettime(CLOCK_MONOTONIC, &mono);
  ::clock_gettime(CLOCK_REALTIME, &wall);
  logger.log(LogLevel::kInfo, "can", "clocks: monotonic %lld.%09ld s is wall clock %lld.%09ld s",
             static_cast<long long>(mono.tv_sec), mono.tv_nsec, static_cast<long long>(wall.tv_sec), wall.tv_nsec);
}

const char* plan_end_name(PlanEnd end) {
  return end == PlanEnd::kStale ? "the heartbeat goes on with the last plan, which ages"
                                : "the decision cycle falls silent";
}

}  // namespace

CanDrive::CanDrive(const runtime::RuntimeConfig& config, CanDriveOptions options, platform::Logger& logger)
    : config_(config), options_(std::move(options)), logger_(logger), controller_(config.control) {}

Expected<std::unique_ptr<CanDrive>, CanDrive::CreateError> CanDrive::create(const runtime::RuntimeConfig& config,
                                                                            CanDriveOptions options,
                                                                            platform::Logger& logger) {
  std::unique_ptr<CanDrive> drive(new CanDrive(config, std::move(options), logger));
  auto bus = can::SocketCanBus::open(drive->options_.interface, drive->clock_);
  if (!bus) return unexpected(CreateError{exit_code_for(bus.error().code), bus.error().message});
  drive->bus_ = std::move(bus).value();
  can::SenderConfig sender;
  sender.rate_hz = config.control.command_rate_hz;
  drive->sender_ = std::make_unique<can::CommandSender>(drive->commands_, *drive->bus_, sender);
  (void)platform::apply_realtime(config.realtime, logger);
  log_clocks(logger);
  logger.log(LogLevel::kInfo, "can", "%s open; %zu plan cycles, then %llu more (%s); commands at %.0f Hz",
             drive->options_.interface.c_str(), drive->options_.script.size(),
             static_cast<unsigned long long>(drive->options_.after_plan_cycles), plan_end_name(drive->options_.plan_end),
             config.control.command_rate_hz);
  return drive;
}

bool CanDrive::publish(std::uint64_t cycle, TimePoint now) noexcept {
  if (cycle >= options_.script.size()) {
    if (options_.plan_end == PlanEnd::kSilent) return false;
    ++last_.sequence;  // plan_stamp stays that of the last plan
    last_.cycle = cycle;
    commands_.write(last_);
    return false;
  }
  const PlanStep& step = options_.script[cycle];
  const auto out = controller_.step(step.plan, step.speed_m_s);
  last_.sequence += 1;
  last_.cycle = cycle;
  last_.plan_stamp = now;
  last_.plan_valid = out.has_value();
  last_.health_flags = out ? 0 : runtime::health::kPlanInvalid;
  if (out) {
    last_.steer = out->steer;
    last_.throttle = out->throttle;
    last_.brake = out->brake;
  } else {
    ++controller_refusals_;
  }
  commands_.write(last_);
  return true;
}

DriveReport CanDrive::run(const std::atomic<bool>& stop) {
  std::atomic<bool> done{false};
  std::thread sender([this, &done] { sender_loop(done); });
  platform::PeriodicTimer timer(clock_, config_.cycle.period, clock_.now(), config_.cycle.late_threshold);
  const std::uint64_t total = options_.script.size() + options_.after_plan_cycles;
  DriveReport report;
  while (!stop.load(std::memory_order_relaxed)) {
    const platform::Release release = timer.wait_next();
    if (release.index >= total) break;
    last_.deadline_misses = timer.stats().skipped_releases;
    report.plan_cycles += publish(release.index, clock_.now()) ? 1U : 0U;
    ++report.decision_cycles;
    if (release.index + 1 == options_.script.size()) {
      logger_.log(LogLevel::kInfo, "plan", "plan script ended after cycle %llu: %s",
                  static_cast<unsigned long long>(release.index), plan_end_name(options_.plan_end));
    }
  }
  // release: the sender's last reads of the mailbox happen before it sees done.
  done.store(true, std::memory_order_release);
  sender.join();
  report.controller_refusals = controller_refusals_;
  report.skipped_releases = timer.stats().skipped_releases;
  report.sender = sender_->stats();
  report.rx = rx_;
  return report;
}

void CanDrive::sender_loop(const std::atomic<bool>& done) {
  const bool attached = logger_.attach_current_thread().is_ok();
  can::GateState shown = sender_->gate().state();
  (void)sender_->poll(clock_.now());  // the first tick starts the sender's time grid
  while (!done.load(std::memory_order_acquire)) {
    clock_.sleep_until(sender_->next_due());
    (void)sender_->poll(clock_.now());
    take_received();
    if (sender_->gate().state() != shown) {
      shown = sender_->gate().state();
      logger_.log(LogLevel::kInfo, "gate", "%s after %llu ticks (%llu interventions so far)", can::gate_state_name(shown),
                  static_cast<unsigned long long>(sender_->stats().ticks),
                  static_cast<unsigned long long>(sender_->gate().total_interventions()));
    }
  }
  if (attached) logger_.detach_current_thread();
}

void CanDrive::take_received() noexcept {
  runtime::TimedCanFrame rx;
  // Bounded: a flooded bus must not starve the next tick.
  for (int i = 0; i < 64 && bus_->receive(rx).is_ok(); ++i) report_frame(rx);
}

void CanDrive::report_frame(const runtime::TimedCanFrame& rx) noexcept {
  const auto decoded = can::decode(rx.frame);
  if (!decoded) {
    const bool ours = !rx.frame.extended && can::find_message(rx.frame.id) != nullptr;
    ++(ours ? rx_.undecodable : rx_.other);
    if (ours) logger_.log(LogLevel::kWarn, "rx", "0x%03X refused: %s", rx.frame.id, decoded.error().what());
    return;
  }
  if (const auto* status = std::get_if<can::RuntimeStatusMsg>(&*decoded)) {
    ++rx_.status_frames;
    logger_.log(LogLevel::kInfo, "rx",
                "S2D_RuntimeStatus received: counter=%u mode=%s flags=0x%02X cycle=%u deadline_misses=%u at %.3f ms",
                status->counter, can::runtime_mode_name(status->mode), status->flags, status->cycle_counter,
                status->deadline_misses, platform::to_ms(rx.stamp));
    return;
  }
  ++rx_.command_frames;
  logger_.log(LogLevel::kWarn, "rx", "command frame 0x%03X from another node: two senders on one bus", rx.frame.id);
}

void CanDrive::print_report(std::FILE* out, const DriveReport& r) const {
  const can::SocketCanStats b = bus_->stats();
  const auto u = [](std::uint64_t v) { return static_cast<unsigned long long>(v); };
  std::fprintf(out, "can drive: %s, bus %s; %llu decision cycles (%llu with a plan, %llu refused), %llu skipped\n",
               bus_->interface().c_str(), can::bus_state_name(bus_->state()), u(r.decision_cycles), u(r.plan_cycles),
               u(r.controller_refusals), u(r.skipped_releases));
  std::fprintf(out,
               "can tx: %llu frames sent, %llu queue full, %llu unavailable, %llu rejected, %llu i/o errors; "
               "%llu ticks, %llu missed, %llu blocked by the gate, %llu encode failures, %llu commands taken\n",
               u(b.sent), u(b.tx_queue_full), u(b.tx_unavailable), u(b.tx_rejected), u(b.tx_io_errors),
               u(r.sender.ticks), u(r.sender.missed_ticks), u(r.sender.blocked_frames), u(r.sender.encode_failures),
               u(r.sender.commands_received));
  std::fprintf(out,
               "can rx: %llu frames: %llu S2D_RuntimeStatus, %llu commands, %llu undecodable, %llu other; "
               "%llu dropped, %llu ignored, %llu i/o errors; %llu error frames (%llu bus-off, %llu controller, "
               "%llu tx timeouts, %llu no-ack, %llu protocol, %llu restarts)\n",
               u(b.received), u(r.rx.status_frames), u(r.rx.command_frames), u(r.rx.undecodable), u(r.rx.other),
               u(b.rx_dropped), u(b.rx_ignored), u(b.rx_io_errors), u(b.error_frames), u(b.bus_off),
               u(b.controller_errors), u(b.tx_timeouts), u(b.no_ack), u(b.protocol_errors), u(b.restarts));
  const can::SafetyGate& gate = sender_->gate();
  std::fprintf(out, "gate: %s, %llu engagement(s), interventions:", can::gate_state_name(gate.state()),
               u(gate.engagements()));
  for (std::size_t i = 0; i < static_cast<std::size_t>(can::Intervention::kCount); ++i) {
    const auto reason = static_cast<can::Intervention>(i);
    if (gate.count(reason) != 0) std::fprintf(out, " %s=%llu", can::intervention_name(reason), u(gate.count(reason)));
  }
  std::fprintf(out, "\n");
}

}  // namespace s2d::tools
