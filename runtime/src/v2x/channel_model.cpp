#include "s2d/runtime/v2x/channel_model.hpp"

#include <algorithm>
#include <cmath>

namespace s2d::runtime::v2x {

namespace {

// log10 of a distance below 1 m would make the path loss fall under the 1 m value and
// the rate grow without bound: two agents are never closer than that.
constexpr double kMinDistanceM = 1.0;

void fill_transmission(const ChannelParams& params, const MessageContext& message, double noise_dbm,
                       LatencyTerms& t) noexcept {
  t.bandwidth_per_agent_mhz = bandwidth_per_agent_hz(params) * 1e-6;
  if (params.model == LinkModel::kCv2x) {
    // The table gives only the sum propagation + network for C-V2X; multicast makes the
    // propagation part small (Section III-A), so all of it is booked as network time.
    t.propagation_ms = 0.0;
    t.network_ms = params.cv2x_latency_ms;
  } else {
    t.noise_dbm = noise_dbm;
    t.path_loss_db = path_loss_db(message.distance_m, params.carrier_ghz);
    t.snr_db = params.tx_power_dbm - t.path_loss_db - noise_dbm;
    t.spectral_efficiency = std::log2(1.0 + std::pow(10.0, 0.1 * t.snr_db));
    t.propagation_ms = dsrc_propagation_ms(message.bytes, bandwidth_per_agent_hz(params), params.tx_power_dbm,
                                           t.path_loss_db, noise_dbm);
    t.network_ms = 0.0;
  }
  t.transmission_ms = t.propagation_ms + t.network_ms;
}

void sum(LatencyTerms& t) noexcept {
  t.overall_ms = t.extraction_ms + t.asynchrony_ms + t.transmission_ms + t.decision_ms + t.queueing_ms + t.jitter_ms;
}

}  // namespace

double path_loss_db(double distance_m, double carrier_ghz) noexcept {
  return 28.0 + 22.0 * std::log10(std::max(distance_m, kMinDistanceM)) + 20.0 * std::log10(carrier_ghz);
}

double dsrc_propagation_ms(std::size_t bytes, double bandwidth_hz, double tx_power_dbm, double path_loss,
                           double noise_dbm) noexcept {
  const double rate_bps = bandwidth_hz * std::log2(1.0 + std::pow(10.0, 0.1 * (tx_power_dbm - path_loss - noise_dbm)));
  return static_cast<double>(bytes) * 8.0 / rate_bps * 1e3;
}

double bandwidth_per_agent_hz(const ChannelParams& params) noexcept {
  return params.bandwidth_mhz * 1e6 / static_cast<double>(std::max<std::uint32_t>(params.neighbours, 1));
}

std::size_t slot_byte_budget(const ChannelParams& params) noexcept {
  const double seconds = static_cast<double>(params.slot.count()) * 1e-9;
  return static_cast<std::size_t>(bandwidth_per_agent_hz(params) * seconds / 8.0);
}

LatencyTerms sample_latency(const ChannelParams& params, const MessageContext& message, ChannelRng& rng) noexcept {
  LatencyTerms t;
  // Drawn in a fixed order, whatever the mode, so that one seed gives one sequence.
  const double extraction = draw(rng, params.extraction_ms);
  const double decision = draw(rng, params.decision_ms);
  t.asynchrony_ms = draw(rng, params.asynchrony_ms);
  t.queueing_ms = draw(rng, params.queueing_ms);
  const double noise = draw(rng, params.noise_dbm);
  const double jitter = rng.normal();
  t.jitter_ms = params.jitter_sigma_ms * jitter;
  const bool measured = params.stage_times == StageTimes::kMeasured;
  t.extraction_ms = measured ? message.measured_extraction_ms : extraction;
  t.decision_ms = measured ? message.measured_decision_ms : decision;
  fill_transmission(params, message, message.fixed_noise_dbm ? *message.fixed_noise_dbm : noise, t);
  sum(t);
  return t;
}

LatencyTerms expected_latency(const ChannelParams& params, const MessageContext& message) noexcept {
  LatencyTerms t;
  const bool measured = params.stage_times == StageTimes::kMeasured;
  t.extraction_ms = measured ? message.measured_extraction_ms : params.extraction_ms.mean();
  t.decision_ms = measured ? message.measured_decision_ms : params.decision_ms.mean();
  t.asynchrony_ms = params.asynchrony_ms.mean();
  t.queueing_ms = params.queueing_ms.mean();
  fill_transmission(params, message, message.fixed_noise_dbm ? *message.fixed_noise_dbm : params.noise_dbm.mean(), t);
  sum(t);
  return t;
}

platform::Duration emulated_delay(const LatencyTerms& terms, const ChannelParams& params) noexcept {
  double ms = terms.overall_ms;
  if (params.stage_times == StageTimes::kMeasured) ms -= terms.extraction_ms + terms.decision_ms;
  ms = std::max(ms, 0.0);
  return platform::Duration{static_cast<std::int64_t>(std::llround(ms * 1e6))};
}

std::uint8_t prediction_steps(double estimate_ms, const ChannelParams& params, std::uint8_t max_steps) noexcept {
  const double cycle_ms = platform::to_ms(params.cycle);
  if (!(estimate_ms > 0.0) || !(cycle_ms > 0.0)) return 0;
  const double n = std::floor(estimate_ms / cycle_ms);
  return n >= max_steps ? max_steps : static_cast<std::uint8_t>(n);
}

const char* link_model_name(LinkModel model) noexcept { return model == LinkModel::kCv2x ? "cv2x" : "dsrc"; }

}  // namespace s2d::runtime::v2x
