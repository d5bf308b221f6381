#pragma once
// The meaning of the V2X messages (DESIGN sections 2 and 6). These are plain fixed-capacity
// structs: the runtime fills and reads them without allocating, and a V2xLink moves them
// (the DDS link maps them onto the idlc types of drivers/idl/s2d_v2x.idl, whose bounds
// equal the capacities here; the lockstep link copies them). Nothing in here trusts its
// contents: a received message goes through v2x::Validator before fusion sees it.

#include <array>
#include <cstddef>
#include <cstdint>

namespace s2d::runtime::v2x {

inline constexpr std::size_t kMaxMapBytes = 8192;
inline constexpr std::size_t kMaxFeatureCells = 8192;
inline constexpr std::size_t kMaxFeatureChannels = 64;
inline constexpr std::size_t kMaxFeatureValues = kMaxFeatureCells * kMaxFeatureChannels;

enum class MapEncoding : std::uint8_t {
  kRaw = 0,  // rows * cols bytes, row-major, value / 255 in [0, 1]
  kRle = 1,  // (run 1..255, value) pairs whose runs sum to rows * cols
};

// A low-resolution map in [0, 1] (the BSM's confidence map Conf_i of Eq. 3, or a
// Where2Comm request map R_i = 1 - Conf_i of Eq. 4), quantised to 8 bits.
struct CompactMap {
  std::uint16_t rows = 0;
  std::uint16_t cols = 0;
  float cell_m = 0.0F;  // edge of one map cell in the sender's BEV frame
  MapEncoding encoding = MapEncoding::kRaw;
  std::uint32_t size = 0;  // bytes used
  std::array<std::uint8_t, kMaxMapBytes> bytes{};
};

// Pose in the shared world frame (GNSS/INS): the receiver warps features into its own frame
// with it, so an implausible pose is as harmful as a corrupt feature.
struct Pose2D {
  double x_m = 0.0;
  double y_m = 0.0;
  float yaw_rad = 0.0F;
  float speed_mps = 0.0F;
};

enum class RequestKind : std::uint8_t {
  kNone = 0,
  kApcWaypoint = 1,     // APC: Gaussian around the nearest waypoint of the previous plan
  kWhere2CommMap = 2,   // Where2Comm: an explicit request map
};

struct Bsm {
  std::uint32_t sender = 0;
  std::uint32_t sequence = 0;
  std::int64_t generation_ns = 0;  // sender's cycle start on the shared (synchronised) timeline
  Pose2D pose;
  CompactMap confidence;
  RequestKind request_kind = RequestKind::kNone;
  float waypoint_x_m = 0.0F;  // world frame
  float waypoint_y_m = 0.0F;
  float focus_radius_m = 0.0F;  // sigma_F, 15 m in the paper's table
  CompactMap request_map;       // used only with kWhere2CommMap
};

enum class Quantisation : std::uint8_t {
  // value = q * scales[channel], q in [-127, 127] (-128 never sent: symmetric range)
  kInt8PerChannel = 0,
};

// Sparse BEV features F_j x M_ji (Eq. 22) for one requester. Cell c of the sender's
// grid_rows x grid_cols BEV grid is index c = row * grid_cols + col; values are cell-major
// (all channels of the first cell, then the next).
struct FeatureMessage {
  std::uint32_t sender = 0;
  std::uint32_t requester = 0;
  std::uint32_t sequence = 0;
  std::int64_t generation_ns = 0;     // when the source observation was taken
  std::int64_t predicted_for_ns = 0;  // generation + n * 100 ms (DPP prediction target)
  std::uint8_t steps = 0;             // n
  std::uint16_t grid_rows = 0;
  std::uint16_t grid_cols = 0;
  std::uint16_t channels = 0;
  Quantisation quantisation = Quantisation::kInt8PerChannel;
  std::array<float, kMaxFeatureChannels> scales{};
  std::uint32_t cell_count = 0;
  std::array<std::uint32_t, kMaxFeatureCells> cell_indices{};
  std::array<std::int8_t, kMaxFeatureValues> values{};

  [[nodiscard]] std::size_t value_count() const noexcept {
    return static_cast<std::size_t>(cell_count) * channels;
  }
};

// Copies only the used part (a FeatureMessage is 0.5 MiB; most of it is spare capacity).
// The source must respect the capacities (validated, or built by the runtime).
void copy_message(const FeatureMessage& from, FeatureMessage& to) noexcept;
void copy_message(const Bsm& from, Bsm& to) noexcept;

// Bytes the message occupies on the wire (CDR payload, without RTPS headers): what the
// channel model's propagation time and the b x 50 ms budget are computed from.
[[nodiscard]] std::size_t wire_bytes(const FeatureMessage& message) noexcept;
[[nodiscard]] std::size_t wire_bytes(const Bsm& message) noexcept;
// Wire bytes of a feature message with `cells` cells of `channels` channels.
[[nodiscard]] std::size_t feature_wire_bytes(std::size_t cells, std::size_t channels) noexcept;

}  // namespace s2d::runtime::v2x
