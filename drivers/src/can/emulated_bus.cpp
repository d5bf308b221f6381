#include "s2d/drivers/can/emulated_bus.hpp"

namespace s2d::drivers::can {

using platform::Errc;
using platform::Status;

EmulatedBus::EmulatedBus(const platform::Clock& clock) noexcept
    : runtime_side_(clock, to_vehicle_, to_runtime_), vehicle_side_(clock, to_runtime_, to_vehicle_) {}

Status EmulatedBus::Endpoint::send(const runtime::CanFrame& frame) noexcept {
  if (!runtime::well_formed(frame)) {
    malformed_.fetch_add(1, std::memory_order_relaxed);
    return Status(Errc::kInvalidArgument, "frame is not well formed");
  }
  const platform::TimePoint stamp = clock_.now();
  const bool queued = tx_.emplace_with([&](runtime::TimedCanFrame& slot) noexcept {
    slot.frame = frame;
    slot.stamp = stamp;
  });
  if (!queued) {
    overflows_.fetch_add(1, std::memory_order_relaxed);
    return Status(Errc::kCapacityExceeded, "emulated bus queue full");
  }
  sent_.fetch_add(1, std::memory_order_relaxed);
  return Status::ok();
}

Status EmulatedBus::Endpoint::receive(runtime::TimedCanFrame& out) noexcept {
  if (!rx_.try_pop(out)) return Status(Errc::kUnavailable, "no frame waiting");
  received_.fetch_add(1, std::memory_order_relaxed);
  return Status::ok();
}

}  // namespace s2d::drivers::can
