#pragma once
// A spinning multi-beam LiDAR (defaults like a Velodyne HDL-64E at 10 Hz) cast against a flat
// ground plane at z = 0 and a set of upright boxes: the actors and static occluders of the
// world. A sweep is instantaneous (no motion smear over the revolution) and writes
// runtime::PointXYZI records in the sensor frame (x forward, y left, z up, origin at the
// sensor), so the runtime's sense path takes them as they are.
//
// All beams of one azimuth step share one horizontal ray, so the footprints are intersected
// with that ray once per step, and each beam then only compares its height along the ray with
// the few boxes the ray crosses. Boxes are culled per step by their angular interval.
//
// A sweep allocates nothing: the Lidar keeps its scratch from create(), the caller owns the
// outputs. One Lidar per thread.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "s2d/platform/status.hpp"
#include "s2d/runtime/point_cloud.hpp"
#include "s2d/sim_harness/geometry.hpp"
#include "s2d/sim_harness/random.hpp"

namespace s2d::sim {

// What a box is made of; it sets the box's reflectivity (LidarSpec::reflectivity).
enum class Material : std::uint8_t {
  kVehicle,     // painted metal and glass (moving or parked)
  kBicycle,     // frame, wheels and rider as one box
  kPedestrian,  // clothing and skin
  kBuilding,    // concrete, brick, render
  kWall,        // walls and fences
  kVegetation,  // hedges and trees: leaves reflect strongly in the near infrared
  kPole,        // metal poles and posts
};
inline constexpr std::size_t kMaterialCount = 7;

// Label of a point on the ground plane (target ids are >= 0).
inline constexpr std::int32_t kGroundId = -1;
// LidarPose::body_id when the sensor is mounted on nothing in the scene.
inline constexpr std::int32_t kNoBody = -1;

struct LidarSpec {
  int beams = 64;
  int azimuth_steps = 1024;          // firings per revolution; step 0 looks along +x, then counter-clockwise
  double elevation_max_deg = 2.0;    // beam 0
  double elevation_min_deg = -24.8;  // the last beam; beams are evenly spaced in between
  double max_range = 100.0;          // metres along the beam
  double min_range = 1.0;            // nearer returns are discarded (but still block the beam)
  double range_noise_sigma = 0.02;   // Gaussian, along the beam
  double dropout_probability = 0.01; // a return lost at random

  // Intensity in [0, 1], fitted to KITTI's HDL-64E scans (docs/architecture.md):
  //   reflectivity x ((1 - w) + w cos(incidence)) / (1 + (range / r_half)^4) + Gaussian noise,
  // clamped and rounded to `intensity_quantum` (KITTI stores 0.01 steps). A return whose
  // received power reflectivity x cos(incidence) / range^2 is below `weak_return_power`
  // (1/m^2) reads 0: with the defaults, asphalt seen from 1.8 m beyond about 29 m.
  double ground_reflectivity = 0.42;  // asphalt
  // By Material: vehicle, bicycle, pedestrian, building, wall, vegetation, pole.
  std::array<double, kMaterialCount> reflectivity = {0.45, 0.35, 0.40, 0.38, 0.42, 0.55, 0.30};
  double intensity_incidence_weight = 0.3;  // w
  double intensity_half_range = 35.0;       // r_half, metres
  double intensity_noise_sigma = 0.06;
  double intensity_quantum = 0.01;          // 0: no rounding
  double weak_return_power = 3e-5;
};

// An upright box the beams can hit.
struct LidarTarget {
  Box3 box;
  std::int32_t id = 0;  // the caller's id (>= 0): the label of its points
  Material material = Material::kVehicle;
};

// Where the sensor is: a plane pose (its x axis is the sensor's forward) and the height of its
// origin above the ground (1.8 m on a car roof, 5 to 6 m on a roadside pole).
struct LidarPose {
  Pose2 pose;
  double height = 1.8;
  std::int32_t body_id = kNoBody;  // the target carrying the sensor: its rays pass through it
};

// Caller-owned outputs of a sweep.
struct LidarOutput {
  std::span<runtime::PointXYZI> points;  // filled from the start, in firing order (step, then beam)
  std::span<std::int32_t> labels;        // empty, or at least points.size(): per point the target id or kGroundId
  std::span<std::uint32_t> hits;         // empty, or one per target (same order): its points in `points`
};

struct SweepStats {
  std::size_t points = 0;     // written to LidarOutput::points
  std::size_t ground = 0;     // of them, on the ground plane
  std::size_t dropped = 0;    // returns lost to random dropout
  std::size_t too_close = 0;  // returns nearer than min_range
  std::size_t truncated = 0;  // returns that did not fit into LidarOutput::points
};

// Azimuth steps [begin, end) of one revolution; end < 0 means up to the last step.
struct ColumnRange {
  int begin = 0;
  int end = -1;
};

class Lidar {
 public:
  // The scratch for `max_targets` boxes is taken here. Fails on a spec out of range.
  [[nodiscard]] static platform::Expected<Lidar, platform::InitError> create(const LidarSpec& spec,
                                                                           std::size_t max_targets);

