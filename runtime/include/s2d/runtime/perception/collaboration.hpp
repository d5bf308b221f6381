#pragma once
// What agents exchange for cooperative perception, and how a receiver brings it into its own
// frame (Where2Comm, Hu et al. NeurIPS 2022; the paper's Eqs. 3, 4 and 22):
//
//   request map  R_i = 1 - Conf_i                    what the requester i cannot see well
//   selection    M_ji = 1(R_i * Conf_j >= p_thre)     what supporter j sees and i asks for,
//                capped at the cells the byte budget |M_ji| <= b_ji x Delta allows (the
//                highest R_i * Conf_j first)
//   message      F_j x M_ji: the selected cells' features, int8 per channel, in V2X feature
//                messages of at most kMaxFeatureCells cells each; the receiver weights them
//                by Conf_j, which it has from the sender's BSM
//
// Maps live in each agent's own BEV grid (the profile's box around its sensor). A map of
// agent `from` is brought into the grid of agent `to` by the kernels' affine warp with
// warp_matrix(): for every pixel centre of `to`, the pixel position of `from` that shows the
// same ground point, computed from the two REPORTED poses (so pose noise misplaces features,
// as on the road). Pixel (c, r) has its centre at (x_min + (c + 0.5) cell, y_min + (r + 0.5)
// cell); the PyTorch mirror (ego_from_supporter_matrix in tools/train/s2d_perception.py) uses
// the same convention.
//
// Everything here is noexcept and allocation-free: buffers are the caller's.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "s2d/kernels/tensor.hpp"
#include "s2d/platform/status.hpp"
#include "s2d/runtime/perception/profile.hpp"
#include "s2d/runtime/v2x/messages.hpp"

namespace s2d::runtime::perception {

// OpenCOOD's Where2Comm configuration (communication.thre).
inline constexpr float kWhere2CommThreshold = 0.01F;

// Output pixel of `to` -> input pixel of `from`, as kernels::AffineWarpArgs::matrix.
[[nodiscard]] std::array<float, 6> warp_matrix(const PerceptionProfile& profile, const v2x::Pose2D& to,
                                               const v2x::Pose2D& from) noexcept;

// R = 1 - Conf, elementwise over H x W x 1 maps of equal shape.
[[nodiscard]] platform::Status request_map(kernels::ConstHwc confidence, kernels::Hwc request) noexcept;

// The sender's selection before it is split into messages: views into storage the caller
// sized for every cell of the grid.
struct SparseFeatures {
  std::span<std::uint32_t> cells;  // row * W + col of the sender's grid, ascending
  std::span<std::int8_t> values;   // cells.size() * channels, cell-major
  std::span<float> scales;         // per channel: value = q * scale (> 0, as validation wants)
  std::size_t count = 0;           // cells used
  int channels = 0;
};

struct ScoredCell {
  float score = 0.0F;
  std::uint32_t cell = 0;
};

struct SelectionArgs {
  kernels::ConstHwc features;    // the sender's F_j, H x W x D
  kernels::ConstHwc confidence;  // the sender's Conf_j, H x W x 1
  // The requester's R_i in the sender's grid; an empty view selects every cell (ideal
  // communication), whatever the threshold.
  kernels::ConstHwc request;
  float threshold = kWhere2CommThreshold;
  std::size_t max_cells = 0;      // from the byte budget; 0: nothing may be sent
  std::span<ScoredCell> scratch;  // H * W entries
};

// Fills `out` with M_ji's cells (ascending cell order, so equal inputs give equal messages)
// and their quantised features. kInvalidArgument on mismatched shapes or short buffers.
[[nodiscard]] platform::Status select_cells(const SelectionArgs& args, SparseFeatures& out) noexcept;

// What every message of one selection carries besides its cells.
struct MessageHeader {
  std::uint32_t sender = 0;
  std::uint32_t requester = 0;
  std::uint32_t first_sequence = 0;  // message k gets first_sequence + k
  std::int64_t generation_ns = 0;    // when the sender's sweep was taken
  std::uint16_t grid_rows = 0;
  std::uint16_t grid_cols = 0;
};

// Messages a selection of `cells` cells needs.
[[nodiscard]] constexpr std::size_t messages_for(std::size_t cells) noexcept {
  return cells == 0 ? 1 : (cells + v2x::kMaxFeatureCells - 1) / v2x::kMaxFeatureCells;
}

// Splits the selection into messages_for(count) feature messages (at least one, which may
// be empty: "nothing for you" is an answer too) and returns how many. kCapacityExceeded when
// `out` is too short; no prediction (steps 0: the DPP issue fills that in).
[[nodiscard]] platform::Expected<std::size_t, platform::Status> pack_messages(
    const SparseFeatures& selection, const MessageHeader& header, std::span<v2x::FeatureMessage> out) noexcept;

// Cells that fit a byte budget with `channels` channels per cell.
[[nodiscard]] std::size_t cells_within_budget(std::size_t budget_bytes, int channels) noexcept;

// The receiver's dense view of one sender's messages in the sender's grid: clear_received()
// once, then scatter_message() per validated message: dequantised features at the sent
// cells and 0 elsewhere, the sender's Conf_j (from its BSM, H x W x 1) at the sent cells and
// 0 elsewhere, so cells that were not sent carry no attention weight.
void clear_received(kernels::Hwc features, kernels::Hwc confidence) noexcept;
[[nodiscard]] platform::Status scatter_message(const v2x::FeatureMessage& message, kernels::ConstHwc sender_confidence,
                                               kernels::Hwc features, kernels::Hwc confidence) noexcept;

}  // namespace s2d::runtime::perception
