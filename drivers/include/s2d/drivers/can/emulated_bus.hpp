#pragma once
// An in-process CAN bus for SIL: two endpoints joined by two fixed-capacity queues, one per
// direction. The runtime side sends commands that the vehicle side receives, and the other
// way round. Each queue is a platform::SpscRing, so one thread may send and another
// receive on each direction without locks. Frames are stamped with the bus clock at send.
//
// Overflow policy: a send into a full queue is refused with kCapacityExceeded and counted
// (reject newest, as the ring): the sender learns of it at once, as it would from a full
// SocketCAN TX queue (ENOBUFS), instead of an old command being silently replaced.

#include <atomic>
#include <cstddef>
#include <cstdint>

#include "s2d/platform/clock.hpp"
#include "s2d/platform/spsc_ring.hpp"
#include "s2d/platform/status.hpp"
#include "s2d/runtime/ports/actuator_bus.hpp"

namespace s2d::drivers::can {

class EmulatedBus {
 public:
  static constexpr std::size_t kQueueCapacity = 64;
  using Queue = platform::SpscRing<runtime::TimedCanFrame, kQueueCapacity>;

  class Endpoint final : public runtime::ActuatorBus {
   public:
    [[nodiscard]] platform::Status send(const runtime::CanFrame& frame) noexcept override;
    [[nodiscard]] platform::Status receive(runtime::TimedCanFrame& out) noexcept override;

    [[nodiscard]] std::uint64_t sent() const noexcept { return sent_.load(std::memory_order_relaxed); }
    [[nodiscard]] std::uint64_t received() const noexcept { return received_.load(std::memory_order_relaxed); }
    // Sends refused because the queue toward the other side was full.
    [[nodiscard]] std::uint64_t overflows() const noexcept { return overflows_.load(std::memory_order_relaxed); }
    [[nodiscard]] std::uint64_t malformed() const noexcept { return malformed_.load(std::memory_order_relaxed); }

   private:
    friend class EmulatedBus;
    Endpoint(const platform::Clock& clock, Queue& tx, Queue& rx) noexcept : clock_(clock), tx_(tx), rx_(rx) {}
    const platform::Clock& clock_;
    Queue& tx_;
    Queue& rx_;
    // relaxed: statistics only.
    std::atomic<std::uint64_t> sent_{0};
    std::atomic<std::uint64_t> received_{0};
    std::atomic<std::uint64_t> overflows_{0};
    std::atomic<std::uint64_t> malformed_{0};
  };

  explicit EmulatedBus(const platform::Clock& clock) noexcept;
  EmulatedBus(const EmulatedBus&) = delete;
  EmulatedBus& operator=(const EmulatedBus&) = delete;

  // The ECU's end (the runtime's ActuatorBus) and the vehicle's end.
  [[nodiscard]] Endpoint& runtime_side() noexcept { return runtime_side_; }
  [[nodiscard]] Endpoint& vehicle_side() noexcept { return vehicle_side_; }

 private:
  Queue to_vehicle_;
  Queue to_runtime_;
  Endpoint runtime_side_;
  Endpoint vehicle_side_;
};

}  // namespace s2d::drivers::can
