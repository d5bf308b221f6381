#include "s2d/platform/random.hpp"

#include <cmath>
#include <numbers>

namespace s2d::platform {

namespace {

// SplitMix64 (Steele, Lea, Flood 2014): seeds the xoshiro state and mixes stream names.
std::uint64_t splitmix64(std::uint64_t& x) noexcept {
  std::uint64_t z = (x += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

constexpr std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }

// FNV-1a of a stream name, so streams are named in code rather than numbered.
std::uint64_t hash_name(std::string_view name) noexcept {
  std::uint64_t h = 0xCBF29CE484222325ULL;
  for (char c : name) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001B3ULL;
  }
  return h;
}

}  // namespace

Rng::Rng(std::uint64_t seed) noexcept {
  for (std::uint64_t& s : state_) s = splitmix64(seed);
}

Rng Rng::stream(std::uint64_t index) const noexcept {
  // Mix the parent's state with the index; the child is a fresh xoshiro seeded from it.
  std::uint64_t mix = state_[0] ^ rotl(state_[1], 17) ^ rotl(state_[2], 31) ^ rotl(state_[3], 47) ^
                      (index * 0xD1B54A32D192ED03ULL);
  Rng child;
  for (std::uint64_t& s : child.state_) s = splitmix64(mix);
  return child;
}

Rng Rng::stream(std::string_view name) const noexcept { return stream(hash_name(name)); }

std::uint64_t Rng::next() noexcept {
  // xoshiro256** (Blackman & Vigna 2018).
  const std::uint64_t result = rotl(state_[1] * 5, 7) * 9;
  const std::uint64_t t = state_[1] << 17;
  state_[2] ^= state_[0];
  state_[3] ^= state_[1];
  state_[1] ^= state_[2];
  state_[0] ^= state_[3];
  state_[2] ^= t;
  state_[3] = rotl(state_[3], 45);
  return result;
}

double Rng::uniform() noexcept { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

double Rng::uniform(double lo, double hi) noexcept { return lo + (hi - lo) * uniform(); }

int Rng::integer(int lo, int hi) noexcept {
  const auto span = static_cast<std::uint64_t>(static_cast<std::int64_t>(hi) - lo) + 1;
  // Rejection of the top partial bucket keeps every value equally likely.
  const std::uint64_t limit = UINT64_MAX - UINT64_MAX % span;
  std::uint64_t r = next();
  while (r >= limit) r = next();
  return static_cast<int>(static_cast<std::int64_t>(lo) + static_cast<std::int64_t>(r % span));
}

bool Rng::bernoulli(double p) noexcept { return uniform() < p; }

double Rng::normal(double mean, double sigma) noexcept {
  // 1 - u is in (0, 1], so the logarithm is finite.
  const double u1 = 1.0 - uniform();
  const double u2 = uniform();
  return mean + sigma * std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

double Rng::von_mises(double mu, double kappa) noexcept {
  if (!(kappa > 1e-8)) return mu + uniform(-std::numbers::pi, std::numbers::pi);
  // Best & Fisher (1979), as in Devroye, "Non-Uniform Random Variate Generation", IX.6.
  const double tau = 1.0 + std::sqrt(1.0 + 4.0 * kappa * kappa);
  const double rho = (tau - std::sqrt(2.0 * tau)) / (2.0 * kappa);
  const double r = (1.0 + rho * rho) / (2.0 * rho);
  for (;;) {
    const double u1 = uniform(), u2 = uniform(), u3 = uniform();
    const double z = std::cos(std::numbers::pi * u1);
    const double f = (1.0 + r * z) / (r + z);
    const double c = kappa * (r - f);
    if (c * (2.0 - c) - u2 > 0.0 || std::log(c / u2) + 1.0 - c >= 0.0) {
      const double theta = u3 > 0.5 ? std::acos(f) : -std::acos(f);
      return std::remainder(mu + theta, 2.0 * std::numbers::pi);
    }
  }
}

}  // namespace s2d::platform
