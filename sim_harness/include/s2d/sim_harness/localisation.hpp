#pragma once
// Localisation: each agent's pose as its GNSS/INS would report it. The world keeps the true
// pose for metrics and ground truth; what an agent publishes (BSM) and uses to bring a
// supporter's features into its own frame is the reported one.
//
// Noise model of the paper (select2drive.tex, positioning-noise experiments): position
// Gaussian with standard deviation sigma_p metres per axis; yaw von Mises with concentration
// kappa = (180 / (pi sigma_r))^2, sigma_r in degrees, which for small sigma_r is a normal of
// standard deviation sigma_r degrees. Like OpenCOOD's pose noise (opencood/utils/pose_utils.py,
// generate_noise: x, y and yaw only), the noise is on x, y and yaw; z is not perturbed
// (the world is planar, poses are Pose2). Draws are independent per report, as there.

#include <cstdint>

#include "s2d/sim_harness/geometry.hpp"
#include "s2d/sim_harness/random.hpp"

namespace s2d::sim {

struct LocalisationNoise {
  double sigma_p_m = 0.0;    // per axis, metres; 0 = exact
  double sigma_r_deg = 0.0;  // yaw, degrees; 0 = exact
};

// kappa = (180 / (pi sigma_r))^2; +infinity for sigma_r = 0 (no noise).
[[nodiscard]] double von_mises_kappa(double sigma_r_deg) noexcept;

class Localiser {
 public:
  // The agent's streams are root.stream("localisation").stream(agent_id), split further into
  // position and yaw streams, so that turning one noise on or off, or adding an agent,
  // leaves every other draw unchanged. Negative or non-finite sigmas are treated as 0.
  Localiser(const Rng& root, std::uint64_t agent_id, LocalisationNoise noise) noexcept;

  // The reported pose for this true pose; yaw wrapped into (-pi, pi].
  [[nodiscard]] Pose2 report(const Pose2& truth) noexcept;

  [[nodiscard]] const LocalisationNoise& noise() const noexcept { return noise_; }

 private:
  LocalisationNoise noise_;
  double kappa_;
  Rng position_;
  Rng yaw_;
};

}  // namespace s2d::sim
