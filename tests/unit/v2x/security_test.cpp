// DDS Security: this process is agent 1 with valid credentials; beside it run agent 2 (valid)
// and two attackers (credentials from their own CA; no security at all). Agent 1 must hear
// agent 2 and accept its BSMs, and neither attacker may read agent 1's features or get a BSM
// accepted by agent 1, though both claim to be agent 2 and the rogue one claims to be
// agent 1 to read what agent 2 sends it.

#include <gtest/gtest.h>
#include <signal.h>
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "s2d/drivers/v2x/dds_link.hpp"
#include "s2d/runtime/v2x/validation.hpp"
#include "test_paths.hpp"
#include "v2x_test_util.hpp"

extern char** environ;

namespace s2d::drivers::v2x {
namespace {

struct Child {
  pid_t pid = -1;
  std::string out_path;
};

Child spawn_peer(const std::vector<std::string>& args, const std::string& out_path) {
  Child c;
  c.out_path = out_path;
  std::vector<char*> argv;
  std::vector<std::string> a = args;
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (posix_spawn(&c.pid, argv[0], &fa, nullptr, argv.data(), environ) != 0) c.pid = -1;
  posix_spawn_file_actions_destroy(&fa);
  return c;
}

// Waits for the child and reads its "features_received N bsm_received M" line.
bool finish(Child& c, unsigned& features, unsigned& bsms) {
  int status = 0;
  if (c.pid <= 0 || waitpid(c.pid, &status, 0) != c.pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0) return false;
  std::FILE* f = std::fopen(c.out_path.c_str(), "r");
  if (f == nullptr) return false;
  const bool ok = std::fscanf(f, "features_received %u bsm_received %u", &features, &bsms) == 2;
  std::fclose(f);
  return ok;
}

TEST(V2xSecurity, OnlyCredentialedAgentsReadFeaturesOrGetBsmsAccepted) {
  char tmpl[] = "/tmp/s2d-sec-XXXXXX";
  const std::string dir = mkdtemp(tmpl);
  const std::string script = test::source_dir().string() + "/tools/v2x/make_test_certs.sh " + dir + " agent1 agent2 >/dev/null";
  ASSERT_EQ(std::system(script.c_str()), 0);
  const std::uint32_t domain = 30 + static_cast<std::uint32_t>(getpid() % 200);
  const std::string partition = "s2d.sec." + std::to_string(getpid());

  DdsLinkConfig c;
  c.self_id = 1;
  c.domain_id = domain;
  c.partition = partition;
  c.security_xml = security_config_xml({dir + "/identity_ca.pem", dir + "/agent1_cert.pem", dir + "/agent1_key.pem",
                                        dir + "/permissions_ca.pem", dir + "/governance.p7s",
                                        dir + "/agent1_permissions.p7s"});
  platform::SteadyClock clock;
  auto link = DdsV2xLink::create(c, clock);
  ASSERT_TRUE(link) << link.error().message;

  const std::string d = std::to_string(domain), run_ms = "4000";
  Child agent2 = spawn_peer({S2D_SECURE_PEER, "agent2", dir, d, partition, run_ms}, dir + "/agent2.out");
  Child rogue = spawn_peer({S2D_SECURE_PEER, "rogue", dir, d, partition, run_ms}, dir + "/rogue.out");
  Child plain = spawn_peer({S2D_SECURE_PEER, "plain", dir, d, partition, run_ms}, dir + "/plain.out");

  runtime::v2x::ValidatorParams vp;
  vp.self_id = 1;
  runtime::v2x::Validator validator(vp);
  auto features = test::make_features(1, 2, 0, 0, 20);
  auto rx = std::make_unique<runtime::v2x::FeatureMessage>();
  runtime::v2x::Bsm bsm_rx;
  platform::TimePoint arrival{};
  unsigned genuine_bsms = 0, forged_bsms = 0, genuine_features = 0, forged_features = 0;
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(4500);
  for (std::uint32_t seq = 1; std::chrono::steady_clock::now() < end; ++seq) {
    // Agent 1's features for agent 2: what the rogue one tries to read.
    features->sequence = seq;
    (void)(*link)->publish_features(*features);
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
    while ((*link)->poll_bsm(bsm_rx, arrival).is_ok()) {
      if (!validator.check(bsm_rx, clock.now()).is_ok()) continue;
      (bsm_rx.waypoint_x_m == 666.0F ? forged_bsms : genuine_bsms) += 1;
    }
    while ((*link)->poll_features(*rx, arrival).is_ok()) (rx->scales[0] == 6.66F ? forged_features : genuine_features) += 1;
  }
  unsigned a2_features = 0, a2_bsms = 0, rogue_features = 0, rogue_bsms = 0, plain_features = 0, plain_bsms = 0;
  ASSERT_TRUE(finish(agent2, a2_features, a2_bsms));
  ASSERT_TRUE(finish(rogue, rogue_features, rogue_bsms));
  ASSERT_TRUE(finish(plain, plain_features, plain_bsms));
  std::printf("agent1: genuine BSMs %u, forged %u; genuine features %u, forged %u\n", genuine_bsms, forged_bsms,
              genuine_features, forged_features);
  std::printf("agent2 read %u features; rogue read %u features, %u BSMs; plain read %u features, %u BSMs\n",
              a2_features, rogue_features, rogue_bsms, plain_features, plain_bsms);
  // The secured link works between credentialed agents...
  EXPECT_GT(genuine_bsms, 10U);
  EXPECT_GT(genuine_features, 10U);
  EXPECT_GT(a2_features, 10U);
  // ...and nothing crosses to or from the attackers.
  EXPECT_EQ(forged_bsms, 0U);
  EXPECT_EQ(forged_features, 0U);
  EXPECT_EQ(rogue_features, 0U);
  EXPECT_EQ(plain_features, 0U);
  EXPECT_EQ(rogue_bsms, 0U);
  EXPECT_EQ(plain_bsms, 0U);
  (void)std::system(("rm -rf " + dir).c_str());
}

}  // namespace
}  // namespace s2d::drivers::v2x
