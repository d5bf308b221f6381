// Two processes over real DDS: this test process and `s2d v2x echo`, which
// publishes every BSM and feature message it takes straight back. Our link runs the
// receive-side channel emulator, so the echoes come back delayed and lost as the channel
// model says, and what does come back is checked against what was sent.

#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include "s2d/drivers/v2x/dds_link.hpp"
#include "v2x_test_util.hpp"

extern char** environ;

namespace s2d::drivers::v2x {
namespace {

using runtime::v2x::FeatureMessage;
using Steady = std::chrono::steady_clock;
using std::chrono::milliseconds;

class Peer {
 public:
  Peer(std::uint32_t domain, const std::string& partition) {
    const std::string d = std::to_string(domain);
    std::vector<std::string> args = {S2D_TOOL_PATH, "v2x", "echo", "--domain", d, "--partition", partition,
                                     "--idle-ms", "1500"};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, argv[0], nullptr, nullptr, argv.data(), environ) != 0) pid_ = -1;
  }
  ~Peer() {
    if (pid_ <= 0) return;
    kill(pid_, SIGTERM);
    int status = 0;
    waitpid(pid_, &status, 0);
  }
  [[nodiscard]] bool started() const { return pid_ > 0; }

 private:
  pid_t pid_ = -1;
};

runtime::v2x::ChannelParams channel(double loss, runtime::v2x::LossMode mode) {
  runtime::v2x::ChannelParams c;
  c.model = runtime::v2x::LinkModel::kCv2x;
  c.cv2x_latency_ms = 100.0;
  c.extraction_ms = c.decision_ms = c.asynchrony_ms = {0.0, 0.0};
  c.queueing_ms = {0.0, 20.0};
  c.loss_probability = loss;
  c.loss_mode = mode;
  return c;
}

struct Session {
  explicit Session(const char* tag, const runtime::v2x::ChannelParams& ch)
      : domain(20 + static_cast<std::uint32_t>(getpid() % 200)),
        partition(std::string("s2d.test2p.") + tag + "." + std::to_string(getpid())),
        peer(domain, partition) {
    DdsLinkConfig c;
    c.self_id = 1;  // the peer echoes to 1 as 2
    c.domain_id = domain;
    c.partition = partition;
    c.emulate_channel = true;
    c.channel = ch;
    c.seed = 2024;
    c.feature_slots = 32;
    auto l = DdsV2xLink::create(c, clock);
    if (!l) {
      ADD_FAILURE() << l.error().message;
      return;
    }
    link = std::move(*l);
    ok = peer.started() && link->wait_for_peers(1, std::chrono::seconds(15));
  }
  std::uint32_t domain;
  std::string partition;
  Peer peer;
  platform::SteadyClock clock;
  std::unique_ptr<DdsV2xLink> link;
  bool ok = false;
};

