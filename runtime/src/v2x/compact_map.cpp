#include "s2d/runtime/v2x/compact_map.hpp"

#include <algorithm>
#include <cmath>

namespace s2d::runtime::v2x {

namespace {

using platform::Errc;
using platform::Status;

std::uint8_t quantise(float v) noexcept {
  if (!(v > 0.0F)) return 0;  // also NaN
  if (v >= 1.0F) return 255;
  return static_cast<std::uint8_t>(std::lround(v * 255.0F));
}

std::size_t rle_size(const float* values, std::size_t n) noexcept {
  std::size_t pairs = 0;
  for (std::size_t i = 0; i < n;) {
    const std::uint8_t q = quantise(values[i]);
    std::size_t run = 1;
    while (i + run < n && run < 255 && quantise(values[i + run]) == q) ++run;
    i += run;
    ++pairs;
  }
  return 2 * pairs;
}

void write_rle(const float* values, std::size_t n, CompactMap& out) noexcept {
  std::size_t at = 0;
  for (std::size_t i = 0; i < n;) {
    const std::uint8_t q = quantise(values[i]);
    std::size_t run = 1;
    while (i + run < n && run < 255 && quantise(values[i + run]) == q) ++run;
    out.bytes[at++] = static_cast<std::uint8_t>(run);
    out.bytes[at++] = q;
    i += run;
  }
  out.size = static_cast<std::uint32_t>(at);
}

Status check_rle(const CompactMap& map, std::size_t cells) noexcept {
  if (map.size % 2 != 0) return {Errc::kCorrupt, "RLE map has an odd byte count"};
  std::size_t total = 0;
  for (std::size_t i = 0; i < map.size; i += 2) {
    if (map.bytes[i] == 0) return {Errc::kCorrupt, "RLE map has a zero-length run"};
    total += map.bytes[i];
    if (total > cells) return {Errc::kCorrupt, "RLE map runs exceed rows x cols"};
  }
  if (total != cells) return {Errc::kCorrupt, "RLE map runs fall short of rows x cols"};
  return Status::ok();
}

}  // namespace

Status encode_map(const float* values, std::uint16_t rows, std::uint16_t cols, float cell_m,
                  CompactMap& out) noexcept {
  const std::size_t n = std::size_t{rows} * cols;
  out.rows = rows;
  out.cols = cols;
  out.cell_m = cell_m;
  const std::size_t rle = rle_size(values, n);
  if (rle < n && rle <= kMaxMapBytes) {
    out.encoding = MapEncoding::kRle;
    write_rle(values, n, out);
    return Status::ok();
  }
  if (n > kMaxMapBytes) return {Errc::kCapacityExceeded, "map larger than kMaxMapBytes"};
  out.encoding = MapEncoding::kRaw;
  for (std::size_t i = 0; i < n; ++i) out.bytes[i] = quantise(values[i]);
  out.size = static_cast<std::uint32_t>(n);
  return Status::ok();
}

Status check_map(const CompactMap& map) noexcept {
  const std::size_t cells = std::size_t{map.rows} * map.cols;
  if (map.size > kMaxMapBytes) return {Errc::kCorrupt, "map size beyond capacity"};
  if (!std::isfinite(map.cell_m) || map.cell_m <= 0.0F) return {Errc::kCorrupt, "map cell size not positive"};
  if (cells == 0) return {Errc::kCorrupt, "map has no cells"};
  switch (map.encoding) {
    case MapEncoding::kRaw:
      return map.size == cells ? Status::ok() : Status{Errc::kCorrupt, "raw map size is not rows x cols"};
    case MapEncoding::kRle:
      return check_rle(map, cells);
  }
  return {Errc::kCorrupt, "unknown map encoding"};
}

Status decode_map(const CompactMap& map, float* out, std::size_t out_size) noexcept {
  if (Status s = check_map(map); !s.is_ok()) return s;
  const std::size_t cells = std::size_t{map.rows} * map.cols;
  if (out_size < cells) return {Errc::kCapacityExceeded, "decode buffer smaller than the map"};
  constexpr float kStep = 1.0F / 255.0F;
  if (map.encoding == MapEncoding::kRaw) {
    for (std::size_t i = 0; i < cells; ++i) out[i] = static_cast<float>(map.bytes[i]) * kStep;
    return Status::ok();
  }
  std::size_t at = 0;
  for (std::size_t i = 0; i < map.size; i += 2) {
    std::fill_n(out + at, map.bytes[i], static_cast<float>(map.bytes[i + 1]) * kStep);
    at += map.bytes[i];
  }
  return Status::ok();
}

}  // namespace s2d::runtime::v2x
