#include "s2d/sim_harness/actors.hpp"

namespace s2d::sim {

std::string_view to_string(ActorClass c) noexcept {
  switch (c) {
    case ActorClass::kVehicle: return "vehicle";
    case ActorClass::kBicycle: return "bicycle";
    case ActorClass::kPedestrian: return "pedestrian";
  }
  return "unknown";
}

Material material_of(ActorClass c) noexcept {
  switch (c) {
    case ActorClass::kVehicle: return Material::kVehicle;
    case ActorClass::kBicycle: return Material::kBicycle;
    case ActorClass::kPedestrian: return Material::kPedestrian;
  }
  return Material::kVehicle;
}

CollisionKind collision_kind_of(ActorClass c) noexcept {
  return c == ActorClass::kPedestrian ? CollisionKind::kPedestrian : CollisionKind::kVehicle;
}

BodySize sample_size(ActorClass c, Rng& rng, VehicleBody body) noexcept {
  switch (c) {
    case ActorClass::kVehicle: {
      // Cars: from a small hatchback (4.0 x 1.70 x 1.45 m) to a mid-size SUV (4.9 x 1.95 x
      // 1.70 m), the spread of CARLA's vehicle blueprints that V2Xverse spawns. Vans: a
      // Sprinter-class panel van (5.9-7.0 x 2.0-2.1 x 2.4-2.8 m). One in eight is a van, so a
      // queue of cars now and then hides what is ahead of it.
      const bool van = body == VehicleBody::kVan || (body == VehicleBody::kAny && rng.bernoulli(0.125));
      if (van) return {rng.uniform(5.9, 7.0), rng.uniform(2.0, 2.1), rng.uniform(2.4, 2.8)};
      return {rng.uniform(4.0, 4.9), rng.uniform(1.70, 1.95), rng.uniform(1.42, 1.70)};
    }
    case ActorClass::kBicycle:
      // Bicycle and rider as one box: 1.7-1.9 m wheelbase-plus-wheels, 0.6-0.75 m across the
      // handlebar, 1.6-1.85 m to the rider's head (CARLA's bicycle blueprints: 1.5-1.9 m).
      return {rng.uniform(1.7, 1.9), rng.uniform(0.6, 0.75), rng.uniform(1.6, 1.85)};
    case ActorClass::kPedestrian: {
      // Adults 1.55-1.90 m tall with a 0.45-0.6 m shoulder width and 0.3-0.45 m depth (body
      // plus the swing of arms and legs); one in eight a child, 1.1-1.4 m.
      if (rng.bernoulli(0.125)) return {rng.uniform(0.3, 0.4), rng.uniform(0.35, 0.45), rng.uniform(1.1, 1.4)};
      return {rng.uniform(0.3, 0.45), rng.uniform(0.45, 0.6), rng.uniform(1.55, 1.9)};
    }
  }
  return {};
}

}  // namespace s2d::sim
