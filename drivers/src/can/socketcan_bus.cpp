#include "s2d/drivers/can/socketcan_bus.hpp"

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace s2d::drivers::can {

using platform::Errc;
using platform::Status;

namespace {

// What the socket subscribes to: everything that tells the sender its frames may not be
// leaving. Transceiver status is left out (few drivers report it, and never alone).
constexpr can_err_mask_t kErrorMask = CAN_ERR_TX_TIMEOUT | CAN_ERR_LOSTARB | CAN_ERR_CRTL | CAN_ERR_PROT |
                                      CAN_ERR_ACK | CAN_ERR_BUSOFF | CAN_ERR_BUSERROR | CAN_ERR_RESTARTED;

constexpr std::uint8_t kPassiveBits = CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE;
constexpr std::uint8_t kWarningBits = CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING;

BusState controller_state(std::uint8_t crtl, BusState current) noexcept {
  if ((crtl & kPassiveBits) != 0) return BusState::kErrorPassive;
  if ((crtl & kWarningBits) != 0) return BusState::kErrorWarning;
  if ((crtl & CAN_ERR_CRTL_ACTIVE) != 0) return BusState::kErrorActive;
  return current;
}

can_frame to_wire(const runtime::CanFrame& frame) noexcept {
  can_frame wire{};
  wire.can_id = frame.extended ? (frame.id | CAN_EFF_FLAG) : frame.id;
  wire.len = frame.len;
  std::memcpy(wire.data, frame.data.data(), frame.len);
  return wire;
}

runtime::CanFrame from_wire(const can_frame& wire) noexcept {
  runtime::CanFrame frame;
  frame.extended = (wire.can_id & CAN_EFF_FLAG) != 0;
  frame.id = wire.can_id & (frame.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
  frame.len = wire.len;
  std::memcpy(frame.data.data(), wire.data, wire.len);
  return frame;
}

using OpenError = SocketCanBus::OpenError;
using OpenResult = platform::Expected<int, OpenError>;

OpenError open_error(Errc code, std::string message) {
  return OpenError{code, std::move(message)};
}

std::string with_errno(const std::string& what, int error) { return what + ": " + std::strerror(error); }

OpenResult raw_socket() {
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd >= 0) return fd;
  const int error = errno;
  if (error == EAFNOSUPPORT || error == EPROTONOSUPPORT) {
    return platform::unexpected(open_error(
        Errc::kUnavailable, "this kernel has no SocketCAN (AF_CAN raw sockets unsupported; modules can, can-raw)"));
  }
  return platform::unexpected(open_error(Errc::kIoError, with_errno("socket(PF_CAN, SOCK_RAW, CAN_RAW)", error)));
}

platform::Expected<void, OpenError> configure(int fd) {
  const can_err_mask_t mask = kErrorMask;
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &mask, sizeof mask) != 0) {
    return platform::unexpected(open_error(Errc::kIoError, with_errno("setsockopt(CAN_RAW_ERR_FILTER)", errno)));
  }
  const int on = 1;
  if (::setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) != 0) {
    return platform::unexpected(open_error(Errc::kIoError, with_errno("setsockopt(SO_RXQ_OVFL)", errno)));
  }
  return {};
}

platform::Expected<void, OpenError> bind_to(int fd, const std::string& interface) {
  const unsigned index = ::if_nametoindex(interface.c_str());
  if (index == 0) {
    return platform::unexpected(open_error(Errc::kNotFound, "no network interface named " + interface));
  }
  sockaddr_can address{};
  address.can_family = AF_CAN;
  address.can_ifindex = static_cast<int>(index);
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0) {
    return platform::unexpected(open_error(Errc::kIoError, with_errno("bind to " + interface, errno)));
  }
  return {};
}

}  // namespace

const char* bus_state_name(BusState state) noexcept {
  switch (state) {
    case BusState::kErrorActive: return "error-active";
    case BusState::kErrorWarning: return "error-warning";
    case BusState::kErrorPassive: return "error-passive";
    case BusState::kBusOff: return "bus-off";
  }
  return "unknown";
}

