#include "s2d/drivers/v2x/dds_link.hpp"

#include <dds/dds.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "idl_mapping.hpp"
#include "s2d_v2x.h"

namespace s2d::drivers::v2x {

using platform::Errc;
using platform::InitError;
using platform::Status;
using runtime::v2x::Bsm;
using runtime::v2x::FeatureMessage;

namespace {

constexpr const char* kBsmTopic = "s2d_v2x_bsm";
constexpr const char* kFeatureTopic = "s2d_v2x_features";
constexpr std::int32_t kMaxPeers = 32;

std::string init_error(const char* what, dds_return_t rc) {
  return std::string("v2x dds: ") + what + " failed: " + dds_strretcode(rc);
}

// Owns a dds_qos_t for the scope of entity creation.
struct Qos {
  Qos() : q(dds_create_qos()) {}
  ~Qos() { dds_delete_qos(q); }
  Qos(const Qos&) = delete;
  Qos& operator=(const Qos&) = delete;
  dds_qos_t* q;
};

// BSM: periodic state, 10 Hz. The newest replaces the previous, so best effort with one
// sample per sender: a retransmission would arrive after the next BSM anyway.
void bsm_qos(dds_qos_t* q) {
  dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
  dds_qset_resource_limits(q, kMaxPeers, kMaxPeers, 1);
  dds_qset_deadline(q, DDS_MSECS(200));  // two missed BSMs: the neighbour is gone
  dds_qset_lifespan(q, DDS_MSECS(200));
  dds_qset_destination_order(q, DDS_DESTINATIONORDER_BY_RECEPTION_TIMESTAMP);
}

// Features: large, on request, one per (sender, requester) instance. Reliable so that one
// lost fragment of ~9 does not lose the whole message on a good link, but with history
// depth 1 so that a newer message replaces a retransmission still pending, and a zero
// blocking time so that dds_write never waits (a full cache is a counted failure).
void feature_qos(dds_qos_t* q) {
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, 0);
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
  dds_qset_resource_limits(q, kMaxPeers, kMaxPeers, 1);
  dds_qset_deadline(q, DDS_INFINITY);  // sent only when requested: no period to police
  dds_qset_lifespan(q, DDS_MSECS(700));  // C-V2X bound 600 ms + a cycle; older is useless
  dds_qset_destination_order(q, DDS_DESTINATIONORDER_BY_RECEPTION_TIMESTAMP);
}

// Cyclone allows one configuration per domain and process, and deleting a domain deletes
// every participant in it: links of one process on one domain share it, and the last one
// out deletes it. Init and teardown only (a mutex is fine here).
class DomainRegistry {
 public:
  static dds_return_t acquire(std::uint32_t id, const std::string& xml) {
    std::lock_guard<std::mutex> lock(mutex());
    auto& entry = domains()[id];
    if (entry.refs == 0) {
      const dds_entity_t d = dds_create_domain(id, xml.c_str());
      // Already there but not ours (made implicitly, from CYCLONEDDS_URI): use it, never delete it.
      if (d < 0 && d != DDS_RETCODE_PRECONDITION_NOT_MET) {
        domains().erase(id);
        return d;
      }
      entry.handle = d < 0 ? 0 : d;
    }
    ++entry.refs;
    return DDS_RETCODE_OK;
  }
  static void release(std::uint32_t id) {
    std::lock_guard<std::mutex> lock(mutex());
    auto it = domains().find(id);
    if (it == domains().end() || --it->second.refs > 0) return;
    if (it->second.handle > 0) (void)dds_delete(it->second.handle);
    domains().erase(it);
  }

 private:
  struct Entry {
    dds_entity_t handle = 0;
    int refs = 0;
  };
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  static std::map<std::uint32_t, Entry>& domains() {
    static std::map<std::uint32_t, Entry> d;
    return d;
  }
};

double distance(const runtime::v2x::Pose2D& a, const runtime::v2x::Pose2D& b) {
  return std::hypot(a.x_m - b.x_m, a.y_m - b.y_m);
}

}  // namespace

