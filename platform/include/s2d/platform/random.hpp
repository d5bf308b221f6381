#pragma once
// Deterministic randomness. Every random choice of the simulation and of the V2X channel
// model draws from an Rng made from one seed, through named sub-streams, so the same seed
// gives the same world, sensor noise, traffic and channel draws bit for bit on any machine
// and standard library: the distributions are implemented here (std:: distributions are
// implementation-defined).

#include <cstdint>
#include <string_view>

namespace s2d::platform {

class Rng {
 public:
  explicit Rng(std::uint64_t seed) noexcept;

  // An independent stream for one purpose ("lidar/ego", "traffic"): the same (seed,
  // name) always gives the same stream, and adding a stream does not disturb the others.
  [[nodiscard]] Rng stream(std::string_view name) const noexcept;
  [[nodiscard]] Rng stream(std::uint64_t index) const noexcept;

  std::uint64_t next() noexcept;                 // xoshiro256**
  double uniform() noexcept;                     // [0, 1), 53 bits
  double uniform(double lo, double hi) noexcept; // [lo, hi)
  int integer(int lo, int hi) noexcept;          // [lo, hi], unbiased
  bool bernoulli(double p) noexcept;
  double normal(double mean = 0.0, double sigma = 1.0) noexcept;  // Box-Muller, one value per call
  // Von Mises on the circle (Best & Fisher 1979), mean mu, concentration kappa (> 0); the
  // yaw noise of the paper: kappa = (180 / (pi sigma_deg))^2.
  double von_mises(double mu, double kappa) noexcept;

 private:
  Rng() = default;
  std::uint64_t state_[4] = {};
};

}  // namespace s2d::platform