ErrorFrameEffect interpret_error_frame(const can_frame& frame, BusState current) noexcept {
  const canid_t cls = frame.can_id & CAN_ERR_MASK;
  ErrorFrameEffect e;
  e.tx_timeout = (cls & CAN_ERR_TX_TIMEOUT) != 0;
  e.lost_arbitration = (cls & CAN_ERR_LOSTARB) != 0;
  e.controller = (cls & CAN_ERR_CRTL) != 0;
  e.protocol = (cls & CAN_ERR_PROT) != 0;
  e.no_ack = (cls & CAN_ERR_ACK) != 0;
  e.bus_error = (cls & CAN_ERR_BUSERROR) != 0;
  e.bus_off = (cls & CAN_ERR_BUSOFF) != 0;
  e.restarted = (cls & CAN_ERR_RESTARTED) != 0;
  const std::uint8_t crtl = e.controller && frame.len > 1 ? frame.data[1] : 0;
  if (e.bus_off) {
    e.state = BusState::kBusOff;
  } else if (e.restarted) {
    e.state = BusState::kErrorActive;
  } else {
    e.state = controller_state(crtl, current);
  }
  return e;
}

Status send_errno_status(int error) noexcept {
  switch (error) {
    case ENOBUFS:
    case EAGAIN:
      return Status(Errc::kCapacityExceeded, "CAN transmit queue full");
    case ENETDOWN:
    case ENETUNREACH:
    case ENXIO:
    case ENODEV:
      return Status(Errc::kUnavailable, "CAN interface down or gone");
    case EINVAL:
    case EMSGSIZE:
      return Status(Errc::kInvalidArgument, "CAN frame refused by the kernel");
    default:
      return Status(Errc::kIoError, "CAN write failed");
  }
}

platform::Expected<std::unique_ptr<SocketCanBus>, SocketCanBus::OpenError> SocketCanBus::open(
    std::string_view interface, const platform::Clock& clock) {
  const std::string name(interface);
  if (name.empty() || name.size() >= IFNAMSIZ) {
    return platform::unexpected(open_error(Errc::kInvalidArgument, "CAN interface name '" + name +
                                                                       "' must have 1 to " +
                                                                       std::to_string(IFNAMSIZ - 1) + " characters"));
  }
  auto fd = raw_socket();
  if (!fd) return platform::unexpected(fd.error());
  std::unique_ptr<SocketCanBus> bus(new SocketCanBus(*fd, name, clock));
  if (auto configured = configure(*fd); !configured) return platform::unexpected(configured.error());
  if (auto bound = bind_to(*fd, name); !bound) return platform::unexpected(bound.error());
  return bus;
}

std::unique_ptr<SocketCanBus> SocketCanBus::adopt(int fd, std::string_view interface,
                                                  const platform::Clock& clock) noexcept {
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags >= 0) (void)::fcntl(fd, F_SETFL, flags | O_NONBLOCK);
  return std::unique_ptr<SocketCanBus>(new SocketCanBus(fd, interface, clock));
}

SocketCanBus::SocketCanBus(int fd, std::string_view interface, const platform::Clock& clock) noexcept
    : fd_(fd), interface_(interface), clock_(clock) {}

SocketCanBus::~SocketCanBus() {
  if (fd_ >= 0) ::close(fd_);
}

Status SocketCanBus::send(const runtime::CanFrame& frame) noexcept {
  if (!runtime::well_formed(frame)) {
    bump(counters_.tx_rejected);
    return Status(Errc::kInvalidArgument, "frame is not well formed");
  }
  // Frames queued behind a bus-off controller would leave stale after the restart.
  if (state() == BusState::kBusOff) {
    bump(counters_.tx_unavailable);
    return Status(Errc::kUnavailable, "CAN controller is bus-off");
  }
  const can_frame wire = to_wire(frame);
  // send(), not write(): MSG_NOSIGNAL keeps an adopted stream-like descriptor from raising
  // SIGPIPE in the sender thread.
  const ssize_t written = ::send(fd_, &wire, sizeof wire, MSG_DONTWAIT | MSG_NOSIGNAL);
  if (written == static_cast<ssize_t>(sizeof wire)) {
    bump(counters_.sent);
    return Status::ok();
  }
  if (written >= 0) {
    bump(counters_.tx_io_errors);
    return Status(Errc::kIoError, "short write of a CAN frame");
  }
  const Status status = send_errno_status(errno);
  switch (status.code()) {
    case Errc::kCapacityExceeded: bump(counters_.tx_queue_full); break;
    case Errc::kUnavailable: bump(counters_.tx_unavailable); break;
    case Errc::kInvalidArgument: bump(counters_.tx_rejected); break;
    default: bump(counters_.tx_io_errors); break;
  }
  return status;
}

