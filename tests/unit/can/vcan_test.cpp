// The SocketCAN driver on a real CAN_RAW socket, on a virtual CAN interface (default vcan0,
// or $S2D_VCAN). Needs a kernel with AF_CAN and the interface up:
//   sudo modprobe vcan && sudo ip link add dev vcan0 type vcan && sudo ip link set up vcan0
// Without them every test is SKIPPED with the reason (CTest reports the test as skipped,
// never passed). The HIL test (tests/hil) runs this binary inside its VM, where both exist.

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <string>

#include <gtest/gtest.h>

#include "s2d/drivers/can/codec.hpp"
#include "s2d/drivers/can/socketcan_bus.hpp"

namespace s2d::drivers::can {
namespace {

using platform::Errc;

std::string vcan_name() {
  const char* name = std::getenv("S2D_VCAN");
  return name != nullptr && *name != '\0' ? name : "vcan0";
}

// Empty when the host can run these tests, else why not.
std::string why_no_vcan(const std::string& name) {
  const int fd = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) {
    return "this kernel has no AF_CAN (socket(PF_CAN, SOCK_RAW, CAN_RAW): " + std::string(std::strerror(errno)) +
           "); the SocketCAN tests run in the HIL VM (ctest -L hil)";
  }
  ::close(fd);
  if (::if_nametoindex(name.c_str()) == 0) {
    return "no interface " + name + " (sudo ip link add dev " + name + " type vcan && sudo ip link set up " + name +
           ", or set S2D_VCAN)";
  }
  return {};
}

class Vcan : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string why = why_no_vcan(vcan_name());
    if (!why.empty()) GTEST_SKIP() << why;
    auto a = SocketCanBus::open(vcan_name(), clock_);
    auto b = SocketCanBus::open(vcan_name(), clock_);
    ASSERT_TRUE(a) << a.error().message;
    ASSERT_TRUE(b) << b.error().message;
    a_ = std::move(a).value();
    b_ = std::move(b).value();
  }

  platform::SteadyClock clock_;
  std::unique_ptr<SocketCanBus> a_;
  std::unique_ptr<SocketCanBus> b_;
};

TEST_F(Vcan, FramesReachTheOtherSocketButNotTheSender) {
  auto status = encode(RuntimeStatusMsg{3, RuntimeMode::kEngaged, 0, 1234, 5});
  ASSERT_TRUE(status);
  const platform::TimePoint before = clock_.now();
  ASSERT_TRUE(a_->send(*status).is_ok());
  runtime::TimedCanFrame rx;
  ASSERT_TRUE(b_->receive(rx).is_ok());  // vcan delivers inside send()
  EXPECT_EQ(rx.frame, *status);
  EXPECT_GE(rx.stamp, before);
  EXPECT_EQ(a_->receive(rx).code(), Errc::kUnavailable);  // no echo of our own frames
  auto decoded = decode(rx.frame);
  ASSERT_TRUE(decoded);
  EXPECT_EQ(std::get<RuntimeStatusMsg>(*decoded).cycle_counter, 1234U);
}

TEST_F(Vcan, ErrorFramesAreSubscribed) {
  can_err_mask_t mask = 0;
  socklen_t size = sizeof mask;
  ASSERT_EQ(::getsockopt(a_->descriptor(), SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &mask, &size), 0);
  EXPECT_NE(mask & CAN_ERR_BUSOFF, 0U);
  EXPECT_NE(mask & CAN_ERR_TX_TIMEOUT, 0U);
  EXPECT_NE(mask & CAN_ERR_CRTL, 0U);
  EXPECT_EQ(a_->state(), BusState::kErrorActive);
}

TEST_F(Vcan, AFullReceiveQueueIsCountedNotSilent) {
  // Shrink the receiver's buffer so a burst overflows it; the kernel's drop count arrives
  // with the next frame taken (SO_RXQ_OVFL).
  const int small = 1;
  ASSERT_EQ(::setsockopt(b_->descriptor(), SOL_SOCKET, SO_RCVBUF, &small, sizeof small), 0);
  runtime::CanFrame f;
  f.id = 0x321;
  f.len = 8;
  constexpr int kBurst = 500;
  for (int i = 0; i < kBurst; ++i) (void)a_->send(f);
  runtime::TimedCanFrame rx;
  while (b_->receive(rx).is_ok()) {
  }
  // Frames carry the count as of their own queueing: one more after the drops reports them.
  ASSERT_TRUE(a_->send(f).is_ok());
  ASSERT_TRUE(b_->receive(rx).is_ok());
  const SocketCanStats sa = a_->stats();
  const SocketCanStats sb = b_->stats();
  EXPECT_EQ(sa.sent + sa.tx_queue_full, static_cast<std::uint64_t>(kBurst) + 1U);
  EXPECT_GT(sb.received, 0U);
  EXPECT_GT(sb.rx_dropped, 0U);
  EXPECT_LE(sb.received + sb.rx_dropped, sa.sent);
}

TEST_F(Vcan, AMissingInterfaceIsNotFound) {
  auto missing = SocketCanBus::open("s2dnosuch0", clock_);
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, Errc::kNotFound);
}

}  // namespace
}  // namespace s2d::drivers::can
