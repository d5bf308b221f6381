#pragma once
// The ActuatorBus on a Linux SocketCAN interface (a real controller such as can0, or vcan0):
// one raw CAN socket (PF_CAN, SOCK_RAW, CAN_RAW), non-blocking, classic frames only.
//
// Send: one write() with MSG_DONTWAIT semantics (the socket is O_NONBLOCK). A full transmit
// path (ENOBUFS from the device queue, EAGAIN from the socket buffer) is refused with
// kCapacityExceeded; an interface that is down or gone with kUnavailable; each case counted.
// The frame is never retried here: the sender's next tick carries a newer command.
//
// Receive: drains error frames on the way to the next data frame. The socket subscribes to
// TX timeout, controller (warning / error-passive / overflow), protocol, no-ACK, bus-off,
// bus error and restarted, and keeps the controller's state from them (BusState); error
// frames are counted per class, never handed to the caller. Remote frames and anything that
// is not a classic CAN frame are counted and skipped. Frames dropped by the kernel because
// the socket's receive queue was full are counted through SO_RXQ_OVFL. Frames are stamped
// with the injected clock when taken (the kernel's stamps are on CLOCK_REALTIME, not on the
// process Timeline).
//
// Our own transmitted frames are not received back on the same socket (CAN_RAW_RECV_OWN_MSGS
// stays off), so every received frame came from another node or process.
//
// One thread sends and receives (the sender's); the counters may be read from another
// thread (relaxed atomics, statistics only). No allocation, no exceptions after open().

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "s2d/platform/clock.hpp"
#include "s2d/platform/status.hpp"
#include "s2d/runtime/ports/actuator_bus.hpp"

struct can_frame;

namespace s2d::drivers::can {

// The controller's state as its error frames report it (ISO 11898-1 fault confinement).
enum class BusState : std::uint8_t {
  kErrorActive = 0,  // normal
  kErrorWarning,     // an error counter reached 96
  kErrorPassive,     // an error counter reached 128: may no longer signal errors actively
  kBusOff,           // TEC above 255: the controller has left the bus until restarted
};

[[nodiscard]] const char* bus_state_name(BusState state) noexcept;

struct SocketCanStats {
  std::uint64_t sent = 0;
  std::uint64_t tx_queue_full = 0;    // ENOBUFS / EAGAIN: not queued
  std::uint64_t tx_unavailable = 0;   // ENETDOWN / ENXIO / ENODEV: interface down or gone
  std::uint64_t tx_rejected = 0;      // not well formed, or EINVAL / EMSGSIZE from the kernel
  std::uint64_t tx_io_errors = 0;     // any other errno, or a short write
  std::uint64_t received = 0;         // data frames handed to the caller
  std::uint64_t rx_dropped = 0;       // dropped by the kernel, receive queue full (SO_RXQ_OVFL)
  std::uint64_t rx_ignored = 0;       // remote frames, wrong or truncated size (not classic CAN)
  std::uint64_t rx_io_errors = 0;     // recvmsg failures other than "nothing waiting"
  std::uint64_t error_frames = 0;     // every error frame
  std::uint64_t tx_timeouts = 0;      // CAN_ERR_TX_TIMEOUT
  std::uint64_t lost_arbitration = 0; // CAN_ERR_LOSTARB
  std::uint64_t controller_errors = 0;// CAN_ERR_CRTL (warning, passive, overflow)
  std::uint64_t protocol_errors = 0;  // CAN_ERR_PROT
  std::uint64_t no_ack = 0;           // CAN_ERR_ACK: nobody acknowledged our frame
  std::uint64_t bus_errors = 0;       // CAN_ERR_BUSERROR
  std::uint64_t bus_off = 0;          // CAN_ERR_BUSOFF
  std::uint64_t restarts = 0;         // CAN_ERR_RESTARTED
};

// What one error frame says: which counters it raises and the state it leaves. Pure, so the
// interpretation is testable without a CAN controller.
struct ErrorFrameEffect {
  bool tx_timeout = false;
  bool lost_arbitration = false;
  bool controller = false;
  bool protocol = false;
  bool no_ack = false;
  bool bus_error = false;
  bool bus_off = false;
  bool restarted = false;
  BusState state = BusState::kErrorActive;
};

[[nodiscard]] ErrorFrameEffect interpret_error_frame(const ::can_frame& frame, BusState current) noexcept;

// errno of a failed write() -> the port's Status. Pure, for the same reason.
[[nodiscard]] platform::Status send_errno_status(int error) noexcept;

class SocketCanBus final : public runtime::ActuatorBus {
 public:
  // Error and ignored frames taken per call of receive() at most, so that an error storm
  // cannot hold the sender's thread; the rest wait for the next call.
  static constexpr int kMaxSkippedPerReceive = 32;

  // Opens the interface: socket, error-frame subscription, SO_RXQ_OVFL, bind. Refuses an
  // empty or too long name; distinguishes a kernel without AF_CAN (kUnavailable) from an
  // interface that does not exist (kNotFound) so callers can say which.
  struct OpenError {
    platform::Errc code = platform::Errc::kInternal;
    std::string message;
  };
  [[nodiscard]] static platform::Expected<std::unique_ptr<SocketCanBus>, OpenError> open(std::string_view interface,
                                                                                          const platform::Clock& clock);

  // Takes ownership of an already bound descriptor that carries struct can_frame records
  // (a socket a supervisor opened for us, or in tests a datagram socketpair). It is made
  // non-blocking.
  [[nodiscard]] static std::unique_ptr<SocketCanBus> adopt(int fd, std::string_view interface,
                                                           const platform::Clock& clock) noexcept;

  ~SocketCanBus() override;

  [[nodiscard]] platform::Status send(const runtime::CanFrame& frame) noexcept override;
  [[nodiscard]] platform::Status receive(runtime::TimedCanFrame& out) noexcept override;

  [[nodiscard]] BusState state() const noexcept { return state_.load(std::memory_order_relaxed); }
  [[nodiscard]] SocketCanStats stats() const noexcept;
  [[nodiscard]] const std::string& interface() const noexcept { return interface_; }
  [[nodiscard]] int descriptor() const noexcept { return fd_; }

 private:
  SocketCanBus(int fd, std::string_view interface, const platform::Clock& clock) noexcept;
  void apply(const ErrorFrameEffect& effect) noexcept;
  void note_rx_drops(std::uint32_t kernel_drop_count) noexcept;
  static void bump(std::atomic<std::uint64_t>& counter, std::uint64_t by = 1) noexcept {
    counter.fetch_add(by, std::memory_order_relaxed);
  }

  int fd_ = -1;
  std::string interface_;
  const platform::Clock& clock_;
  std::atomic<BusState> state_{BusState::kErrorActive};
  bool has_drop_count_ = false;
  std::uint32_t last_drop_count_ = 0;
  // relaxed: statistics, read by a reporting thread.
  struct Counters {
    std::atomic<std::uint64_t> sent{0}, tx_queue_full{0}, tx_unavailable{0}, tx_rejected{0}, tx_io_errors{0};
    std::atomic<std::uint64_t> received{0}, rx_dropped{0}, rx_ignored{0}, rx_io_errors{0};
    std::atomic<std::uint64_t> error_frames{0}, tx_timeouts{0}, lost_arbitration{0}, controller_errors{0};
    std::atomic<std::uint64_t> protocol_errors{0}, no_ack{0}, bus_errors{0}, bus_off{0}, restarts{0};
  } counters_;
};

}  // namespace s2d::drivers::can