  [[nodiscard]] const LidarSpec& spec() const noexcept { return spec_; }
  [[nodiscard]] std::size_t max_targets() const noexcept { return prepared_.size(); }
  // A point buffer of this size never truncates: one return per beam and step at most.
  [[nodiscard]] std::size_t max_points() const noexcept { return beam_tan_.size() * column_cos_.size(); }
  [[nodiscard]] double elevation(int beam) const noexcept;  // radians
  [[nodiscard]] double azimuth(int column) const noexcept;  // radians, sensor frame

  // One sweep (or the columns `columns` of it). The noise (range, dropout, intensity) of a
  // column depends only on `noise` and the column's own returns, so the same scene, pose and
  // noise stream give identical points, and a sweep done in column parts equals the sweep done
  // whole. Give every sweep a stream of its own, e.g. rng.stream("lidar/ego").stream(frame);
  // `noise` is not advanced.
  // Errors: kCapacityExceeded (more targets than max_targets()), kInvalidArgument (a pose or
  // box that is not finite, a box of no size, a negative id, output spans of the wrong size,
  // a bad column range). On error nothing is written.
  [[nodiscard]] platform::Expected<SweepStats> sweep(std::span<const LidarTarget> targets, const LidarPose& pose,
                                                     const Rng& noise, const LidarOutput& out,
                                                     ColumnRange columns = {}) noexcept;

 private:
  // A target in the sensor frame, ready for the per-column ray test.
  struct Prepared {
    double ox = 0.0, oy = 0.0;      // the sensor in the box frame
    double cos_yaw = 1.0, sin_yaw = 0.0;  // box heading relative to the sensor
    double half_length = 0.0, half_width = 0.0;
    double z_lo = 0.0, z_hi = 0.0;  // bottom and top relative to the sensor
    double reflectivity = 0.0;
    std::int32_t target = 0;        // index into the targets of the sweep
    std::int32_t id = 0;            // the target's id, for the labels
  };
  // The azimuth steps a target can be hit in, [first, last], not wrapping.
  struct Interval {
    int first = 0;
    int last = 0;
    std::int32_t prepared = 0;
  };
  // A box the horizontal ray of a column crosses, from t_in to t_out (horizontal metres).
  struct Candidate {
    double t_in = 0.0, t_out = 0.0;
    double side_cos = 0.0;  // horizontal cosine between the ray and the normal of the entry face
    const Prepared* box = nullptr;
  };
  // What the beam of one column found.
  struct Hit {
    double t = 0.0;              // horizontal distance
    double cos_incidence = 0.0;
    const Prepared* box = nullptr;  // null: the ground
    bool found = false;
  };

  Lidar() = default;
  [[nodiscard]] platform::Status check(std::span<const LidarTarget> targets, const LidarPose& pose,
                                       const LidarOutput& out, ColumnRange columns) const noexcept;
  void prepare(std::span<const LidarTarget> targets, const LidarPose& pose) noexcept;
  void add_interval(const Prepared& p, std::int32_t index) noexcept;
  void advance_active(int column, std::size_t& next_interval) noexcept;
  void collect_candidates(int column) noexcept;
  [[nodiscard]] Hit cast_beam(int beam) const noexcept;
  [[nodiscard]] double intensity(double reflectivity, double cos_incidence, double range, double noise) const noexcept;
  void emit_column(int column, Rng& rng, const LidarOutput& out, SweepStats& stats) noexcept;

  LidarSpec spec_;
  std::vector<double> beam_tan_, beam_cos_, beam_sin_;  // per beam
  std::vector<double> beam_sec_;                        // 1 / cos: horizontal distance to range
  std::vector<double> beam_limit_;                      // max_range as horizontal distance, per beam
  std::vector<double> column_cos_, column_sin_;         // per azimuth step
  double reach_ = 0.0;                                  // the farthest horizontal distance of any beam
  double per_half_range_ = 0.0, per_quantum_ = 0.0;     // reciprocals: no division per return

  // Per-sweep state, sized at create().
  double height_ = 0.0;
  std::vector<double> ground_t_;  // horizontal distance to the ground per beam (infinite upwards)
  std::vector<Prepared> prepared_;
  std::size_t prepared_count_ = 0;
  std::vector<Interval> intervals_;
  std::size_t interval_count_ = 0;
  std::vector<std::int32_t> active_;  // intervals covering the current column
  std::size_t active_count_ = 0;
  std::vector<Candidate> candidates_;
  std::size_t candidate_count_ = 0;
};

}  // namespace s2d::sim
