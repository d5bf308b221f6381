#pragma once
// The paper's channel model (Section III-A, "Latency Model", and the table "Mainly used
// parameters"). One implementation drives the lockstep link and the receive-side emulator
// of the DDS link, so "under latency" means the same thing in SIL and between processes.
//
//   overall tau = extraction + asynchrony + transmission + decision + queueing   (Eq. 5)
//   transmission = propagation + network                                        (Eq. 3)
//   DSRC propagation = size / (b log2(1 + 10^(0.1 (p_tx - PL - p_noise))))       (Eq. 4)
//   PL = 28 + 22 log10(d) + 20 log10(f_c)          (3GPP TR 38.901; d in m, f_c in GHz)
//   DSRC network = 0; C-V2X transmission fixed (0..600 ms), all of it network time.
// Jitter is an extra zero-mean Gaussian shift of the receive time (Section V-A: "jitter
// shifts the receive timestamp ... earlier or later").

#include <cstddef>
#include <cstdint>

#include "s2d/platform/clock.hpp"
#include "s2d/platform/random.hpp"

namespace s2d::runtime::v2x {

enum class LinkModel : std::uint8_t { kDsrc, kCv2x };
// What a lost feature message becomes: the paper replaces it with Gaussian noise; kDrop
// removes it instead.
enum class LossMode : std::uint8_t { kGaussianNoise, kDrop };
// kPaper draws extraction and decision times from the table; kMeasured takes the runtime's
// own stage times, which then elapse for real and are not added again by an emulator.
enum class StageTimes : std::uint8_t { kPaper, kMeasured };

struct UniformMs {
  double lo = 0.0;
  double hi = 0.0;
  [[nodiscard]] constexpr double mean() const noexcept { return 0.5 * (lo + hi); }
};

struct ChannelParams {
  LinkModel model = LinkModel::kDsrc;
  double bandwidth_mhz = 20.0;    // b per agent, 1..20 MHz
  std::uint32_t neighbours = 1;   // communicable neighbours sharing b equally (>= 1)
  double tx_power_dbm = 23.0;
  double carrier_ghz = 5.9;
  UniformMs noise_dbm{-110.0, -95.0};
  double cv2x_latency_ms = 100.0;  // fixed C-V2X transmission latency, 0..600 ms
  UniformMs extraction_ms{40.0, 50.0};
  UniformMs asynchrony_ms{-100.0, 100.0};
  UniformMs decision_ms{20.0, 30.0};
  UniformMs queueing_ms{0.0, 50.0};
  double jitter_sigma_ms = 0.0;
  double loss_probability = 0.05;
  LossMode loss_mode = LossMode::kGaussianNoise;
  float noise_feature_sigma = 1.0F;  // std-dev of the replacement features, feature units
  StageTimes stage_times = StageTimes::kPaper;
  platform::Duration cycle = std::chrono::milliseconds(100);  // synchronisation interval
  platform::Duration slot = std::chrono::milliseconds(50);    // SCHI = CCHI
};

// Every term of one message's latency, in milliseconds, and the DSRC link budget behind it.
struct LatencyTerms {
  double extraction_ms = 0.0;
  double asynchrony_ms = 0.0;
  double propagation_ms = 0.0;
  double network_ms = 0.0;
  double transmission_ms = 0.0;
  double decision_ms = 0.0;
  double queueing_ms = 0.0;
  double jitter_ms = 0.0;
  double overall_ms = 0.0;  // the sum; may be negative under asynchrony (arrives "early")
  double bandwidth_per_agent_mhz = 0.0;
  double path_loss_db = 0.0;
  double noise_dbm = 0.0;
  double snr_db = 0.0;
  double spectral_efficiency = 0.0;  // log2(1 + SNR), bit/s/Hz
};

// The channel's draws come from the platform's deterministic Rng: the same seed gives the
// same channel in every run and on every machine.
using ChannelRng = platform::Rng;

// A draw from U(lo, hi) in milliseconds.
[[nodiscard]] inline double draw(ChannelRng& rng, UniformMs range) noexcept { return rng.uniform(range.lo, range.hi); }

[[nodiscard]] double path_loss_db(double distance_m, double carrier_ghz) noexcept;
// Eq. 4 in milliseconds; bandwidth in Hz.
[[nodiscard]] double dsrc_propagation_ms(std::size_t bytes, double bandwidth_hz, double tx_power_dbm,
                                         double path_loss, double noise_dbm) noexcept;
[[nodiscard]] double bandwidth_per_agent_hz(const ChannelParams& params) noexcept;

// The constraint |M_ji| <= b_ji x Delta (problem formulation, Eq. 7): b_ji in Hz times the
// 50 ms slot, read as bits, so bytes = b_ji * slot / 8.
[[nodiscard]] std::size_t slot_byte_budget(const ChannelParams& params) noexcept;

// Terms for a message of `bytes` over `distance_m`, the random ones drawn from `rng`
// (noise too, unless fixed_noise_dbm is given). `measured_*` replace the table's draws when
// params.stage_times is kMeasured.
struct MessageContext {
  std::size_t bytes = 0;
  double distance_m = 1.0;
  const double* fixed_noise_dbm = nullptr;
  double measured_extraction_ms = 0.0;
  double measured_decision_ms = 0.0;
};
[[nodiscard]] LatencyTerms sample_latency(const ChannelParams& params, const MessageContext& message,
                                          ChannelRng& rng) noexcept;
// The same with every random term at its mean: what a sender can know in advance.
[[nodiscard]] LatencyTerms expected_latency(const ChannelParams& params, const MessageContext& message) noexcept;

// How long an emulator holds a message after it was published: the overall latency minus
// the terms that already elapse for real (extraction and decision under kMeasured), and
// never negative (nothing arrives before it was sent).
[[nodiscard]] platform::Duration emulated_delay(const LatencyTerms& terms, const ChannelParams& params) noexcept;

// n = floor(tau_est / 100 ms) (Section IV-A, "Iterative Prediction"), clamped to
// [0, max_steps].
[[nodiscard]] std::uint8_t prediction_steps(double estimate_ms, const ChannelParams& params,
                                            std::uint8_t max_steps) noexcept;

[[nodiscard]] const char* link_model_name(LinkModel model) noexcept;

}  // namespace s2d::runtime::v2x
