#pragma once
// Validation of every received V2X message before fusion (DESIGN section 4, last rule).
// A message passes only if its declared sizes and shapes match this runtime's geometry,
// every index is in range and in order, every value is finite and in its range, the pose
// is plausible, it is fresh, and it is neither a duplicate nor a replay of one already
// accepted from that sender. A rejection is counted by reason and logged, rate limited.
//
// Sequence windows: per sender and message kind, the highest sequence accepted and a 64-bit
// bitmap of the 64 below it (the anti-replay window of RFC 4303, section 3.4.3). Inside the
// window a set bit is a duplicate and a clear one a late (reordered) message; below it is a
// replay. A sender that restarts counts from zero again: a sequence below the window whose
// generation time is at least one cycle newer than the newest accepted one restarts the
// window (a replay carries an old generation time, and freshness rejects it first).
//
// The validator has no locks: one thread (the cycle's receive side) owns it.

#include <array>
#include <cstdint>

#include "s2d/platform/clock.hpp"
#include "s2d/platform/log.hpp"
#include "s2d/platform/status.hpp"
#include "s2d/runtime/v2x/messages.hpp"

namespace s2d::runtime::v2x {

enum class Reject : std::uint8_t {
  kShape,        // declared sizes or geometry do not match, or exceed capacity
  kMap,          // a BSM map does not decode (encoding, runs, sizes)
  kIndex,        // cell index out of range, repeated or out of order
  kNonFinite,    // NaN or infinity in a value, scale or pose
  kValueRange,   // finite but outside its range (scale <= 0, -128, radius, steps)
  kPose,         // position, heading or speed implausible, or a jump no vehicle makes
  kStale,        // older than its lifespan
  kFuture,       // generated later than now plus the allowed clock skew
  kDuplicate,    // sequence already accepted
  kReplay,       // sequence below the window
  kNotAddressed, // feature message for another requester, or our own id as sender
  kTooManySenders,
  kCount,
};

[[nodiscard]] const char* reject_name(Reject reason) noexcept;

struct ValidatorParams {
  std::uint32_t self_id = 0;
  std::uint16_t grid_rows = 192;  // this runtime's BEV grid (the paper geometry by default)
  std::uint16_t grid_cols = 576;
  std::uint16_t channels = 64;
  platform::Duration bsm_lifespan = std::chrono::milliseconds(200);
  platform::Duration feature_lifespan = std::chrono::milliseconds(700);  // 600 ms C-V2X + a cycle
  platform::Duration max_clock_skew = std::chrono::milliseconds(10);
  platform::Duration cycle = std::chrono::milliseconds(100);
  std::uint8_t max_steps = 6;
  double max_abs_coordinate_m = 1e6;  // world frame bounds
  double max_speed_mps = 70.0;
  double max_focus_radius_m = 200.0;
  // Position change allowed between two accepted BSMs: max speed times the elapsed time,
  // plus this much for localisation noise.
  double pose_jump_margin_m = 5.0;
};

class Validator {
 public:
  static constexpr std::size_t kMaxSenders = 32;

  // `logger` may be null (no logging); it must outlive the validator.
  explicit Validator(const ValidatorParams& params, platform::Logger* logger = nullptr) noexcept;

  // ok, or the rejection (its message names the reason); counted either way.
  [[nodiscard]] platform::Status check(const Bsm& bsm, platform::TimePoint now) noexcept;
  [[nodiscard]] platform::Status check(const FeatureMessage& message, platform::TimePoint now) noexcept;

  [[nodiscard]] std::uint64_t accepted() const noexcept { return accepted_; }
  [[nodiscard]] std::uint64_t rejected(Reject reason) const noexcept {
    return rejected_[static_cast<std::size_t>(reason)];
  }
  [[nodiscard]] std::uint64_t rejected_total() const noexcept;
  [[nodiscard]] const ValidatorParams& params() const noexcept { return params_; }

 private:
  struct Window {
    bool used = false;
    std::uint32_t highest = 0;
    std::uint64_t bits = 0;  // bit k: highest - k accepted
    std::int64_t newest_generation_ns = 0;
  };
  struct Sender {
    bool used = false;
    std::uint32_t id = 0;
    Window bsm;
    Window features;
    bool has_pose = false;
    Pose2D pose;
    std::int64_t pose_ns = 0;
  };

  platform::Status reject(Reject reason, std::uint32_t sender) noexcept;
  Sender* sender_slot(std::uint32_t id) noexcept;
  [[nodiscard]] Reject check_freshness(std::int64_t generation_ns, platform::Duration lifespan,
                                       platform::TimePoint now) const noexcept;
  [[nodiscard]] Reject check_pose(const Sender& sender, const Pose2D& pose, std::int64_t generation_ns) const noexcept;
  [[nodiscard]] Reject check_bsm_fields(const Bsm& bsm) const noexcept;
  [[nodiscard]] Reject check_feature_fields(const FeatureMessage& message) const noexcept;
  [[nodiscard]] Reject check_window(const Window& window, std::uint32_t sequence, std::int64_t generation_ns) const noexcept;
  void accept_in_window(Window& window, std::uint32_t sequence, std::int64_t generation_ns) noexcept;

  ValidatorParams params_;
  platform::Logger* logger_;
  std::array<Sender, kMaxSenders> senders_{};
  std::uint64_t accepted_ = 0;
  std::array<std::uint64_t, static_cast<std::size_t>(Reject::kCount)> rejected_{};
};

}  // namespace s2d::runtime::v2x
