// The Cyclone DDS link in one process (two participants on loopback): content through the
// idlc types both ways, a large feature message, the receive-side emulator's delay and
// loss, and no allocation on our side of publish and poll after warm-up.

#include "s2d/drivers/v2x/dds_link.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <functional>
#include <thread>

#include "s2d/platform/alloc_counter.hpp"
#include "v2x_test_util.hpp"

namespace s2d::drivers::v2x {
namespace {

using runtime::v2x::FeatureMessage;
using std::chrono::milliseconds;

// A partition of this process only: other engineers' tests may share the machine's loopback.
DdsLinkConfig config(std::uint32_t id, const char* tag) {
  DdsLinkConfig c;
  c.self_id = id;
  c.domain_id = 10 + static_cast<std::uint32_t>(getpid() % 200);
  c.partition = std::string("s2d.test.") + tag + "." + std::to_string(getpid());
  return c;
}

struct Pair {
  explicit Pair(const char* tag, bool emulate = false, runtime::v2x::ChannelParams channel = {}) {
    DdsLinkConfig ca = config(1, tag), cb = config(2, tag);
    cb.emulate_channel = emulate;
    cb.channel = channel;
    auto la = DdsV2xLink::create(ca, clock);
    auto lb = DdsV2xLink::create(cb, clock);
    if (!la || !lb) {
      ADD_FAILURE() << (la ? lb.error().message : la.error().message);
      return;
    }
    a = std::move(*la);
    b = std::move(*lb);
    ok = a->wait_for_peers(1, std::chrono::seconds(10)) && b->wait_for_peers(1, std::chrono::seconds(10));
  }
  platform::SteadyClock clock;
  std::unique_ptr<DdsV2xLink> a, b;
  bool ok = false;
};

template <class Poll>
bool poll_until(Poll&& poll, milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (poll()) return true;
    std::this_thread::sleep_for(milliseconds(1));
  }
  return false;
}

TEST(DdsLink, BsmAndLargeFeaturesCrossWithContentIntact) {
  Pair p("content");
  ASSERT_TRUE(p.ok);
  const runtime::v2x::Bsm bsm = test::make_bsm(1, 7, 123456789);
  ASSERT_TRUE(p.a->publish_bsm(bsm).is_ok());
  runtime::v2x::Bsm got;
  platform::TimePoint arrival{};
  ASSERT_TRUE(poll_until([&] { return p.b->poll_bsm(got, arrival).is_ok(); }, milliseconds(3000)));
  EXPECT_EQ(got.sender, 1U);
  EXPECT_EQ(got.sequence, 7U);
  EXPECT_EQ(got.generation_ns, 123456789);
  EXPECT_EQ(got.pose.x_m, bsm.pose.x_m);
  EXPECT_EQ(got.confidence.size, bsm.confidence.size);
  EXPECT_EQ(got.confidence.bytes, bsm.confidence.bytes);
  EXPECT_EQ(got.focus_radius_m, 15.0F);

  // 8192 cells x 64 channels: the largest message, ~557 KB, in ~9 fragments.
  auto m = test::make_features(1, 2, 3, 42, runtime::v2x::kMaxFeatureCells);
  ASSERT_TRUE(p.a->publish_features(*m).is_ok());
  auto rx = std::make_unique<FeatureMessage>();
  ASSERT_TRUE(poll_until([&] { return p.b->poll_features(*rx, arrival).is_ok(); }, milliseconds(5000)));
  EXPECT_EQ(rx->cell_count, m->cell_count);
  EXPECT_EQ(rx->channels, 64);
  EXPECT_EQ(rx->scales, m->scales);
  EXPECT_EQ(rx->cell_indices, m->cell_indices);
  EXPECT_EQ(rx->values, m->values);
  EXPECT_EQ(p.b->counters().relocated_buffers, 0U);
  // Addressed to 2 only: 1 never sees it (and never its own).
  EXPECT_FALSE(p.a->poll_features(*rx, arrival).is_ok());
}

// The same exchange through the port alone, whichever link is behind it: what the runtime
// sees is the same for both.
void exchange_through_port(runtime::V2xLink& tx, runtime::V2xLink& rx, const std::function<void()>& let_time_pass) {
  const runtime::v2x::Bsm bsm = test::make_bsm(1, 9, 77);
  auto m = test::make_features(1, 2, 4, 77, 1234);
  ASSERT_TRUE(tx.publish_bsm(bsm).is_ok());
  ASSERT_TRUE(tx.publish_features(*m).is_ok());
  runtime::v2x::Bsm got;
  auto rx_features = std::make_unique<FeatureMessage>();
  platform::TimePoint arrival{};
  bool have_bsm = false, have_features = false;
  for (int i = 0; i < 3000 && !(have_bsm && have_features); ++i) {
    let_time_pass();
    have_bsm = have_bsm || rx.poll_bsm(got, arrival).is_ok();
    have_features = have_features || rx.poll_features(*rx_features, arrival).is_ok();
  }
  ASSERT_TRUE(have_bsm && have_features);
  EXPECT_EQ(got.sequence, 9U);
  EXPECT_EQ(got.confidence.bytes, bsm.confidence.bytes);
  EXPECT_EQ(rx_features->cell_count, 1234U);
  EXPECT_EQ(rx_features->values, m->values);
}

TEST(V2xPort, LockstepAndDdsLinksLookTheSame) {
  runtime::v2x::ChannelParams ideal;
  ideal.model = runtime::v2x::LinkModel::kCv2x;
  ideal.cv2x_latency_ms = 0.0;
  ideal.extraction_ms = ideal.decision_ms = ideal.asynchrony_ms = ideal.queueing_ms = {0.0, 0.0};
  ideal.loss_probability = 0.0;
  platform::SimClock sim;
  LockstepMedium medium(sim, {1, 2}, LockstepMedium::Config{ideal, 1, 8, 4});
  exchange_through_port(*medium.endpoint(1), *medium.endpoint(2), [&] { sim.advance(milliseconds(1)); });
  Pair p("port");
  ASSERT_TRUE(p.ok);
  exchange_through_port(*p.a, *p.b, [] { std::this_thread::sleep_for(milliseconds(1)); });
}

TEST(DdsLink, LinksSharingADomainOutliveEachOther) {
  Pair p("shared");
  ASSERT_TRUE(p.ok);
  p.a.reset();  // created the domain; b must keep working
  auto c = DdsV2xLink::create(config(1, "shared"), p.clock);
  ASSERT_TRUE(c) << c.error().message;
  ASSERT_TRUE((*c)->wait_for_peers(1, std::chrono::seconds(10)));
  ASSERT_TRUE(p.b->publish_bsm(test::make_bsm(2, 1, 5)).is_ok());
  runtime::v2x::Bsm got;
  platform::TimePoint arrival{};
  EXPECT_TRUE(poll_until([&] { return (*c)->poll_bsm(got, arrival).is_ok(); }, milliseconds(3000)));
  EXPECT_EQ(got.sender, 2U);
}

TEST(DdsLink, ReceiveSideEmulatorHoldsUntilArrival) {
  runtime::v2x::ChannelParams ch;
  ch.model = runtime::v2x::LinkModel::kCv2x;
  ch.cv2x_latency_ms = 150.0;
  ch.extraction_ms = ch.decision_ms = ch.asynchrony_ms = ch.queueing_ms = {0.0, 0.0};
  ch.loss_probability = 0.0;
  Pair p("emulated", true, ch);
  ASSERT_TRUE(p.ok);
  auto m = test::make_features(1, 2, 1, 0, 100);
  const auto sent = std::chrono::steady_clock::now();
  ASSERT_TRUE(p.a->publish_features(*m).is_ok());
  auto rx = std::make_unique<FeatureMessage>();
  platform::TimePoint arrival{};
  ASSERT_TRUE(poll_until([&] { return p.b->poll_features(*rx, arrival).is_ok(); }, milliseconds(3000)));
  const double waited_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - sent).count();
  EXPECT_GE(waited_ms, 150.0);
  EXPECT_LT(waited_ms, 1000.0);
  EXPECT_EQ(rx->values, m->values);
}