void SocketCanBus::apply(const ErrorFrameEffect& e) noexcept {
  bump(counters_.error_frames);
  if (e.tx_timeout) bump(counters_.tx_timeouts);
  if (e.lost_arbitration) bump(counters_.lost_arbitration);
  if (e.controller) bump(counters_.controller_errors);
  if (e.protocol) bump(counters_.protocol_errors);
  if (e.no_ack) bump(counters_.no_ack);
  if (e.bus_error) bump(counters_.bus_errors);
  if (e.bus_off) bump(counters_.bus_off);
  if (e.restarted) bump(counters_.restarts);
  state_.store(e.state, std::memory_order_relaxed);
}

void SocketCanBus::note_rx_drops(std::uint32_t kernel_drop_count) noexcept {
  // The kernel's count is cumulative per socket and wraps at 2^32.
  const std::uint32_t since = kernel_drop_count - (has_drop_count_ ? last_drop_count_ : 0U);
  if (since != 0) bump(counters_.rx_dropped, since);
  last_drop_count_ = kernel_drop_count;
  has_drop_count_ = true;
}

Status SocketCanBus::receive(runtime::TimedCanFrame& out) noexcept {
  for (int skipped = 0; skipped <= kMaxSkippedPerReceive; ++skipped) {
    can_frame wire{};
    iovec iov{&wire, sizeof wire};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(std::uint32_t))];
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    const ssize_t got = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (got < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return Status(Errc::kUnavailable, "no frame waiting");
      bump(counters_.rx_io_errors);
      return Status(Errc::kIoError, "CAN receive failed");
    }
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL) {
        std::uint32_t drops = 0;
        std::memcpy(&drops, CMSG_DATA(c), sizeof drops);
        note_rx_drops(drops);
      }
    }
    const bool truncated = (msg.msg_flags & MSG_TRUNC) != 0;  // a larger record, e.g. CAN FD
    if (truncated || got != static_cast<ssize_t>(sizeof wire) || wire.len > CAN_MAX_DLEN ||
        (wire.can_id & CAN_RTR_FLAG) != 0) {
      bump(counters_.rx_ignored);
      continue;
    }
    if ((wire.can_id & CAN_ERR_FLAG) != 0) {
      apply(interpret_error_frame(wire, state()));
      continue;
    }
    // A controller that receives is on the bus again, even if its restart went unreported.
    if (state() == BusState::kBusOff) state_.store(BusState::kErrorActive, std::memory_order_relaxed);
    out.frame = from_wire(wire);
    out.stamp = clock_.now();
    bump(counters_.received);
    return Status::ok();
  }
  return Status(Errc::kUnavailable, "only error or ignored frames waiting (the rest on the next call)");
}

SocketCanStats SocketCanBus::stats() const noexcept {
  const auto r = [](const std::atomic<std::uint64_t>& c) { return c.load(std::memory_order_relaxed); };
  SocketCanStats s;
  s.sent = r(counters_.sent);
  s.tx_queue_full = r(counters_.tx_queue_full);
  s.tx_unavailable = r(counters_.tx_unavailable);
  s.tx_rejected = r(counters_.tx_rejected);
  s.tx_io_errors = r(counters_.tx_io_errors);
  s.received = r(counters_.received);
  s.rx_dropped = r(counters_.rx_dropped);
  s.rx_ignored = r(counters_.rx_ignored);
  s.rx_io_errors = r(counters_.rx_io_errors);
  s.error_frames = r(counters_.error_frames);
  s.tx_timeouts = r(counters_.tx_timeouts);
  s.lost_arbitration = r(counters_.lost_arbitration);
  s.controller_errors = r(counters_.controller_errors);
  s.protocol_errors = r(counters_.protocol_errors);
  s.no_ack = r(counters_.no_ack);
  s.bus_errors = r(counters_.bus_errors);
  s.bus_off = r(counters_.bus_off);
  s.restarts = r(counters_.restarts);
  return s;
}

}  // namespace s2d::drivers::can
