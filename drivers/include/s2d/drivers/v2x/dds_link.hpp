#pragma once
// The V2X link over Cyclone DDS (the real-process mode): one participant per agent, the
// BSM and feature topics of drivers/idl/s2d_v2x.idl in one partition, explicit QoS (see
// docs/architecture.md, "V2X"). Every dds_* return is checked.
//
// Cycle path without allocation on our side: publish maps the runtime's message onto an
// idlc sample whose sequences point into the message's own arrays, and dds_write
// serialises from there. Receive takes straight into pre-allocated delay-line slots (the
// idlc sample's sequence buffers point into the slot, with _maximum at the IDL bound, so
// the deserialiser fills them in place). What Cyclone allocates itself (serialised sample
// buffers, fragments, its receive buffers) is listed in docs/architecture.md. The loan
// API (dds_loan_sample) needs Cyclone's shared-memory transport, which Debian's build does
// not have: create() reports which path is in use.
//
// Receive-side emulator: with emulate_channel, each sample taken from DDS is held in its
// slot until the arrival time the channel model gives it (and lost or noised as the model
// says), because this kernel has no netem. The link is driven by one thread.

#include <cstdint>
#include <memory>
#include <string>

#include "s2d/drivers/v2x/lockstep_link.hpp"
#include "s2d/platform/clock.hpp"
#include "s2d/platform/status.hpp"
#include "s2d/runtime/ports/v2x_link.hpp"
#include "s2d/runtime/v2x/channel_model.hpp"

namespace s2d::drivers::v2x {

struct DdsTransportConfig {
  std::string interface = "lo";   // network interface name
  bool multicast = false;         // loopback here has none: unicast discovery to the peers
  std::string peer = "127.0.0.1";
  // UDP payload per RTPS message and per DATA_FRAG. On loopback (MTU 64 KiB) large values
  // cut the fragment count of a 0.5 MiB feature message from ~390 to ~9; on a radio set
  // both below the path MTU so that IP never fragments.
  std::uint32_t max_message_bytes = 65000;
  std::uint32_t fragment_bytes = 62000;
  // Writer history cache high-water mark: above a few feature messages, so that a reliable
  // writer never waits for acknowledgements to accept the next one.
  std::uint32_t whc_high_bytes = 8u << 20;
  std::uint32_t socket_receive_buffer_bytes = 4u << 20;
};

// The Cyclone configuration (XML) for a transport; `extra` is inserted inside <Domain>
// (e.g. a <Security> block).
[[nodiscard]] std::string cyclone_config_xml(const DdsTransportConfig& transport, const std::string& extra = {});

// DDS Security (Cyclone's builtin authentication, access-control and cryptography plugins):
// the files of one agent, as made by tools/v2x/make_test_certs.sh.
struct SecurityFiles {
  std::string identity_ca;           // PEM
  std::string identity_certificate;  // PEM, signed by identity_ca
  std::string private_key;           // PEM
  std::string permissions_ca;        // PEM
  std::string governance;            // S/MIME signed by permissions_ca
  std::string permissions;           // S/MIME signed by permissions_ca
};

// The <Security> element for DdsLinkConfig::security_xml; plugins from Debian's Cyclone.
[[nodiscard]] std::string security_config_xml(const SecurityFiles& files);

struct DdsLinkConfig {
  std::uint32_t self_id = 0;
  std::uint32_t domain_id = 0;
  std::string partition = "s2d.v2x";
  DdsTransportConfig transport;
  std::string security_xml;  // a <Security> element, or empty for none
  bool emulate_channel = false;
  runtime::v2x::ChannelParams channel;
  std::uint64_t seed = 1;
  std::size_t bsm_slots = 64;
  std::size_t feature_slots = 8;
};

struct DdsCounters : LinkCounters {
  std::uint64_t write_failures = 0;
  std::uint64_t take_failures = 0;
  std::uint64_t invalid_samples = 0;    // dispose / unregister notifications, not data
  std::uint64_t relocated_buffers = 0;  // the deserialiser did not fill our buffer in place
};

class DdsV2xLink final : public runtime::V2xLink {
 public:
  [[nodiscard]] static platform::Expected<std::unique_ptr<DdsV2xLink>, platform::InitError> create(
      const DdsLinkConfig& config, const platform::Clock& clock);
  ~DdsV2xLink() override;

  [[nodiscard]] platform::Status publish_bsm(const runtime::v2x::Bsm& bsm) noexcept override;
  [[nodiscard]] platform::Status publish_features(const runtime::v2x::FeatureMessage& message) noexcept override;
  [[nodiscard]] platform::Status poll_bsm(runtime::v2x::Bsm& out, platform::TimePoint& arrival) noexcept override;
  [[nodiscard]] platform::Status poll_features(runtime::v2x::FeatureMessage& out,
                                               platform::TimePoint& arrival) noexcept override;

  // Init and tools only (blocks): waits until `n` remote readers match each of our writers
  // and `n` remote writers each of our readers, or the timeout passes.
  [[nodiscard]] bool wait_for_peers(std::uint32_t n, platform::Duration timeout) noexcept;

  // Tools only (blocks): returns when a sample is waiting in DDS or the timeout passed. The
  // cycle polls instead; this is for ping-pong measurement without spinning.
  void wait_for_data(platform::Duration timeout) noexcept;

  [[nodiscard]] const DdsCounters& counters() const noexcept;

  struct Impl;

 private:
  explicit DdsV2xLink(std::unique_ptr<Impl> impl) noexcept;
  std::unique_ptr<Impl> impl_;
};

}  // namespace s2d::drivers::v2x
