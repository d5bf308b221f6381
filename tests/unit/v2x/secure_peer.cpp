// A second (or third) process for the DDS Security test. Roles:
//   agent2  valid credentials; publishes genuine BSMs (sender 2) and features for agent 1
//   rogue   credentials from its own CA; poses as agent 1 to read agent 1's features and
//           publishes BSMs claiming to be agent 2
//   plain   the same attack without any DDS Security
// It runs for DURATION_MS, then prints "features_received N bsm_received M" and exits 0.
//   secure_peer ROLE CERT_DIR DOMAIN PARTITION DURATION_MS

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <thread>

#include "s2d/drivers/v2x/dds_link.hpp"
#include "v2x_test_util.hpp"

using namespace s2d;

int main(int argc, char** argv) {
  if (argc != 6) {
    std::fprintf(stderr, "usage: secure_peer agent2|rogue|plain CERT_DIR DOMAIN PARTITION DURATION_MS\n");
    return 2;
  }
  const std::string role = argv[1], dir = argv[2];
  const bool genuine = role == "agent2";
  drivers::v2x::DdsLinkConfig c;
  c.self_id = genuine ? 2 : 1;
  c.domain_id = static_cast<std::uint32_t>(std::atoi(argv[3]));
  c.partition = argv[4];
  const auto duration = std::chrono::milliseconds(std::atoi(argv[5]));
  if (role != "plain") {
    const std::string who = genuine ? "agent2" : "rogue";
    const std::string ca = genuine ? "identity_ca" : "rogue_ca";
    c.security_xml = drivers::v2x::security_config_xml(
        {dir + "/" + ca + ".pem", dir + "/" + who + "_cert.pem", dir + "/" + who + "_key.pem",
         dir + "/" + (genuine ? "permissions_ca" : "rogue_ca") + ".pem",
         dir + "/" + (genuine ? "governance.p7s" : "rogue_governance.p7s"), dir + "/" + who + "_permissions.p7s"});
  }
  platform::SteadyClock clock;
  auto link = drivers::v2x::DdsV2xLink::create(c, clock);
  if (!link) {
    std::fprintf(stderr, "%s: %s\n", role.c_str(), link.error().message.c_str());
    return 1;
  }
  auto features = test::make_features(2, 1, 0, 0, 50);
  features->scales[0] = genuine ? 0.5F : 6.66F;  // the receiver tells genuine from forged by this
  auto rx = std::make_unique<runtime::v2x::FeatureMessage>();
  runtime::v2x::Bsm bsm_rx;
  platform::TimePoint arrival{};
  unsigned features_received = 0, bsm_received = 0;
  const auto end = std::chrono::steady_clock::now() + duration;
  for (std::uint32_t seq = 1; std::chrono::steady_clock::now() < end; ++seq) {
    const std::int64_t now = clock.now().time_since_epoch().count();
    runtime::v2x::Bsm bsm = test::make_bsm(2, seq, now);  // both claim to be agent 2
    bsm.waypoint_x_m = genuine ? 1.0F : 666.0F;
    (void)(*link)->publish_bsm(bsm);
    features->sequence = seq;
    features->generation_ns = now;
    features->predicted_for_ns = now + 2 * 100'000'000;
    (void)(*link)->publish_features(*features);
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
    while ((*link)->poll_features(*rx, arrival).is_ok()) ++features_received;
    while ((*link)->poll_bsm(bsm_rx, arrival).is_ok()) ++bsm_received;
  }
  std::printf("features_received %u bsm_received %u\n", features_received, bsm_received);
  return 0;
}
