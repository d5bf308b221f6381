#include "s2d/runtime/v2x/latency_estimator.hpp"

#include <cmath>

namespace s2d::runtime::v2x {

namespace {

double distance_m(const Pose2D& a, const Pose2D& b) noexcept { return std::hypot(a.x_m - b.x_m, a.y_m - b.y_m); }

// Signed phase of `t_ns` against `reference_ns` on a period, in [-T/2, T/2).
double wrapped_phase_ms(std::int64_t t_ns, std::int64_t reference_ns, std::int64_t period_ns) noexcept {
  // Reduced before the difference, so stamps anywhere in the int64 range cannot overflow it.
  std::int64_t d = (t_ns % period_ns - reference_ns % period_ns) % period_ns;
  if (d < 0) d += period_ns;
  if (d >= period_ns / 2) d -= period_ns;
  return static_cast<double>(d) * 1e-6;
}

}  // namespace

const LatencyEstimator::Peer* LatencyEstimator::find(std::uint32_t id) const noexcept {
  for (const Peer& p : peers_) {
    if (p.used && p.id == id) return &p;
  }
  return nullptr;
}

LatencyEstimator::Peer* LatencyEstimator::slot_for(std::uint32_t id) noexcept {
  Peer* oldest = &peers_[0];
  for (Peer& p : peers_) {
    if (p.used && p.id == id) return &p;
    if (!p.used) return &p;
    if (p.generation_ns < oldest->generation_ns) oldest = &p;
  }
  // Table full: the peer heard from longest ago makes room.
  return oldest;
}

void LatencyEstimator::observe(const Bsm& bsm, platform::TimePoint arrival) noexcept {
  Peer& p = *slot_for(bsm.sender);
  const std::int64_t age_ns = platform::saturating_sub_ns(arrival.time_since_epoch().count(), bsm.generation_ns);
  const bool synchronised = age_ns >= -params_.max_clock_skew.count() && age_ns <= params_.bsm_lifespan.count();
  if (!synchronised) ++unsynchronised_;
  p = Peer{true, synchronised, bsm.sender, bsm.generation_ns, bsm.pose};
}

LatencyEstimate LatencyEstimator::estimate(std::uint32_t requester, const Pose2D& own_pose,
                                           platform::TimePoint cycle_start, std::size_t bytes,
                                           double measured_extraction_ms) const noexcept {
  LatencyEstimate out;
  const Peer* peer = find(requester);
  MessageContext message;
  message.bytes = bytes;
  message.distance_m = peer ? distance_m(own_pose, peer->pose) : 1.0;
  message.measured_extraction_ms = measured_extraction_ms;
  message.measured_decision_ms = params_.channel.decision_ms.mean();  // the requester's, unknown here
  out.terms = expected_latency(params_.channel, message);
  out.known_requester = peer != nullptr;
  out.clock_synchronised = peer == nullptr || peer->synchronised;
  if (peer != nullptr && peer->synchronised) {
    out.terms.asynchrony_ms =
        wrapped_phase_ms(peer->generation_ns, cycle_start.time_since_epoch().count(), params_.channel.cycle.count());
  }
  const LatencyTerms& t = out.terms;
  out.terms.overall_ms = t.extraction_ms + t.asynchrony_ms + t.transmission_ms + t.decision_ms + t.queueing_ms;
  out.estimate_ms = out.terms.overall_ms;
  out.steps = prediction_steps(out.estimate_ms, params_.channel, kMaxSteps);
  return out;
}

}  // namespace s2d::runtime::v2x
