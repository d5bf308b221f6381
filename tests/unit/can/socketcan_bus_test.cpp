// The SocketCAN driver's own logic on any Linux kernel: the bus adopts one end of a datagram
// socketpair, which carries struct can_frame records exactly as a CAN_RAW socket does, so
// sending, a full transmit path, a vanished peer, error frames, remote and short frames and
// the counters are exercised here without AF_CAN. What only a real CAN socket can show
// (bind, the error filter, kernel drops) is in vcan_test.cpp.

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>

#include <gtest/gtest.h>

#include "s2d/drivers/can/codec.hpp"
#include "s2d/drivers/can/command_sender.hpp"
#include "s2d/drivers/can/socketcan_bus.hpp"
#include "s2d/platform/alloc_counter.hpp"

namespace s2d::drivers::can {
namespace {

using platform::Errc;
using platform::SimClock;
using platform::TimePoint;
using std::chrono::milliseconds;

class SocketPairBus : public ::testing::Test {
 protected:
  void SetUp() override {
    int fds[2];
    ASSERT_EQ(::socketpair(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0, fds), 0) << std::strerror(errno);
    peer_ = fds[1];
    ASSERT_EQ(::fcntl(peer_, F_SETFL, O_NONBLOCK), 0);
    bus_ = SocketCanBus::adopt(fds[0], "pair0", clock_);
  }
  void TearDown() override {
    if (peer_ >= 0) ::close(peer_);
  }

  void peer_writes(const can_frame& wire) const {
    ASSERT_EQ(::write(peer_, &wire, sizeof wire), static_cast<ssize_t>(sizeof wire));
  }
  void peer_writes_error(canid_t cls, std::uint8_t crtl = 0) const {
    can_frame wire{};
    wire.can_id = CAN_ERR_FLAG | cls;
    wire.len = CAN_ERR_DLC;
    wire.data[1] = crtl;
    peer_writes(wire);
  }
  // Reads what the bus sent; false when nothing is waiting.
  bool peer_reads(can_frame& wire) const { return ::read(peer_, &wire, sizeof wire) == sizeof wire; }
  void close_peer() {
    ::close(peer_);
    peer_ = -1;
  }

