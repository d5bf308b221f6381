#include "s2d/drivers/v2x/lockstep_link.hpp"

#include <cmath>

namespace s2d::drivers::v2x {

using platform::Errc;
using platform::Status;
using runtime::v2x::Bsm;
using runtime::v2x::FeatureMessage;

namespace {

// Distinct, reproducible stream per receiver.
std::uint64_t receiver_seed(std::uint64_t seed, std::uint32_t id) noexcept {
  return seed ^ (0x9E3779B97F4A7C15ULL * (std::uint64_t{id} + 1));
}

}  // namespace

LockstepMedium::Endpoint::Endpoint(LockstepMedium& medium, std::uint32_t id, const Config& config)
    : medium_(medium),
      id_(id),
      channel_(config.channel, receiver_seed(config.seed, id)),
      bsm_in_(config.bsm_slots),
      features_in_(config.feature_slots) {}

LockstepMedium::LockstepMedium(const platform::Clock& clock, const std::vector<std::uint32_t>& agent_ids,
                               const Config& config)
    : clock_(clock) {
  endpoints_.reserve(agent_ids.size());
  for (std::uint32_t id : agent_ids) endpoints_.emplace_back(new Endpoint(*this, id, config));
}

LockstepMedium::Endpoint* LockstepMedium::endpoint(std::uint32_t agent_id) noexcept {
  for (auto& e : endpoints_) {
    if (e->id_ == agent_id) return e.get();
  }
  return nullptr;
}

double LockstepMedium::distance_m(const Endpoint& a, const Endpoint& b) const noexcept {
  if (!a.has_pose_ || !b.has_pose_) return 1.0;
  return std::hypot(a.pose_.x_m - b.pose_.x_m, a.pose_.y_m - b.pose_.y_m);
}

Status LockstepMedium::Endpoint::publish_bsm(const Bsm& bsm) noexcept {
  has_pose_ = true;
  pose_ = bsm.pose;
  ++counters_.bsm_sent;
  const platform::TimePoint now = medium_.clock_.now();
  Status result = Status::ok();
  for (auto& other : medium_.endpoints_) {
    if (other.get() == this) continue;
    Bsm* slot = other->bsm_in_.acquire();
    if (slot == nullptr) {
      ++other->counters_.overflows;
      result = {Errc::kCapacityExceeded, "a receiver's BSM queue is full"};
      continue;
    }
    runtime::v2x::copy_message(bsm, *slot);
    other->bsm_in_.commit(slot, now);
  }
  return result;
}

Status LockstepMedium::Endpoint::publish_features(const FeatureMessage& message) noexcept {
  ++counters_.features_sent;
  Endpoint* to = medium_.endpoint(message.requester);
  if (to == nullptr || to == this) {
    ++counters_.unknown_requester;
    return {Errc::kNotFound, "requester not on the medium"};
  }
  const MessageFate fate = to->channel_.feature_fate(runtime::v2x::wire_bytes(message), medium_.distance_m(*this, *to));
  if (!fate.deliver) {
    ++to->counters_.features_dropped;
    return Status::ok();  // lost in the air: the sender cannot know
  }
  FeatureMessage* slot = to->features_in_.acquire();
  if (slot == nullptr) {
    ++to->counters_.overflows;
    return {Errc::kCapacityExceeded, "the requester's feature queue is full"};
  }
  runtime::v2x::copy_message(message, *slot);
  if (fate.replace_with_noise) {
    to->channel_.apply_noise(*slot);
    ++to->counters_.features_noised;
  }
  to->features_in_.commit(slot, medium_.clock_.now() + fate.delay);
  return Status::ok();
}

Status LockstepMedium::Endpoint::poll_bsm(Bsm& out, platform::TimePoint& arrival) noexcept {
  Bsm* due = bsm_in_.take_due(medium_.clock_.now(), arrival);
  if (due == nullptr) return {Errc::kUnavailable, "no BSM due"};
  runtime::v2x::copy_message(*due, out);
  bsm_in_.release(due);
  ++counters_.bsm_received;
  return Status::ok();
}

Status LockstepMedium::Endpoint::poll_features(FeatureMessage& out, platform::TimePoint& arrival) noexcept {
  FeatureMessage* due = features_in_.take_due(medium_.clock_.now(), arrival);
  if (due == nullptr) return {Errc::kUnavailable, "no feature message due"};
  runtime::v2x::copy_message(*due, out);
  features_in_.release(due);
  ++counters_.features_received;
  return Status::ok();
}

}  // namespace s2d::drivers::v2x
