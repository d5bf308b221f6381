#pragma once
// Weights in the safetensors format: an 8-byte little-endian header length N, N bytes of
// JSON naming each tensor's dtype, shape and byte range, then the bytes of all tensors.
// Files are mapped read-only and prefaulted at init; views into them stay valid, without
// copies and without page faults on the cycle path, for as long as the SafetensorsFile
// lives. Everything a file claims is validated at open(), so later reads need no checks.

#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "s2d/platform/status.hpp"
#include "s2d/kernels/tensor.hpp"
#include "s2d/runtime/dtype.hpp"

namespace s2d::runtime {

struct TensorInfo {
  std::string name;
  DType dtype = DType::kF32;
  std::vector<std::int64_t> shape;
  // Byte range [begin, end) within the data buffer that follows the header.
  std::size_t begin = 0;
  std::size_t end = 0;
};

class SafetensorsFile {
 public:
  // Headers larger than this are refused before parsing: real ones are kilobytes, and a
  // corrupt length must not make the parser chew through a multi-gigabyte file.
  static constexpr std::uint64_t kMaxHeaderBytes = 100ULL << 20;

  [[nodiscard]] static platform::Expected<SafetensorsFile, platform::InitError> open(const std::string& path);

  SafetensorsFile(SafetensorsFile&& other) noexcept;
  SafetensorsFile& operator=(SafetensorsFile&& other) noexcept;
  SafetensorsFile(const SafetensorsFile&) = delete;
  SafetensorsFile& operator=(const SafetensorsFile&) = delete;
  ~SafetensorsFile();

  [[nodiscard]] const std::string& path() const noexcept { return path_; }
  [[nodiscard]] std::size_t tensor_count() const noexcept { return tensors_.size(); }
  // Sorted by name.
  [[nodiscard]] std::span<const TensorInfo> tensors() const noexcept { return tensors_; }
  // nullptr when the file has no tensor of that name.
  [[nodiscard]] const TensorInfo* find(std::string_view name) const noexcept;
  [[nodiscard]] const std::map<std::string, std::string>& metadata() const noexcept { return metadata_; }
  // The tensor's bytes in the mapping, aligned for its dtype. `info` must come from this file.
  [[nodiscard]] std::span<const std::byte> bytes(const TensorInfo& info) const noexcept {
    return {data_ + info.begin, info.end - info.begin};
  }

  // The common case of loading a weight: an F32 tensor of a known shape, as a row-major view
  // into the mapping. Any difference from what the caller expects is an init error.
  template <std::size_t Rank>
  [[nodiscard]] platform::Expected<kernels::TensorView<const float, Rank>, platform::InitError> f32(
      std::string_view name, const std::array<std::int64_t, Rank>& expected_shape) const {
    auto info = checked(name, DType::kF32, expected_shape);
    if (!info) return platform::unexpected(info.error());
    // open() checked the alignment, and the mapping holds no other objects that a float
    // could alias.
    const auto* first = reinterpret_cast<const float*>(bytes(**info).data());
    return kernels::TensorView<const float, Rank>::contiguous(first, expected_shape);
  }

 private:
  SafetensorsFile() noexcept = default;
  [[nodiscard]] platform::Expected<const TensorInfo*, platform::InitError> checked(
      std::string_view name, DType dtype, std::span<const std::int64_t> expected_shape) const;
  void unmap() noexcept;

  std::string path_;
  void* map_ = nullptr;
  std::size_t map_size_ = 0;
  const std::byte* data_ = nullptr;  // first byte after the header, inside the mapping
  std::vector<TensorInfo> tensors_;
  std::map<std::string, std::string> metadata_;
};

struct TensorToWrite {
  std::string name;
  DType dtype = DType::kF32;
  std::vector<std::int64_t> shape;
  std::span<const std::byte> data;  // exactly dtype_size(dtype) * product(shape) bytes
};

// Writes a safetensors file that SafetensorsFile::open() (and the reference implementation)
// accepts: every tensor aligned for its dtype, no holes. Init-time and tools only: it
// allocates and does blocking I/O. The file appears under `path` only once fully written.
[[nodiscard]] platform::Expected<void, platform::InitError> write_safetensors(
    const std::string& path, const std::vector<TensorToWrite>& tensors,
    const std::map<std::string, std::string>& metadata);

// "[2,3]": the spelling of shapes in error messages.
[[nodiscard]] std::string shape_string(std::span<const std::int64_t> shape);

}  // namespace s2d::runtime