std::string cyclone_config_xml(const DdsTransportConfig& t, const std::string& extra) {
  std::string xml = "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"" + t.interface +
                    "\"/></Interfaces>";
  xml += std::string("<AllowMulticast>") + (t.multicast ? "spdp" : "false") + "</AllowMulticast>";
  xml += "<MaxMessageSize>" + std::to_string(t.max_message_bytes) + "B</MaxMessageSize>";
  xml += "<FragmentSize>" + std::to_string(t.fragment_bytes) + "B</FragmentSize></General>";
  xml += "<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>";
  if (!t.multicast) xml += "<Peers><Peer Address=\"" + t.peer + "\"/></Peers>";
  xml += "</Discovery><Internal><Watermarks><WhcHigh>" + std::to_string(t.whc_high_bytes) +
         "B</WhcHigh></Watermarks><SocketReceiveBufferSize min=\"" + std::to_string(t.socket_receive_buffer_bytes) +
         "B\"/></Internal>";
  xml += extra + "</Domain></CycloneDDS>";
  return xml;
}

std::string security_config_xml(const SecurityFiles& f) {
  auto library = [](const char* path, const char* init, const char* fini) {
    return std::string("<Library path=\"") + path + "\" initFunction=\"" + init + "\" finalizeFunction=\"" + fini + "\"/>";
  };
  auto file = [](const std::string& path) { return "file:" + path; };
  return "<Security><Authentication>" +
         library(S2D_DDS_SECURITY_AUTH, "init_authentication", "finalize_authentication") +
         "<IdentityCA>" + file(f.identity_ca) + "</IdentityCA><IdentityCertificate>" + file(f.identity_certificate) +
         "</IdentityCertificate><PrivateKey>" + file(f.private_key) + "</PrivateKey></Authentication>" +
         "<Cryptographic>" + library(S2D_DDS_SECURITY_CRYPTO, "init_crypto", "finalize_crypto") +
         "</Cryptographic><AccessControl>" +
         library(S2D_DDS_SECURITY_AC, "init_access_control", "finalize_access_control") + "<PermissionsCA>" +
         file(f.permissions_ca) + "</PermissionsCA><Governance>" + file(f.governance) +
         "</Governance><Permissions>" + file(f.permissions) + "</Permissions></AccessControl></Security>";
}

struct DdsV2xLink::Impl {
  Impl(const DdsLinkConfig& c, const platform::Clock& clk)
      : config(c),
        clock(clk),
        channel(c.channel, c.seed ^ (0x9E3779B97F4A7C15ULL * (std::uint64_t{c.self_id} + 1))),
        bsm_in(c.bsm_slots),
        features_in(c.feature_slots),
        scratch_features(std::make_unique<FeatureMessage>()) {}

  ~Impl() {
    if (participant > 0) (void)dds_delete(participant);
    if (has_domain) DomainRegistry::release(config.domain_id);
  }

  platform::Expected<void, InitError> open();
  Status drain_bsms() noexcept;
  Status drain_features() noexcept;
  template <class T, class Take, class Arrival>
  Status drain(DelayLine<T>& line, T& scratch, const char* take_failure, Take take, Arrival arrival) noexcept;
  bool take_bsm_into(Bsm& slot, dds_sample_info_t& info, dds_return_t& rc) noexcept;
  bool take_features_into(FeatureMessage& slot, dds_sample_info_t& info, dds_return_t& rc) noexcept;
  void remember_pose(std::uint32_t id, const runtime::v2x::Pose2D& pose) noexcept;
  double distance_to(std::uint32_t id) const noexcept;

  DdsLinkConfig config;
  const platform::Clock& clock;
  ChannelEmulator channel;
  DelayLine<Bsm> bsm_in;
  DelayLine<FeatureMessage> features_in;
  std::unique_ptr<FeatureMessage> scratch_features;  // where a sample goes when every slot is full
  Bsm scratch_bsm;
  bool has_domain = false;
  dds_entity_t participant = 0;
  dds_entity_t bsm_writer = 0, bsm_reader = 0, feature_writer = 0, feature_reader = 0;
  dds_entity_t waitset = 0;
  DdsCounters counters;
  bool has_own_pose = false;
  runtime::v2x::Pose2D own_pose;
  struct PeerPose {
    std::uint32_t id = 0;
    bool used = false;
    runtime::v2x::Pose2D pose;
  };
  std::array<PeerPose, kMaxPeers> peers{};
};

