#include "s2d/runtime/v2x/validation.hpp"

#include <cmath>
#include <cstdint>
#include <numbers>

#include "s2d/runtime/v2x/compact_map.hpp"

namespace s2d::runtime::v2x {

namespace {

using platform::Errc;
using platform::Status;

constexpr Reject kPass = Reject::kCount;
constexpr std::size_t kWindowBits = 64;

bool finite(double v) noexcept { return std::isfinite(v); }
bool finite(float v) noexcept { return std::isfinite(v); }

// Times come off the wire, so any of them may sit at the ends of the int64 range: their
// differences saturate rather than overflow (fuzz_features_cdr found one that did).
using platform::saturating_sub_ns;

}  // namespace

const char* reject_name(Reject reason) noexcept {
  switch (reason) {
    case Reject::kShape: return "shape";
    case Reject::kMap: return "map";
    case Reject::kIndex: return "index";
    case Reject::kNonFinite: return "non_finite";
    case Reject::kValueRange: return "value_range";
    case Reject::kPose: return "pose";
    case Reject::kStale: return "stale";
    case Reject::kFuture: return "future";
    case Reject::kDuplicate: return "duplicate";
    case Reject::kReplay: return "replay";
    case Reject::kNotAddressed: return "not_addressed";
    case Reject::kTooManySenders: return "too_many_senders";
    case Reject::kCount: break;
  }
  return "unknown";
}

Validator::Validator(const ValidatorParams& params, platform::Logger* logger) noexcept
    : params_(params), logger_(logger) {}

std::uint64_t Validator::rejected_total() const noexcept {
  std::uint64_t n = 0;
  for (std::uint64_t r : rejected_) n += r;
  return n;
}

Status Validator::reject(Reject reason, std::uint32_t sender) noexcept {
  ++rejected_[static_cast<std::size_t>(reason)];
  if (logger_ != nullptr) {
    S2D_LOG_EVERY(*logger_, std::chrono::seconds(1), platform::LogLevel::kWarn, "v2x",
                  "rejected a message from agent %u: %s", sender, reject_name(reason));
  }
  const Errc code = (reason == Reject::kStale || reason == Reject::kFuture) ? Errc::kStale : Errc::kCorrupt;
  return {code, reject_name(reason)};
}

Validator::Sender* Validator::sender_slot(std::uint32_t id) noexcept {
  Sender* free_slot = nullptr;
  for (Sender& s : senders_) {
    if (s.used && s.id == id) return &s;
    if (!s.used && free_slot == nullptr) free_slot = &s;
  }
  return free_slot;
}

Reject Validator::check_freshness(std::int64_t generation_ns, platform::Duration lifespan,
                                  platform::TimePoint now) const noexcept {
  const std::int64_t age = saturating_sub_ns(now.time_since_epoch().count(), generation_ns);
  if (age < -params_.max_clock_skew.count()) return Reject::kFuture;
  if (age > lifespan.count()) return Reject::kStale;
  return kPass;
}

Reject Validator::check_pose(const Sender& sender, const Pose2D& pose, std::int64_t generation_ns) const noexcept {
  if (!finite(pose.x_m) || !finite(pose.y_m) || !finite(pose.yaw_rad) || !finite(pose.speed_mps)) {
    return Reject::kNonFinite;
  }
  const double lim = params_.max_abs_coordinate_m;
  if (std::fabs(pose.x_m) > lim || std::fabs(pose.y_m) > lim) return Reject::kPose;
  if (static_cast<double>(std::fabs(pose.yaw_rad)) > 2.0 * std::numbers::pi) return Reject::kPose;
  if (pose.speed_mps < 0.0F || static_cast<double>(pose.speed_mps) > params_.max_speed_mps) return Reject::kPose;
  if (sender.has_pose && generation_ns > sender.pose_ns) {
    const double dt = static_cast<double>(saturating_sub_ns(generation_ns, sender.pose_ns)) * 1e-9;
    const double moved = std::hypot(pose.x_m - sender.pose.x_m, pose.y_m - sender.pose.y_m);
    if (moved > params_.max_speed_mps * dt + params_.pose_jump_margin_m) return Reject::kPose;
  }
  return kPass;
}

Reject Validator::check_bsm_fields(const Bsm& bsm) const noexcept {
  if (!check_map(bsm.confidence).is_ok()) return Reject::kMap;
  switch (bsm.request_kind) {
    case RequestKind::kNone:
      return kPass;
    case RequestKind::kApcWaypoint:
      if (!finite(bsm.waypoint_x_m) || !finite(bsm.waypoint_y_m) || !finite(bsm.focus_radius_m)) {
        return Reject::kNonFinite;
      }
      if (static_cast<double>(std::fabs(bsm.waypoint_x_m)) > params_.max_abs_coordinate_m ||
          static_cast<double>(std::fabs(bsm.waypoint_y_m)) > params_.max_abs_coordinate_m) {
        return Reject::kPose;
      }
      if (!(bsm.focus_radius_m > 0.0F) || static_cast<double>(bsm.focus_radius_m) > params_.max_focus_radius_m) return Reject::kValueRange;
      return kPass;
    case RequestKind::kWhere2CommMap:
      return check_map(bsm.request_map).is_ok() ? kPass : Reject::kMap;
  }
  return Reject::kShape;  // unknown request kind
}

Reject Validator::check_feature_fields(const FeatureMessage& m) const noexcept {
  if (m.grid_rows != params_.grid_rows || m.grid_cols != params_.grid_cols || m.channels != params_.channels ||
      m.channels == 0 || m.channels > kMaxFeatureChannels || m.cell_count > kMaxFeatureCells ||
      m.quantisation != Quantisation::kInt8PerChannel) {
    return Reject::kShape;
  }
  if (m.steps > params_.max_steps) return Reject::kValueRange;
  // steps <= max_steps keeps the product small; the sum can still leave the range.
  const std::int64_t ahead = static_cast<std::int64_t>(m.steps) * params_.cycle.count();
  std::int64_t expected_target = 0;
  if (__builtin_add_overflow(m.generation_ns, ahead, &expected_target) || m.predicted_for_ns != expected_target) {
    return Reject::kValueRange;
  }
  for (std::size_t c = 0; c < m.channels; ++c) {
    if (!std::isfinite(m.scales[c])) return Reject::kNonFinite;
    if (!(m.scales[c] > 0.0F)) return Reject::kValueRange;
  }
  const std::uint32_t cells = std::uint32_t{m.grid_rows} * m.grid_cols;
  for (std::size_t i = 0; i < m.cell_count; ++i) {
    if (m.cell_indices[i] >= cells || (i > 0 && m.cell_indices[i] <= m.cell_indices[i - 1])) return Reject::kIndex;
  }
  const std::size_t n = m.value_count();
  for (std::size_t i = 0; i < n; ++i) {
    if (m.values[i] == -128) return Reject::kValueRange;
  }
  return kPass;
}

Reject Validator::check_window(const Window& w, std::uint32_t sequence, std::int64_t generation_ns) const noexcept {
  if (!w.used || sequence > w.highest) return kPass;
  const std::uint32_t behind = w.highest - sequence;
  if (behind < kWindowBits) return (w.bits >> behind) & 1U ? Reject::kDuplicate : kPass;
  // A sender restarted: its sequence begins anew, from a later generation time.
  if (saturating_sub_ns(generation_ns, w.newest_generation_ns) >= params_.cycle.count()) return kPass;
  return Reject::kReplay;
}

void Validator::accept_in_window(Window& w, std::uint32_t sequence, std::int64_t generation_ns) noexcept {
  if (!w.used || sequence > w.highest || w.highest - sequence >= kWindowBits) {
    const std::uint32_t shift = w.used && sequence > w.highest ? sequence - w.highest : kWindowBits;
    w.bits = shift >= kWindowBits ? 0 : w.bits << shift;
    w.highest = sequence;
    w.used = true;
  }
  w.bits |= std::uint64_t{1} << (w.highest - sequence);
  if (generation_ns > w.newest_generation_ns) w.newest_generation_ns = generation_ns;
}

Status Validator::check(const Bsm& bsm, platform::TimePoint now) noexcept {
  if (bsm.sender == params_.self_id) return reject(Reject::kNotAddressed, bsm.sender);
  Reject r = check_freshness(bsm.generation_ns, params_.bsm_lifespan, now);
  if (r == kPass) r = check_bsm_fields(bsm);
  if (r != kPass) return reject(r, bsm.sender);
  Sender* s = sender_slot(bsm.sender);
  if (s == nullptr) return reject(Reject::kTooManySenders, bsm.sender);
  if ((r = check_pose(*s, bsm.pose, bsm.generation_ns)) != kPass) return reject(r, bsm.sender);
  if ((r = check_window(s->bsm, bsm.sequence, bsm.generation_ns)) != kPass) return reject(r, bsm.sender);
  s->used = true;
  s->id = bsm.sender;
  accept_in_window(s->bsm, bsm.sequence, bsm.generation_ns);
  s->has_pose = true;
  s->pose = bsm.pose;
  s->pose_ns = bsm.generation_ns;
  ++accepted_;
  return Status::ok();
}

Status Validator::check(const FeatureMessage& m, platform::TimePoint now) noexcept {
  if (m.requester != params_.self_id || m.sender == params_.self_id) return reject(Reject::kNotAddressed, m.sender);
  Reject r = check_freshness(m.generation_ns, params_.feature_lifespan, now);
  if (r == kPass) r = check_feature_fields(m);
  if (r != kPass) return reject(r, m.sender);
  Sender* s = sender_slot(m.sender);
  if (s == nullptr) return reject(Reject::kTooManySenders, m.sender);
  if ((r = check_window(s->features, m.sequence, m.generation_ns)) != kPass) return reject(r, m.sender);
  s->used = true;
  s->id = m.sender;
  accept_in_window(s->features, m.sequence, m.generation_ns);
  ++accepted_;
  return Status::ok();
}

}  // namespace s2d::runtime::v2x