TEST(DdsLink, NoAllocationOnOurSideAfterWarmUp) {
  ASSERT_TRUE(platform::counting_active());
  Pair p("alloc");
  ASSERT_TRUE(p.ok);
  auto m = test::make_features(1, 2, 0, 0, 1000);
  auto rx = std::make_unique<FeatureMessage>();
  platform::TimePoint arrival{};
  // Warm-up: Cyclone sizes its own caches on the first samples.
  for (std::uint32_t i = 0; i < 5; ++i) {
    m->sequence = i;
    ASSERT_TRUE(p.a->publish_features(*m).is_ok());
    ASSERT_TRUE(poll_until([&] { return p.b->poll_features(*rx, arrival).is_ok(); }, milliseconds(3000)));
  }
  // Counted on this thread: the poll (take into our slot) must not allocate at all. The
  // publish serialises into a buffer Cyclone allocates (see docs/architecture.md, V2X),
  // so only the receive side is held to zero here.
  std::uint64_t poll_allocations = 0, publish_allocations = 0;
  for (std::uint32_t i = 5; i < 15; ++i) {
    m->sequence = i;
    platform::AllocationScope publish_scope;
    ASSERT_TRUE(p.a->publish_features(*m).is_ok());
    publish_allocations += publish_scope.count();
    std::this_thread::sleep_for(milliseconds(20));
    platform::AllocationScope scope;
    bool got = false;
    for (int k = 0; k < 200 && !got; ++k) {
      got = p.b->poll_features(*rx, arrival).is_ok();
      if (!got) std::this_thread::sleep_for(milliseconds(1));
    }
    poll_allocations += scope.count();
    ASSERT_TRUE(got);
  }
  EXPECT_EQ(poll_allocations, 0U);
  // Reported, not asserted: Cyclone's own allocations per dds_write of a 69 KB sample.
  std::printf("cyclone allocations per feature publish: %.1f\n", static_cast<double>(publish_allocations) / 10.0);
  RecordProperty("publish_allocations_per_write", std::to_string(publish_allocations / 10));
}

}  // namespace
}  // namespace s2d::drivers::v2x