  SimClock clock_{TimePoint{milliseconds(40)}};
  std::unique_ptr<SocketCanBus> bus_;
  int peer_ = -1;
};

runtime::CanFrame frame(std::uint32_t id, std::uint8_t len, bool extended = false) {
  runtime::CanFrame f;
  f.id = id;
  f.len = len;
  f.extended = extended;
  for (std::uint8_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(0xA0 + i);
  return f;
}

TEST_F(SocketPairBus, SendsClassicFramesAsCanFrameRecords) {
  ASSERT_TRUE(bus_->send(frame(0x120, 8)).is_ok());
  ASSERT_TRUE(bus_->send(frame(0x1ABCDE, 3, true)).is_ok());
  can_frame wire{};
  ASSERT_TRUE(peer_reads(wire));
  EXPECT_EQ(wire.can_id, 0x120U);
  EXPECT_EQ(wire.len, 8);
  EXPECT_EQ(wire.data[0], 0xA0);
  EXPECT_EQ(wire.data[7], 0xA7);
  ASSERT_TRUE(peer_reads(wire));
  EXPECT_EQ(wire.can_id, 0x1ABCDEU | CAN_EFF_FLAG);
  EXPECT_EQ(wire.len, 3);
  EXPECT_EQ(wire.data[3], 0);  // beyond len: zero, as the port promises
  EXPECT_EQ(bus_->stats().sent, 2U);
}

TEST_F(SocketPairBus, RefusesMalformedFramesWithoutWriting) {
  EXPECT_EQ(bus_->send(frame(0x800, 8)).code(), Errc::kInvalidArgument);  // 12-bit id as 11-bit
  runtime::CanFrame long_frame = frame(0x120, 8);
  long_frame.len = 9;
  EXPECT_EQ(bus_->send(long_frame).code(), Errc::kInvalidArgument);
  can_frame wire{};
  EXPECT_FALSE(peer_reads(wire));
  EXPECT_EQ(bus_->stats().tx_rejected, 2U);
  EXPECT_EQ(bus_->stats().sent, 0U);
}

TEST_F(SocketPairBus, FullTransmitPathIsRefusedAndCountedThenRecovers) {
  int attempts = 0;
  platform::Status status;
  while ((status = bus_->send(frame(0x121, 8))).is_ok() && attempts < 100000) ++attempts;
  ASSERT_EQ(status.code(), Errc::kCapacityExceeded) << status.what();
  EXPECT_EQ(bus_->send(frame(0x121, 8)).code(), Errc::kCapacityExceeded);
  SocketCanStats s = bus_->stats();
  EXPECT_EQ(s.tx_queue_full, 2U);
  EXPECT_EQ(s.sent, static_cast<std::uint64_t>(attempts));
  can_frame wire{};
  std::uint64_t drained = 0;
  while (peer_reads(wire)) ++drained;
  EXPECT_EQ(drained, s.sent);  // every frame reported sent left; none reported full did
  EXPECT_TRUE(bus_->send(frame(0x121, 8)).is_ok());
}

TEST_F(SocketPairBus, VanishedPeerIsAnIoErrorNotACrash) {
  close_peer();
  const platform::Status status = bus_->send(frame(0x120, 8));
  EXPECT_FALSE(status.is_ok());
  const SocketCanStats s = bus_->stats();
  EXPECT_EQ(s.sent, 0U);
  EXPECT_EQ(s.tx_io_errors + s.tx_unavailable, 1U);
}

TEST_F(SocketPairBus, ReceivesDataFramesStampedWithTheInjectedClock) {
  runtime::TimedCanFrame rx;
  EXPECT_EQ(bus_->receive(rx).code(), Errc::kUnavailable);
  can_frame wire{};
  wire.can_id = 0x320;
  wire.len = 8;
  wire.data[0] = 0x5A;
  peer_writes(wire);
  wire.can_id = 0x18DAF110U | CAN_EFF_FLAG;
  wire.len = 2;
  peer_writes(wire);
  clock_.advance(milliseconds(3));
  ASSERT_TRUE(bus_->receive(rx).is_ok());
  EXPECT_EQ(rx.frame.id, 0x320U);
  EXPECT_FALSE(rx.frame.extended);
  EXPECT_EQ(rx.frame.len, 8);
  EXPECT_EQ(rx.frame.data[0], 0x5A);
  EXPECT_EQ(rx.stamp, TimePoint{milliseconds(43)});
  ASSERT_TRUE(bus_->receive(rx).is_ok());
  EXPECT_EQ(rx.frame.id, 0x18DAF110U);
  EXPECT_TRUE(rx.frame.extended);
  EXPECT_EQ(rx.frame.len, 2);
  EXPECT_EQ(bus_->receive(rx).code(), Errc::kUnavailable);
  EXPECT_EQ(bus_->stats().received, 2U);
}

TEST_F(SocketPairBus, RemoteAndWrongSizeFramesAreSkippedAndCounted) {
  can_frame remote{};
  remote.can_id = 0x120 | CAN_RTR_FLAG;
  peer_writes(remote);
  const std::array<std::uint8_t, 5> short_record{1, 2, 3, 4, 5};
  ASSERT_EQ(::write(peer_, short_record.data(), short_record.size()), 5);
  can_frame too_long{};
  too_long.can_id = 0x121;
  too_long.len = 9;
  peer_writes(too_long);
  std::array<std::uint8_t, CANFD_MTU> fd_record{};  // a CAN FD frame's size: cut to 16 bytes
  fd_record[4] = 8;
  ASSERT_EQ(::write(peer_, fd_record.data(), fd_record.size()), static_cast<ssize_t>(CANFD_MTU));
  can_frame ok{};
  ok.can_id = 0x121;
  ok.len = 1;
  peer_writes(ok);
  runtime::TimedCanFrame rx;
  ASSERT_TRUE(bus_->receive(rx).is_ok());
  EXPECT_EQ(rx.frame.id, 0x121U);
  EXPECT_EQ(bus_->stats().rx_ignored, 4U);
}

TEST_F(SocketPairBus, BusOffStopsSendingUntilTheControllerRestarts) {
  peer_writes_error(CAN_ERR_BUSOFF);
  runtime::TimedCanFrame rx;
  EXPECT_EQ(bus_->receive(rx).code(), Errc::kUnavailable);  // error frames are not handed out
  EXPECT_EQ(bus_->state(), BusState::kBusOff);
  EXPECT_EQ(bus_->send(frame(0x120, 8)).code(), Errc::kUnavailable);
  can_frame wire{};
  EXPECT_FALSE(peer_reads(wire));  // nothing queued behind the dead controller
  peer_writes_error(CAN_ERR_RESTARTED);
  EXPECT_EQ(bus_->receive(rx).code(), Errc::kUnavailable);
  EXPECT_EQ(bus_->state(), BusState::kErrorActive);
  EXPECT_TRUE(bus_->send(frame(0x120, 8)).is_ok());
  const SocketCanStats s = bus_->stats();
  EXPECT_EQ(s.bus_off, 1U);
  EXPECT_EQ(s.restarts, 1U);
  EXPECT_EQ(s.error_frames, 2U);
  EXPECT_EQ(s.tx_unavailable, 1U);
}

TEST_F(SocketPairBus, ADataFrameAfterBusOffMeansTheControllerIsBack) {
  peer_writes_error(CAN_ERR_BUSOFF);
  can_frame wire{};
  wire.can_id = 0x320;
  wire.len = 8;
  peer_writes(wire);
  runtime::TimedCanFrame rx;
  ASSERT_TRUE(bus_->receive(rx).is_ok());  // the error frame is drained on the way
  EXPECT_EQ(bus_->state(), BusState::kErrorActive);
  EXPECT_EQ(bus_->stats().bus_off, 1U);
}

TEST_F(SocketPairBus, ControllerStatesAndErrorClassesAreCounted) {
  runtime::TimedCanFrame rx;
  peer_writes_error(CAN_ERR_CRTL, CAN_ERR_CRTL_TX_WARNING);
  EXPECT_EQ(bus_->receive(rx).code(), Errc::kUnavailable);
  EXPECT_EQ(bus_->state(), BusState::kErrorWarning);
  peer_writes_error(CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE);
  EXPECT_EQ(bus_->receive(rx).code(), Errc::kUnavailable);
  EXPECT_EQ(bus_->state(), BusState::kErrorPassive);
  EXPECT_TRUE(bus_->send(frame(0x120, 8)).is_ok());  // error-passive still transmits
  peer_writes_error(CAN_ERR_TX_TIMEOUT);
  peer_writes_error(CAN_ERR_ACK | CAN_ERR_PROT | CAN_ERR_BUSERROR);
  peer_writes_error(CAN_ERR_LOSTARB);
  peer_writes_error(CAN_ERR_CRTL, CAN_ERR_CRTL_ACTIVE);
  EXPECT_EQ(bus_->receive(rx).code(), Errc::kUnavailable);
  EXPECT_EQ(bus_->state(), BusState::kErrorActive);
  const SocketCanStats s = bus_->stats();
  EXPECT_EQ(s.error_frames, 6U);
  EXPECT_EQ(s.controller_errors, 3U);
  EXPECT_EQ(s.tx_timeouts, 1U);
  EXPECT_EQ(s.no_ack, 1U);
  EXPECT_EQ(s.protocol_errors, 1U);
  EXPECT_EQ(s.bus_errors, 1U);
  EXPECT_EQ(s.lost_arbitration, 1U);
}

TEST_F(SocketPairBus, AnErrorStormIsTakenInBoundedSlices) {
  constexpr int kStorm = SocketCanBus::kMaxSkippedPerReceive + 10;
  for (int i = 0; i < kStorm; ++i) peer_writes_error(CAN_ERR_BUSERROR);
  can_frame wire{};
  wire.can_id = 0x321;
  wire.len = 0;
  peer_writes(wire);
  runtime::TimedCanFrame rx;
  EXPECT_EQ(bus_->receive(rx).code(), Errc::kUnavailable);
  EXPECT_EQ(bus_->stats().error_frames, static_cast<std::uint64_t>(SocketCanBus::kMaxSkippedPerReceive + 1));
  ASSERT_TRUE(bus_->receive(rx).is_ok());
  EXPECT_EQ(rx.frame.id, 0x321U);
  EXPECT_EQ(bus_->stats().error_frames, static_cast<std::uint64_t>(kStorm));
}

TEST_F(SocketPairBus, SenderTicksOverTheDriverMakeNoHeapAllocation) {
  ASSERT_TRUE(platform::counting_active());
  platform::Mailbox<runtime::ActuationCommand> mailbox;
  CommandSender sender(mailbox, *bus_, SenderConfig{});
  can_frame wire{};
  runtime::TimedCanFrame rx;
  const auto run = [&](int ticks) {
    for (int i = 0; i < ticks; ++i) {
      (void)sender.poll(clock_.now());
      while (peer_reads(wire)) {
      }
      (void)bus_->receive(rx);
      clock_.advance(milliseconds(20));
    }
  };
  run(10);
  const platform::AllocationScope scope;
  run(200);
  EXPECT_EQ(scope.count(), 0U);
  EXPECT_EQ(bus_->stats().sent, 210U * 2U + 42U);  // two commands a tick, status every 5th
}

TEST(SocketCanErrorFrames, InterpretationIsPure) {
  can_frame f{};
  f.can_id = CAN_ERR_FLAG | CAN_ERR_CRTL;
  f.len = CAN_ERR_DLC;
  f.data[1] = CAN_ERR_CRTL_RX_PASSIVE;
  EXPECT_EQ(interpret_error_frame(f, BusState::kErrorActive).state, BusState::kErrorPassive);
  f.data[1] = CAN_ERR_CRTL_RX_OVERFLOW;  // no state in it: the state is kept
  EXPECT_EQ(interpret_error_frame(f, BusState::kErrorWarning).state, BusState::kErrorWarning);
  EXPECT_TRUE(interpret_error_frame(f, BusState::kErrorWarning).controller);
  f.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF | CAN_ERR_RESTARTED;  // bus-off wins
  EXPECT_EQ(interpret_error_frame(f, BusState::kErrorActive).state, BusState::kBusOff);
  f.can_id = CAN_ERR_FLAG | CAN_ERR_TX_TIMEOUT;
  const ErrorFrameEffect e = interpret_error_frame(f, BusState::kBusOff);
  EXPECT_TRUE(e.tx_timeout);
  EXPECT_EQ(e.state, BusState::kBusOff);
  EXPECT_STREQ(bus_state_name(BusState::kErrorPassive), "error-passive");
}

TEST(SocketCanErrno, MapsToThePortsStatusCodes) {
  EXPECT_EQ(send_errno_status(ENOBUFS).code(), Errc::kCapacityExceeded);
  EXPECT_EQ(send_errno_status(EAGAIN).code(), Errc::kCapacityExceeded);
  EXPECT_EQ(send_errno_status(ENETDOWN).code(), Errc::kUnavailable);
  EXPECT_EQ(send_errno_status(ENODEV).code(), Errc::kUnavailable);
  EXPECT_EQ(send_errno_status(ENXIO).code(), Errc::kUnavailable);
  EXPECT_EQ(send_errno_status(EINVAL).code(), Errc::kInvalidArgument);
  EXPECT_EQ(send_errno_status(EIO).code(), Errc::kIoError);
}

TEST(SocketCanOpen, RefusesBadNamesAndSaysWhyItCannotOpen) {
  SimClock clock;
  auto empty = SocketCanBus::open("", clock);
  ASSERT_FALSE(empty);
  EXPECT_EQ(empty.error().code, Errc::kInvalidArgument);
  auto too_long = SocketCanBus::open("a_very_long_can0x", clock);
  ASSERT_FALSE(too_long);
  EXPECT_EQ(too_long.error().code, Errc::kInvalidArgument);
  // Without AF_CAN the kernel is named as the reason, with it the missing interface is.
  auto missing = SocketCanBus::open("s2dnosuch0", clock);
  ASSERT_FALSE(missing);
  if (missing.error().code == Errc::kUnavailable) {
    EXPECT_NE(missing.error().message.find("no SocketCAN"), std::string::npos) << missing.error().message;
  } else {
    EXPECT_EQ(missing.error().code, Errc::kNotFound) << missing.error().message;
    EXPECT_NE(missing.error().message.find("s2dnosuch0"), std::string::npos);
  }
}

}  // namespace
}  // namespace s2d::drivers::can
