#include "s2d/sim_harness/lidar.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

namespace s2d::sim {

namespace {

using platform::Errc;
using platform::Status;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kDeg = std::numbers::pi / 180.0;
// Target indices are int32 in the scratch.
constexpr std::size_t kMaxTargets = std::size_t{1} << 24;

bool finite(double v) noexcept { return std::isfinite(v); }

// Two standard normals (Marsaglia's polar method): one logarithm and no trigonometry for
// both values, where Rng::normal spends a logarithm and a cosine on each. The noise of every
// return is drawn, so this is a large share of a sweep.
struct NormalPair {
  double a, b;
};
NormalPair normal_pair(Rng& rng) noexcept {
  for (;;) {
    const double u = rng.uniform(-1.0, 1.0), v = rng.uniform(-1.0, 1.0);
    const double s = u * u + v * v;
    if (s > 0.0 && s < 1.0) {  // inside the unit disc: pi / 4 of the draws
      const double f = std::sqrt(-2.0 * std::log(s) / s);
      return {u * f, v * f};
    }
  }
}

// Horizontal distances [lo, hi] where the ray o + t u stays within |.| <= half on one axis.
// False when it never does.
bool slab(double o, double u, double half, double& lo, double& hi) noexcept {
  if (std::abs(u) < 1e-12) {
    lo = -kInf;
    hi = kInf;
    return std::abs(o) <= half;
  }
  const double inv = 1.0 / u;
  const double t1 = (-half - o) * inv, t2 = (half - o) * inv;
  lo = std::min(t1, t2);
  hi = std::max(t1, t2);
  return true;
}

std::string spec_problem(const LidarSpec& s) {
  const auto angle_ok = [](double deg) { return finite(deg) && deg > -89.0 && deg < 89.0; };
  if (s.beams < 1 || s.beams > 4096) return "beams must be 1..4096, got " + std::to_string(s.beams);
  if (s.azimuth_steps < 1 || s.azimuth_steps > (1 << 20)) {
    return "azimuth_steps must be 1..1048576, got " + std::to_string(s.azimuth_steps);
  }
  if (!angle_ok(s.elevation_max_deg) || !angle_ok(s.elevation_min_deg) || s.elevation_min_deg > s.elevation_max_deg) {
    return "elevations must lie in (-89, 89) degrees with min <= max";
  }
  if (!finite(s.max_range) || s.max_range <= 0.0) return "max_range must be positive and finite";
  if (!finite(s.min_range) || s.min_range < 0.0 || s.min_range >= s.max_range) {
    return "min_range must be in [0, max_range)";
  }
  if (!finite(s.range_noise_sigma) || s.range_noise_sigma < 0.0) return "range_noise_sigma must be >= 0";
  if (!(s.dropout_probability >= 0.0 && s.dropout_probability <= 1.0)) return "dropout_probability must be in [0, 1]";
  if (!(s.ground_reflectivity >= 0.0 && s.ground_reflectivity <= 1.0)) return "ground_reflectivity must be in [0, 1]";
  for (double r : s.reflectivity) {
    if (!(r >= 0.0 && r <= 1.0)) return "every reflectivity must be in [0, 1]";
  }
  if (!(s.intensity_incidence_weight >= 0.0 && s.intensity_incidence_weight <= 1.0)) {
    return "intensity_incidence_weight must be in [0, 1]";
  }
  if (!finite(s.intensity_half_range) || s.intensity_half_range <= 0.0) return "intensity_half_range must be > 0";
  if (!finite(s.intensity_noise_sigma) || s.intensity_noise_sigma < 0.0) return "intensity_noise_sigma must be >= 0";
  if (!(s.intensity_quantum >= 0.0 && s.intensity_quantum <= 1.0)) return "intensity_quantum must be in [0, 1]";
  if (!finite(s.weak_return_power) || s.weak_return_power < 0.0) return "weak_return_power must be >= 0";
  return {};
}

bool box_ok(const LidarTarget& t) noexcept {
  const Box3& b = t.box;
  return finite(b.pose.x) && finite(b.pose.y) && finite(b.pose.yaw) && finite(b.z_base) && finite(b.length) &&
         finite(b.width) && finite(b.height) && b.length > 0.0 && b.width > 0.0 && b.height > 0.0 && t.id >= 0 &&
         static_cast<std::size_t>(t.material) < kMaterialCount;
}

}  // namespace

platform::Expected<Lidar, platform::InitError> Lidar::create(const LidarSpec& spec, std::size_t max_targets) {
  const std::string problem = spec_problem(spec);
  if (!problem.empty()) return platform::unexpected(platform::InitError{"lidar spec: " + problem});
  if (max_targets > kMaxTargets) {
    return platform::unexpected(platform::InitError{"lidar: max_targets above " + std::to_string(kMaxTargets)});
  }
  Lidar l;
  l.spec_ = spec;
  l.per_half_range_ = 1.0 / spec.intensity_half_range;
  l.per_quantum_ = spec.intensity_quantum > 0.0 ? 1.0 / spec.intensity_quantum : 0.0;
  const auto beams = static_cast<std::size_t>(spec.beams);
  const auto columns = static_cast<std::size_t>(spec.azimuth_steps);
  l.beam_tan_.resize(beams);
  l.beam_cos_.resize(beams);
  l.beam_sec_.resize(beams);
  l.beam_sin_.resize(beams);
  l.beam_limit_.resize(beams);
  l.ground_t_.resize(beams);
  for (std::size_t b = 0; b < beams; ++b) {
    const double e = l.elevation(static_cast<int>(b));
    l.beam_tan_[b] = std::tan(e);
    l.beam_cos_[b] = std::cos(e);
    l.beam_sec_[b] = 1.0 / l.beam_cos_[b];
    l.beam_sin_[b] = std::sin(e);
    l.beam_limit_[b] = spec.max_range * l.beam_cos_[b];
    l.reach_ = std::max(l.reach_, l.beam_limit_[b]);
  }
  l.column_cos_.resize(columns);
  l.column_sin_.resize(columns);
  for (std::size_t c = 0; c < columns; ++c) {
    const double a = l.azimuth(static_cast<int>(c));
    l.column_cos_[c] = std::cos(a);
    l.column_sin_[c] = std::sin(a);
  }
  // A target spans at most two non-wrapping intervals.
  l.prepared_.resize(max_targets);
  l.intervals_.resize(2 * max_targets);
  l.active_.resize(2 * max_targets);
  l.candidates_.resize(max_targets);
  return l;
}

double Lidar::elevation(int beam) const noexcept {
  if (spec_.beams == 1) return spec_.elevation_max_deg * kDeg;
  const double step = (spec_.elevation_max_deg - spec_.elevation_min_deg) / (spec_.beams - 1);
  return (spec_.elevation_max_deg - step * beam) * kDeg;
}

double Lidar::azimuth(int column) const noexcept { return 2.0 * std::numbers::pi * column / spec_.azimuth_steps; }

Status Lidar::check(std::span<const LidarTarget> targets, const LidarPose& pose, const LidarOutput& out,
                    ColumnRange columns) const noexcept {
  if (targets.size() > prepared_.size()) return {Errc::kCapacityExceeded, "lidar: more targets than max_targets"};
  if (!finite(pose.pose.x) || !finite(pose.pose.y) || !finite(pose.pose.yaw) || !finite(pose.height) ||
      pose.height <= 0.0) {
    return {Errc::kInvalidArgument, "lidar: sensor pose not finite or not above the ground"};
  }
  for (const LidarTarget& t : targets) {
    if (!box_ok(t)) return {Errc::kInvalidArgument, "lidar: a target is not finite, has no size or a negative id"};
  }
  if (!out.labels.empty() && out.labels.size() < out.points.size()) {
    return {Errc::kInvalidArgument, "lidar: labels must be empty or as long as points"};
  }
  if (!out.hits.empty() && out.hits.size() != targets.size()) {
    return {Errc::kInvalidArgument, "lidar: hits must be empty or one per target"};
  }
  if (columns.begin < 0 || columns.end > spec_.azimuth_steps || (columns.end >= 0 && columns.begin > columns.end) ||
      (columns.end < 0 && columns.begin > spec_.azimuth_steps)) {
    return {Errc::kInvalidArgument, "lidar: column range outside the revolution"};
  }
  return Status::ok();
}

platform::Expected<SweepStats> Lidar::sweep(std::span<const LidarTarget> targets, const LidarPose& pose,
                                            const Rng& noise, const LidarOutput& out, ColumnRange columns) noexcept {
  if (const Status s = check(targets, pose, out, columns); !s.is_ok()) return platform::unexpected(s);
  std::fill(out.hits.begin(), out.hits.end(), 0U);
  prepare(targets, pose);
  const int end = columns.end < 0 ? spec_.azimuth_steps : columns.end;
  SweepStats stats;
  std::size_t next_interval = 0;
  active_count_ = 0;
  for (int c = columns.begin; c < end; ++c) {
    advance_active(c, next_interval);
    collect_candidates(c);
    // A stream per column: a column's noise does not depend on what other columns returned.
    Rng rng = noise.stream(static_cast<std::uint64_t>(c));
    emit_column(c, rng, out, stats);
  }
  return stats;
}

void Lidar::prepare(std::span<const LidarTarget> targets, const LidarPose& pose) noexcept {
  height_ = pose.height;
  for (std::size_t b = 0; b < ground_t_.size(); ++b) {
    ground_t_[b] = beam_tan_[b] < 0.0 ? height_ / -beam_tan_[b] : kInf;
  }
  prepared_count_ = 0;
  interval_count_ = 0;
  for (std::size_t i = 0; i < targets.size(); ++i) {
    const LidarTarget& t = targets[i];
    if (t.id == pose.body_id) continue;
    const Vec2 centre = pose.pose.to_local(t.box.pose.position());
    const double yaw = t.box.pose.yaw - pose.pose.yaw;
    Prepared& p = prepared_[prepared_count_];
    p.cos_yaw = std::cos(yaw);
    p.sin_yaw = std::sin(yaw);
    p.ox = -(centre.x * p.cos_yaw + centre.y * p.sin_yaw);
    p.oy = -(-centre.x * p.sin_yaw + centre.y * p.cos_yaw);
    p.half_length = 0.5 * t.box.length;
    p.half_width = 0.5 * t.box.width;
    p.z_lo = t.box.z_base - height_;
    p.z_hi = t.box.z_base + t.box.height - height_;
    p.reflectivity = spec_.reflectivity[static_cast<std::size_t>(t.material)];
    p.target = static_cast<std::int32_t>(i);
    p.id = t.id;
    // Beyond every beam's reach (horizontally), the box cannot be hit.
    const double gap_x = std::max(std::abs(p.ox) - p.half_length, 0.0);
    const double gap_y = std::max(std::abs(p.oy) - p.half_width, 0.0);
    if (std::hypot(gap_x, gap_y) >= reach_) continue;
    add_interval(p, static_cast<std::int32_t>(prepared_count_));
    ++prepared_count_;
  }
  // By first column, then target: a total order, so the sweep does not depend on sort stability.
  std::sort(intervals_.begin(), intervals_.begin() + static_cast<std::ptrdiff_t>(interval_count_),
            [this](const Interval& a, const Interval& b) {
              if (a.first != b.first) return a.first < b.first;
              return prepared_[static_cast<std::size_t>(a.prepared)].target <
                     prepared_[static_cast<std::size_t>(b.prepared)].target;
            });
}

void Lidar::add_interval(const Prepared& p, std::int32_t index) noexcept {
  const int n = spec_.azimuth_steps;
  const auto push = [&](int first, int last) { intervals_[interval_count_++] = {first, last, index}; };
  const bool around = std::abs(p.ox) <= p.half_length && std::abs(p.oy) <= p.half_width;
  if (around) {  // the sensor is inside the footprint (under or above the box): every column
    push(0, n - 1);
    return;
  }
  // The footprint's corners seen from the sensor, as angles relative to its centre's
  // direction: a convex shape that does not contain the sensor spans less than pi.
  const double cx = -(p.ox * p.cos_yaw - p.oy * p.sin_yaw);
  const double cy = -(p.ox * p.sin_yaw + p.oy * p.cos_yaw);
  const double centre_angle = std::atan2(cy, cx);
  double lo = kInf, hi = -kInf;
  for (const double sx : {-1.0, 1.0}) {
    for (const double sy : {-1.0, 1.0}) {
      const double lx = sx * p.half_length, ly = sy * p.half_width;
      const double qx = cx + lx * p.cos_yaw - ly * p.sin_yaw;
      const double qy = cy + lx * p.sin_yaw + ly * p.cos_yaw;
      const double d = wrap_angle(std::atan2(qy, qx) - centre_angle);
      lo = std::min(lo, d);
      hi = std::max(hi, d);
    }
  }
  // Widened to whole columns outwards; the ray test is exact, so a spare column costs little.
  const double step = 2.0 * std::numbers::pi / n;
  const int first = static_cast<int>(std::floor((centre_angle + lo) / step));
  const int last = static_cast<int>(std::ceil((centre_angle + hi) / step));
  const int span = last - first + 1;
  if (span >= n) {
    push(0, n - 1);
    return;
  }
  const int f = ((first % n) + n) % n;
  if (f + span - 1 < n) {
    push(f, f + span - 1);
  } else {
    push(f, n - 1);
    push(0, f + span - 1 - n);
  }
}

void Lidar::advance_active(int column, std::size_t& next_interval) noexcept {
  for (std::size_t a = 0; a < active_count_;) {
    if (intervals_[static_cast<std::size_t>(active_[a])].last < column) {
      active_[a] = active_[--active_count_];
    } else {
      ++a;
    }
  }
  while (next_interval < interval_count_ && intervals_[next_interval].first <= column) {
    if (intervals_[next_interval].last >= column) active_[active_count_++] = static_cast<std::int32_t>(next_interval);
    ++next_interval;
  }
}

void Lidar::collect_candidates(int column) noexcept {
  const double dx = column_cos_[static_cast<std::size_t>(column)];
  const double dy = column_sin_[static_cast<std::size_t>(column)];
  candidate_count_ = 0;
  for (std::size_t a = 0; a < active_count_; ++a) {
    const Interval& iv = intervals_[static_cast<std::size_t>(active_[a])];
    const Prepared& p = prepared_[static_cast<std::size_t>(iv.prepared)];
    // The ray's direction in the box frame.
    const double ux = dx * p.cos_yaw + dy * p.sin_yaw;
    const double uy = -dx * p.sin_yaw + dy * p.cos_yaw;
    double x_lo, x_hi, y_lo, y_hi;
    if (!slab(p.ox, ux, p.half_length, x_lo, x_hi) || !slab(p.oy, uy, p.half_width, y_lo, y_hi)) continue;
    const double t_in = std::max(x_lo, y_lo), t_out = std::min(x_hi, y_hi);
    if (t_in > t_out || t_out <= 0.0 || t_in >= reach_) continue;
    const Candidate cand{t_in, t_out, x_lo >= y_lo ? std::abs(ux) : std::abs(uy), &p};
    // Insertion by (t_in, target): a column crosses few boxes.
    std::size_t k = candidate_count_++;
    while (k > 0 && (candidates_[k - 1].t_in > t_in ||
                     (candidates_[k - 1].t_in == t_in && candidates_[k - 1].box->target > p.target))) {
      candidates_[k] = candidates_[k - 1];
      --k;
    }
    candidates_[k] = cand;
  }
}

Lidar::Hit Lidar::cast_beam(int beam) const noexcept {
  const auto b = static_cast<std::size_t>(beam);
  const double slope = beam_tan_[b];
  Hit hit;
  hit.t = beam_limit_[b];
  if (ground_t_[b] < hit.t) hit = {ground_t_[b], std::abs(beam_sin_[b]), nullptr, true};
  for (std::size_t k = 0; k < candidate_count_; ++k) {
    const Candidate& c = candidates_[k];
    // Sorted by entry: no later box can be entered before the nearest surface found so far.
    if (c.t_in >= hit.t) break;
    const Prepared& p = *c.box;
    const double t0 = std::max(c.t_in, 0.0);
    const double z0 = slope * t0;
    double t = t0;
    double cos_incidence = beam_cos_[b] * c.side_cos;
    if (z0 > p.z_hi) {  // passes above the entry face: it may come down through the top
      if (slope >= 0.0) continue;
      t = p.z_hi / slope;
      cos_incidence = -beam_sin_[b];
    } else if (z0 < p.z_lo) {  // passes below (a raised box): it may go up through the bottom
      if (slope <= 0.0) continue;
      t = p.z_lo / slope;
      cos_incidence = beam_sin_[b];
    }
    if (t > c.t_out || t >= hit.t) continue;
    hit = {t, cos_incidence, &p, true};
  }
  return hit;
}

double Lidar::intensity(double reflectivity, double cos_incidence, double range, double noise) const noexcept {
  // A return too weak for the receiver's gain reads 0, as KITTI's far ground does.
  if (reflectivity * cos_incidence < spec_.weak_return_power * range * range) return 0.0;
  const double w = spec_.intensity_incidence_weight;
  const double rr = range * per_half_range_;
  const double falloff = 1.0 / (1.0 + (rr * rr) * (rr * rr));
  const double v = std::clamp(reflectivity * ((1.0 - w) + w * cos_incidence) * falloff + noise, 0.0, 1.0);
  if (per_quantum_ == 0.0) return v;
  // Non-negative here, so truncating v + 0.5 rounds (and costs no libm call).
  return std::min(static_cast<double>(static_cast<std::int64_t>(v * per_quantum_ + 0.5)) * spec_.intensity_quantum, 1.0);
}

void Lidar::emit_column(int column, Rng& rng, const LidarOutput& out, SweepStats& stats) noexcept {
  const double dx = column_cos_[static_cast<std::size_t>(column)];
  const double dy = column_sin_[static_cast<std::size_t>(column)];
  for (int beam = 0; beam < spec_.beams; ++beam) {
    const Hit hit = cast_beam(beam);
    if (!hit.found) continue;
    const auto b = static_cast<std::size_t>(beam);
    const double range = hit.t * beam_sec_[b];
    if (range < spec_.min_range) {
      ++stats.too_close;
      continue;
    }
    // Draws only for returns, in beam order: deterministic for the column's returns.
    if (rng.uniform() < spec_.dropout_probability) {
      ++stats.dropped;
      continue;
    }
    const NormalPair n = normal_pair(rng);
    if (stats.points >= out.points.size()) {
      ++stats.truncated;
      continue;
    }
    const double rho = hit.box != nullptr ? hit.box->reflectivity : spec_.ground_reflectivity;
    const double r = range + spec_.range_noise_sigma * n.a;
    const double horizontal = r * beam_cos_[b];
    out.points[stats.points] = {
        static_cast<float>(horizontal * dx), static_cast<float>(horizontal * dy), static_cast<float>(r * beam_sin_[b]),
        static_cast<float>(intensity(rho, hit.cos_incidence, range, spec_.intensity_noise_sigma * n.b))};
    if (hit.box == nullptr) {
      ++stats.ground;
      if (!out.labels.empty()) out.labels[stats.points] = kGroundId;
    } else {
      if (!out.hits.empty()) ++out.hits[static_cast<std::size_t>(hit.box->target)];
      if (!out.labels.empty()) out.labels[stats.points] = hit.box->id;
    }
    ++stats.points;
  }
}

}  // namespace s2d::sim