platform::Expected<void, InitError> DdsV2xLink::Impl::open() {
  const std::string xml = cyclone_config_xml(config.transport, config.security_xml);
  // A second link on the same domain in this process shares the first one's configuration.
  if (dds_return_t rc = DomainRegistry::acquire(config.domain_id, xml); rc != DDS_RETCODE_OK) {
    return platform::unexpected(InitError{init_error("dds_create_domain", rc)});
  }
  has_domain = true;
  participant = dds_create_participant(config.domain_id, nullptr, nullptr);
  if (participant < 0) return platform::unexpected(InitError{init_error("dds_create_participant", participant)});

  Qos bsm, feat, part;
  bsm_qos(bsm.q);
  feature_qos(feat.q);
  // Our own samples are not news to us.
  dds_qset_ignorelocal(bsm.q, DDS_IGNORELOCAL_PARTICIPANT);
  dds_qset_ignorelocal(feat.q, DDS_IGNORELOCAL_PARTICIPANT);
  const char* partition = config.partition.c_str();
  dds_qset_partition(part.q, 1, &partition);
  const dds_entity_t bsm_topic = dds_create_topic(participant, &s2d_v2x_Bsm_desc, kBsmTopic, bsm.q, nullptr);
  if (bsm_topic < 0) return platform::unexpected(InitError{init_error("dds_create_topic (BSM)", bsm_topic)});
  const dds_entity_t feature_topic =
      dds_create_topic(participant, &s2d_v2x_FeatureMessage_desc, kFeatureTopic, feat.q, nullptr);
  if (feature_topic < 0) {
    return platform::unexpected(InitError{init_error("dds_create_topic (features)", feature_topic)});
  }
  const dds_entity_t pub = dds_create_publisher(participant, part.q, nullptr);
  if (pub < 0) return platform::unexpected(InitError{init_error("dds_create_publisher", pub)});
  const dds_entity_t sub = dds_create_subscriber(participant, part.q, nullptr);
  if (sub < 0) return platform::unexpected(InitError{init_error("dds_create_subscriber", sub)});
  const std::pair<dds_entity_t*, dds_entity_t> entities[] = {
      {&bsm_writer, dds_create_writer(pub, bsm_topic, bsm.q, nullptr)},
      {&bsm_reader, dds_create_reader(sub, bsm_topic, bsm.q, nullptr)},
      {&feature_writer, dds_create_writer(pub, feature_topic, feat.q, nullptr)},
      {&feature_reader, dds_create_reader(sub, feature_topic, feat.q, nullptr)}};
  for (const auto& [slot, entity] : entities) {
    if (entity < 0) return platform::unexpected(InitError{init_error("dds_create_writer/reader", entity)});
    *slot = entity;
  }
  waitset = dds_create_waitset(participant);
  if (waitset < 0) return platform::unexpected(InitError{init_error("dds_create_waitset", waitset)});
  for (dds_entity_t reader : {bsm_reader, feature_reader}) {
    if (dds_return_t rc = dds_set_status_mask(reader, DDS_DATA_AVAILABLE_STATUS); rc != DDS_RETCODE_OK) {
      return platform::unexpected(InitError{init_error("dds_set_status_mask", rc)});
    }
    if (dds_return_t rc = dds_waitset_attach(waitset, reader, reader); rc != DDS_RETCODE_OK) {
      return platform::unexpected(InitError{init_error("dds_waitset_attach", rc)});
    }
  }
  return {};
}

void DdsV2xLink::Impl::remember_pose(std::uint32_t id, const runtime::v2x::Pose2D& pose) noexcept {
  PeerPose* free_slot = nullptr;
  for (PeerPose& p : peers) {
    if (p.used && p.id == id) {
      p.pose = pose;
      return;
    }
    if (!p.used && free_slot == nullptr) free_slot = &p;
  }
  if (free_slot != nullptr) *free_slot = {id, true, pose};
}

