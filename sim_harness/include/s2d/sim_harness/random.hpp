#pragma once
// The simulation's randomness is the platform's deterministic Rng (s2d/platform/random.hpp),
// shared with the V2X channel model; the harness names it in its own namespace.

#include "s2d/platform/random.hpp"

namespace s2d::sim {

using platform::Rng;

}  // namespace s2d::sim
