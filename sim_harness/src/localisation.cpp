#include "s2d/sim_harness/localisation.hpp"

#include <cmath>
#include <limits>
#include <numbers>

namespace s2d::sim {

namespace {

double sanitise(double sigma) noexcept { return std::isfinite(sigma) && sigma > 0.0 ? sigma : 0.0; }

LocalisationNoise sanitise(LocalisationNoise n) noexcept {
  return {sanitise(n.sigma_p_m), sanitise(n.sigma_r_deg)};
}

}  // namespace

double von_mises_kappa(double sigma_r_deg) noexcept {
  if (!(sigma_r_deg > 0.0)) return std::numeric_limits<double>::infinity();
  const double r = 180.0 / (std::numbers::pi * sigma_r_deg);
  return r * r;
}

Localiser::Localiser(const Rng& root, std::uint64_t agent_id, LocalisationNoise noise) noexcept
    : noise_(sanitise(noise)),
      kappa_(von_mises_kappa(noise_.sigma_r_deg)),
      position_(root.stream("localisation").stream(agent_id).stream("position")),
      yaw_(root.stream("localisation").stream(agent_id).stream("yaw")) {}

Pose2 Localiser::report(const Pose2& truth) noexcept {
  Pose2 out = truth;
  if (noise_.sigma_p_m > 0.0) {
    out.x += position_.normal(0.0, noise_.sigma_p_m);
    out.y += position_.normal(0.0, noise_.sigma_p_m);
  }
  // The sampler wraps mu + theta itself; mu = the true yaw keeps that one operation.
  out.yaw = noise_.sigma_r_deg > 0.0 ? wrap_angle(yaw_.von_mises(truth.yaw, kappa_)) : wrap_angle(truth.yaw);
  return out;
}

}  // namespace s2d::sim