double DdsV2xLink::Impl::distance_to(std::uint32_t id) const noexcept {
  if (!has_own_pose) return 1.0;
  for (const PeerPose& p : peers) {
    if (p.used && p.id == id) return distance(own_pose, p.pose);
  }
  return 1.0;
}

bool DdsV2xLink::Impl::take_bsm_into(Bsm& slot, dds_sample_info_t& info, dds_return_t& rc) noexcept {
  s2d_v2x_Bsm sample;
  idl::prepare(slot, sample);
  void* buf[1] = {&sample};
  rc = dds_take(bsm_reader, buf, &info, 1, 1);
  if (rc <= 0) return false;
  counters.relocated_buffers += idl::finish(sample, slot) ? 1U : 0U;
  return true;
}

bool DdsV2xLink::Impl::take_features_into(FeatureMessage& slot, dds_sample_info_t& info, dds_return_t& rc) noexcept {
  s2d_v2x_FeatureMessage sample;
  idl::prepare(slot, sample);
  void* buf[1] = {&sample};
  rc = dds_take(feature_reader, buf, &info, 1, 1);
  if (rc <= 0) return false;
  counters.relocated_buffers += idl::finish(sample, slot) ? 1U : 0U;
  return true;
}

// Takes every waiting sample into a free slot of `line` (or `scratch`, counted as an
// overflow, when none is free: the reader must be emptied either way). `take` reads one
// sample; `arrival` says when a good one becomes due, or nullopt to let it go.
template <class T, class Take, class Arrival>
Status DdsV2xLink::Impl::drain(DelayLine<T>& line, T& scratch, const char* take_failure, Take take,
                               Arrival arrival) noexcept {
  for (;;) {
    T* slot = line.acquire();
    T& target = slot != nullptr ? *slot : scratch;
    dds_sample_info_t info{};
    dds_return_t rc = 0;
    const bool got = take(target, info, rc);
    if (!got || !info.valid_data) {
      if (slot != nullptr) line.release(slot);
      if (rc < 0) {
        ++counters.take_failures;
        return {Errc::kIoError, take_failure};
      }
      if (!got) return Status::ok();
      ++counters.invalid_samples;
      continue;
    }
    if (slot == nullptr) {
      ++counters.overflows;
      continue;
    }
    if (const std::optional<platform::TimePoint> due = arrival(*slot)) {
      line.commit(slot, *due);
    } else {
      line.release(slot);
    }
  }
}

Status DdsV2xLink::Impl::drain_bsms() noexcept {
  return drain(
      bsm_in, scratch_bsm, "dds_take (BSM) failed",
      [this](Bsm& m, dds_sample_info_t& info, dds_return_t& rc) { return take_bsm_into(m, info, rc); },
      [this](const Bsm& m) -> std::optional<platform::TimePoint> {
        remember_pose(m.sender, m.pose);
        return clock.now();  // BSM latency is negligible (Section III-A, footnote)
      });
}

Status DdsV2xLink::Impl::drain_features() noexcept {
  return drain(
      features_in, *scratch_features, "dds_take (features) failed",
      [this](FeatureMessage& m, dds_sample_info_t& info, dds_return_t& rc) { return take_features_into(m, info, rc); },
      [this](FeatureMessage& m) -> std::optional<platform::TimePoint> {
        if (m.requester != config.self_id) return std::nullopt;  // the topic carries every pair's features
        if (!config.emulate_channel) return clock.now();
        const MessageFate fate = channel.feature_fate(runtime::v2x::wire_bytes(m), distance_to(m.sender));
        if (!fate.deliver) {
          ++counters.features_dropped;
          return std::nullopt;
        }
        if (fate.replace_with_noise) {
          channel.apply_noise(m);
          ++counters.features_noised;
        }
        return clock.now() + fate.delay;
      });
}

DdsV2xLink::DdsV2xLink(std::unique_ptr<Impl> impl) noexcept : impl_(std::move(impl)) {}
DdsV2xLink::~DdsV2xLink() = default;