TEST(V2xTwoProcesses, BsmsAndFeaturesDelayedAndLostByTheEmulatorContentIntact) {
  Session s("drop", channel(0.2, runtime::v2x::LossMode::kDrop));
  ASSERT_TRUE(s.ok);
  // BSMs: the emulator does not delay or lose them (negligible, as in the paper).
  runtime::v2x::Bsm got;
  platform::TimePoint arrival{};
  int bsms = 0;
  for (std::uint32_t i = 0; i < 10; ++i) {
    const runtime::v2x::Bsm b = test::make_bsm(1, i, 1000 + i);
    ASSERT_TRUE(s.link->publish_bsm(b).is_ok());
    const auto end = Steady::now() + milliseconds(500);
    while (Steady::now() < end) {
      s.link->wait_for_data(milliseconds(20));
      if (s.link->poll_bsm(got, arrival).is_ok() && got.sequence == i) {
        EXPECT_EQ(got.sender, 2U);
        EXPECT_EQ(got.generation_ns, b.generation_ns);
        EXPECT_EQ(got.confidence.bytes, b.confidence.bytes);
        EXPECT_EQ(got.waypoint_x_m, b.waypoint_x_m);
        ++bsms;
        break;
      }
    }
  }
  // Best effort: a BSM may be lost even on loopback when the machine is loaded.
  EXPECT_GE(bsms, 9);

  constexpr std::uint32_t kSent = 60;
  auto m = test::make_features(1, 2, 0, 0, 2000);
  std::vector<Steady::time_point> sent_at(kSent);
  auto rx = std::make_unique<FeatureMessage>();
  std::uint32_t received = 0;
  double min_delay_ms = 1e9, max_delay_ms = 0.0;
  auto drain = [&] {
    while (s.link->poll_features(*rx, arrival).is_ok()) {
      ASSERT_LT(rx->sequence, kSent);
      const double d = std::chrono::duration<double, std::milli>(Steady::now() - sent_at[rx->sequence]).count();
      min_delay_ms = std::min(min_delay_ms, d);
      max_delay_ms = std::max(max_delay_ms, d);
      ASSERT_EQ(rx->sender, 2U);
      ASSERT_EQ(rx->requester, 1U);
      ASSERT_EQ(rx->cell_count, m->cell_count);
      ASSERT_EQ(rx->scales, m->scales);
      ASSERT_TRUE(std::equal(m->values.begin(), m->values.begin() + static_cast<std::ptrdiff_t>(m->value_count()),
                             rx->values.begin()));
      ASSERT_TRUE(std::equal(m->cell_indices.begin(), m->cell_indices.begin() + m->cell_count,
                             rx->cell_indices.begin()));
      ++received;
    }
  };
  for (std::uint32_t i = 0; i < kSent; ++i) {
    m->sequence = i;
    sent_at[i] = Steady::now();
    ASSERT_TRUE(s.link->publish_features(*m).is_ok());
    std::this_thread::sleep_for(milliseconds(30));
    drain();
  }
  const auto end = Steady::now() + milliseconds(600);
  while (Steady::now() < end) {
    std::this_thread::sleep_for(milliseconds(5));
    drain();
  }
  // Delay: C-V2X 100 ms + queueing U(0, 20) ms, held by our emulator after the echo; the
  // upper bound only says the emulator released it (real transport and our 30 ms polling
  // come on top, more under a sanitizer on a loaded machine).
  EXPECT_GE(min_delay_ms, 100.0);
  EXPECT_LT(max_delay_ms, 1000.0);
  // Loss 20 % of 60: 48 expected; every echo that came back was delivered or counted as
  // lost by the emulator. History depth 1 lets a newer message replace one not yet
  // delivered (by design: a stale feature is worth nothing), which a scheduling stall of
  // more than 30 ms on a loaded machine can cause, hence the small allowance.
  const std::uint64_t accounted = received + s.link->counters().features_dropped;
  EXPECT_LE(accounted, kSent);
  EXPECT_GE(accounted, kSent - 3);
  EXPECT_GE(received, 36U);
  EXPECT_LE(received, 58U);
}

TEST(V2xTwoProcesses, LostFeaturesBecomeGaussianNoise) {
  Session s("noise", channel(1.0, runtime::v2x::LossMode::kGaussianNoise));
  ASSERT_TRUE(s.ok);
  auto m = test::make_features(1, 2, 0, 0, 500);
  auto rx = std::make_unique<FeatureMessage>();
  platform::TimePoint arrival{};
  // Matching is per side: a writer can match a remote reader before that reader has matched
  // the writer, and a sample sent in between is not delivered (volatile durability), so
  // wait_for_peers on our side does not cover the echo's. One message sent once was lost so
  // on a loaded 2-core machine; it is sent again until one comes back.
  const auto end = Steady::now() + milliseconds(5000);
  auto next_send = Steady::now();
  bool got = false;
  while (!got && Steady::now() < end) {
    if (Steady::now() >= next_send) {
      ASSERT_TRUE(s.link->publish_features(*m).is_ok());
      next_send += milliseconds(300);
    }
    std::this_thread::sleep_for(milliseconds(5));
    got = s.link->poll_features(*rx, arrival).is_ok();
  }
  ASSERT_TRUE(got);
  std::size_t same = 0;
  for (std::size_t i = 0; i < m->value_count(); ++i) same += rx->values[i] == m->values[i] ? 1U : 0U;
  EXPECT_LT(same, m->value_count() / 10);
  EXPECT_EQ(rx->cell_indices[10], m->cell_indices[10]);
  // With loss probability 1 every echo that came back was noised: the first and any resent
  // one still in flight. One counted as noised when taken is released after its delay, so
  // the drain goes on until the counts meet (or 3 s pass).
  std::uint64_t received = 1;
  const auto settle = Steady::now() + milliseconds(600), give_up = Steady::now() + milliseconds(3000);
  while (Steady::now() < give_up && (Steady::now() < settle || received < s.link->counters().features_noised)) {
    std::this_thread::sleep_for(milliseconds(5));
    while (s.link->poll_features(*rx, arrival).is_ok()) ++received;
  }
  EXPECT_EQ(s.link->counters().features_noised, received);
}

}  // namespace
}  // namespace s2d::drivers::v2x