platform::Expected<std::unique_ptr<DdsV2xLink>, InitError> DdsV2xLink::create(const DdsLinkConfig& config,
                                                                               const platform::Clock& clock) {
  auto impl = std::make_unique<Impl>(config, clock);
  if (auto opened = impl->open(); !opened) return platform::unexpected(opened.error());
  return std::unique_ptr<DdsV2xLink>(new DdsV2xLink(std::move(impl)));
}

Status DdsV2xLink::publish_bsm(const Bsm& bsm) noexcept {
  s2d_v2x_Bsm s;
  idl::to_idl(bsm, s);
  impl_->has_own_pose = true;
  impl_->own_pose = bsm.pose;
  const dds_return_t rc = dds_write(impl_->bsm_writer, &s);
  if (rc != DDS_RETCODE_OK) {
    ++impl_->counters.write_failures;
    return {rc == DDS_RETCODE_TIMEOUT ? Errc::kCapacityExceeded : Errc::kUnavailable, "dds_write (BSM) failed"};
  }
  ++impl_->counters.bsm_sent;
  return Status::ok();
}

Status DdsV2xLink::publish_features(const FeatureMessage& m) noexcept {
  if (m.channels > runtime::v2x::kMaxFeatureChannels || m.cell_count > runtime::v2x::kMaxFeatureCells) {
    return {Errc::kInvalidArgument, "feature message beyond the IDL bounds"};
  }
  s2d_v2x_FeatureMessage s;
  idl::to_idl(m, s);
  const dds_return_t rc = dds_write(impl_->feature_writer, &s);
  if (rc != DDS_RETCODE_OK) {
    ++impl_->counters.write_failures;
    return {rc == DDS_RETCODE_TIMEOUT ? Errc::kCapacityExceeded : Errc::kUnavailable, "dds_write (features) failed"};
  }
  ++impl_->counters.features_sent;
  return Status::ok();
}

Status DdsV2xLink::poll_bsm(Bsm& out, platform::TimePoint& arrival) noexcept {
  const Status drained = impl_->drain_bsms();
  Bsm* due = impl_->bsm_in.take_due(impl_->clock.now(), arrival);
  if (due == nullptr) return drained.is_ok() ? Status{Errc::kUnavailable, "no BSM due"} : drained;
  runtime::v2x::copy_message(*due, out);
  impl_->bsm_in.release(due);
  ++impl_->counters.bsm_received;
  return Status::ok();
}

Status DdsV2xLink::poll_features(FeatureMessage& out, platform::TimePoint& arrival) noexcept {
  const Status drained = impl_->drain_features();
  FeatureMessage* due = impl_->features_in.take_due(impl_->clock.now(), arrival);
  if (due == nullptr) return drained.is_ok() ? Status{Errc::kUnavailable, "no feature message due"} : drained;
  runtime::v2x::copy_message(*due, out);
  impl_->features_in.release(due);
  ++impl_->counters.features_received;
  return Status::ok();
}

bool DdsV2xLink::wait_for_peers(std::uint32_t n, platform::Duration timeout) noexcept {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  const dds_entity_t writers[] = {impl_->bsm_writer, impl_->feature_writer};
  const dds_entity_t readers[] = {impl_->bsm_reader, impl_->feature_reader};
  while (std::chrono::steady_clock::now() < deadline) {
    bool all = true;
    for (dds_entity_t w : writers) {
      dds_publication_matched_status_t st{};
      all = all && dds_get_publication_matched_status(w, &st) == DDS_RETCODE_OK && st.current_count >= n;
    }
    for (dds_entity_t r : readers) {
      dds_subscription_matched_status_t st{};
      all = all && dds_get_subscription_matched_status(r, &st) == DDS_RETCODE_OK && st.current_count >= n;
    }
    if (all) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

void DdsV2xLink::wait_for_data(platform::Duration timeout) noexcept {
  // The result only says whether something triggered; the caller polls either way.
  (void)dds_waitset_wait(impl_->waitset, nullptr, 0, timeout.count());
}

const DdsCounters& DdsV2xLink::counters() const noexcept { return impl_->counters; }

}  // namespace s2d::drivers::v2x
