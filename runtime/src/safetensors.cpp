#include "s2d/runtime/safetensors.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <initializer_list>
#include <limits>
#include <optional>
#include <set>
#include <tuple>
#include <utility>

namespace s2d::runtime {

using platform::Expected;
using platform::InitError;
using platform::unexpected;
using Json = nlohmann::json;

namespace {

constexpr std::size_t kLengthPrefix = 8;
constexpr std::string_view kMetadataKey = "__metadata__";

platform::Unexpected<InitError> fail(const std::string& path, const std::string& what) {
  return unexpected(InitError{path + ": " + what});
}

// Built by appending rather than with `"'" + ... + "'"`: GCC 12 at -O3 reports a false
// -Wrestrict on a string literal prepended to a temporary std::string (GCC bug 105651).
std::string joined(std::initializer_list<std::string_view> parts) {
  std::string out;
  for (std::string_view part : parts) out += part;
  return out;
}

std::string in_quotes(std::string_view name) { return joined({"'", name, "'"}); }

std::string range_string(std::size_t begin, std::size_t end) {
  return joined({"[", std::to_string(begin), ", ", std::to_string(end), "]"});
}

// Byte ranges of the buffer that no tensor claims, half-open like data_offsets.
std::string byte_range(std::size_t begin, std::size_t end) {
  return joined({"[", std::to_string(begin), ", ", std::to_string(end), ")"});
}

std::uint64_t read_le64(const std::byte* p) noexcept {
  std::uint64_t value = 0;
  for (std::size_t i = 0; i < 8; ++i) value |= std::to_integer<std::uint64_t>(p[i]) << (8 * i);
  return value;
}

// JSON integers that are >= 0 (and fit in 64 bits). nlohmann stores them as unsigned, except
// "-0", which it stores as a signed zero.
std::optional<std::uint64_t> as_count(const Json& value) {
  if (value.is_number_unsigned()) return value.get<std::uint64_t>();
  if (value.is_number_integer() && value.get<std::int64_t>() >= 0) return value.get<std::uint64_t>();
  return std::nullopt;
}

// Bytes the shape needs, or nullopt when the product overflows.
std::optional<std::size_t> byte_size(DType dtype, std::span<const std::int64_t> shape) noexcept {
  std::size_t bytes = dtype_size(dtype);
  for (std::int64_t extent : shape) {
    if (extent < 0 || __builtin_mul_overflow(bytes, static_cast<std::size_t>(extent), &bytes)) return std::nullopt;
  }
  return bytes;
}

struct Header {
  std::size_t length = 0;  // N, the JSON bytes after the length prefix
  std::vector<TensorInfo> tensors;
  std::map<std::string, std::string> metadata;
};

// The first error in one tensor's entry, or nullopt when the entry is well-formed and lies
// inside the buffer, aligned for its dtype. `data_start` is the buffer's offset in the file.
std::optional<std::string> parse_tensor(const std::string& name, const Json& entry, std::size_t data_start,
                                        std::size_t data_size, TensorInfo& out) {
  const std::string tensor = "tensor " + in_quotes(name) + ": ";
  if (!entry.is_object()) return tensor + "entry is not an object: " + entry.dump();
  out.name = name;

  const auto dtype = entry.find("dtype");
  if (dtype == entry.end() || !dtype->is_string()) return tensor + "dtype missing or not a string";
  const std::optional<DType> parsed = parse_dtype(dtype->get_ref<const std::string&>());
  if (!parsed) return tensor + "unknown dtype " + in_quotes(dtype->get_ref<const std::string&>());
  out.dtype = *parsed;

  const auto shape = entry.find("shape");
  if (shape == entry.end() || !shape->is_array()) return tensor + "shape missing or not an array";
  for (const Json& extent : *shape) {
    const std::optional<std::uint64_t> value = as_count(extent);
    if (!value || *value > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
      return tensor + "shape " + shape->dump() + " has an extent that is not a non-negative integer";
    }
    out.shape.push_back(static_cast<std::int64_t>(*value));
  }

  const auto offsets = entry.find("data_offsets");
  std::optional<std::uint64_t> begin;
  std::optional<std::uint64_t> end;
  if (offsets != entry.end() && offsets->is_array() && offsets->size() == 2) {
    begin = as_count((*offsets)[0]);
    end = as_count((*offsets)[1]);
  }
  if (!begin || !end) {
    const std::string got = offsets == entry.end() ? "nothing" : offsets->dump();
    return tensor + "data_offsets must be [begin, end], two non-negative integers; got " + got;
  }
  if (*begin > *end) return tensor + "data_offsets " + range_string(*begin, *end) + " have begin > end";
  out.begin = *begin;
  out.end = *end;

  const std::optional<std::size_t> needed = byte_size(out.dtype, out.shape);
  const std::string described = "shape " + shape_string(out.shape) + " of " + dtype_name(out.dtype);
  if (!needed) return tensor + described + " overflows 64 bits of bytes";
  if (*needed != *end - *begin) {
    return tensor + described + " needs " + std::to_string(*needed) + " bytes, data_offsets give " +
           std::to_string(*end - *begin);
  }
  if (*end > data_size) {
    return tensor + "data_offsets " + range_string(*begin, *end) + " lie outside the data buffer of " +
           std::to_string(data_size) + " bytes";
  }
  // The mapping starts on a page boundary, so a file offset's alignment is the alignment the
  // view will have in memory. An empty tensor has no bytes to read, so no alignment to keep.
  const std::size_t file_offset = data_start + out.begin;
  const std::size_t alignment = dtype_size(out.dtype);
  if (out.begin != out.end && file_offset % alignment != 0) {
    return tensor + "data at data_offsets begin " + std::to_string(out.begin) + " (file offset " +
           std::to_string(file_offset) + ") is misaligned for " + dtype_name(out.dtype) + ", which needs " +
           std::to_string(alignment) + "-byte alignment";
  }
  return std::nullopt;
}

std::optional<std::string> parse_metadata(const Json& object, std::map<std::string, std::string>& out) {
  if (!object.is_object()) return "__metadata__ is not an object: " + object.dump();
  for (const auto& [key, value] : object.items()) {
    if (!value.is_string()) return "metadata " + in_quotes(key) + " is not a string: " + value.dump();
    out.emplace(key, value.get<std::string>());
  }
  return std::nullopt;
}

// The format forbids holes and overlaps so that a file has one reading: every byte after the
// header belongs to exactly one tensor.
std::optional<std::string> check_coverage(const std::vector<TensorInfo>& tensors, std::size_t data_size) {
  std::vector<const TensorInfo*> by_offset;
  by_offset.reserve(tensors.size());
  for (const TensorInfo& info : tensors) by_offset.push_back(&info);
  std::sort(by_offset.begin(), by_offset.end(), [](const TensorInfo* a, const TensorInfo* b) {
    return std::tie(a->begin, a->end, a->name) < std::tie(b->begin, b->end, b->name);
  });
  std::size_t covered = 0;
  const TensorInfo* previous = nullptr;
  for (const TensorInfo* info : by_offset) {
    if (info->begin < covered) {
      return "tensors " + in_quotes(previous->name) + " and " + in_quotes(info->name) + " overlap: data_offsets " +
             range_string(previous->begin, previous->end) + " and " + range_string(info->begin, info->end);
    }
    if (info->begin > covered) {
      const std::string after = previous == nullptr ? "at the start" : "after tensor " + in_quotes(previous->name);
      return "hole in the data buffer: bytes " + byte_range(covered, info->begin) + " " + after +
             " belong to no tensor (next is " + in_quotes(info->name) + ")";
    }
    covered = info->end;
    previous = info;
  }
  if (covered < data_size) {
    return std::to_string(data_size - covered) + " trailing bytes " + byte_range(covered, data_size) +
           " of the data buffer belong to no tensor";
  }
  return std::nullopt;
}

// The header as a JSON object, or what is wrong with it.
std::optional<std::string> parse_json(std::string_view text, Json& out) {
  // nlohmann keeps the last of duplicate keys silently; a duplicate tensor name would lose a
  // tensor without a word, so the parse callback looks for them.
  std::set<std::string> names;
  std::string duplicate;
  const auto find_duplicates = [&](int depth, Json::parse_event_t event, Json& parsed) {
    if (depth == 1 && event == Json::parse_event_t::key && !names.insert(parsed.get<std::string>()).second) {
      duplicate = parsed.get<std::string>();
    }
    return true;
  };
  try {
    out = Json::parse(text.begin(), text.end(), find_duplicates);
  } catch (const Json::exception& error) {
    return error.what();
  }
  if (!out.is_object()) return "not a JSON object";
  if (!duplicate.empty()) return in_quotes(duplicate) + " appears more than once";
  return std::nullopt;
}

Expected<Header, InitError> parse_header(const std::string& path, std::span<const std::byte> file) {
  Header header;
  const std::uint64_t length = read_le64(file.data());
  if (length > SafetensorsFile::kMaxHeaderBytes) {
    return fail(path, "header length " + std::to_string(length) + " exceeds the limit of " +
                          std::to_string(SafetensorsFile::kMaxHeaderBytes) + " bytes");
  }
  if (length > file.size() - kLengthPrefix) {
    return fail(path, "header length " + std::to_string(length) + " exceeds file size " + std::to_string(file.size()) +
                          " (with the 8-byte length before it)");
  }
  header.length = static_cast<std::size_t>(length);
  const std::size_t data_start = kLengthPrefix + header.length;
  const std::size_t data_size = file.size() - data_start;
  const auto* text = reinterpret_cast<const char*>(file.data() + kLengthPrefix);

  Json json;
  if (auto problem = parse_json({text, header.length}, json)) return fail(path, "corrupt header: " + *problem);

  for (const auto& [key, value] : json.items()) {
    std::optional<std::string> problem;
    if (key == kMetadataKey) {
      problem = parse_metadata(value, header.metadata);
    } else {
      problem = parse_tensor(key, value, data_start, data_size, header.tensors.emplace_back());
    }
    if (problem) return fail(path, *problem);
  }
  if (auto problem = check_coverage(header.tensors, data_size)) return fail(path, *problem);
  std::sort(header.tensors.begin(), header.tensors.end(),
            [](const TensorInfo& a, const TensorInfo& b) { return a.name < b.name; });
  return header;
}

}  // namespace

std::string shape_string(std::span<const std::int64_t> shape) {
  std::string out = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) out += ",";
    out += std::to_string(shape[i]);
  }
  return out + "]";
}

Expected<SafetensorsFile, InitError> SafetensorsFile::open(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT) return fail(path, "file not found");
    return fail(path, std::string("cannot open: ") + std::strerror(errno));
  }
  struct stat info {};
  if (fstat(fd, &info) != 0 || !S_ISREG(info.st_mode)) {
    ::close(fd);
    return fail(path, "not a regular file");
  }
  const auto size = static_cast<std::size_t>(info.st_size);
  if (size < kLengthPrefix) {
    ::close(fd);
    return fail(path, "truncated: " + std::to_string(size) + " bytes, a safetensors file needs at least 8");
  }
  // MAP_POPULATE reads the whole file in now: weights are mapped at init, and a first touch
  // of a page on the cycle path would be a page fault, often with disk I/O behind it. (The
  // kernel may still reclaim clean file pages later unless the process has locked its
  // memory; platform's realtime setup does that with mlockall(MCL_CURRENT | MCL_FUTURE).)
  // MAP_PRIVATE with PROT_READ: nobody writes through the mapping, and if the file changes
  // on disk later, the reader is not meant to see it.
  void* map = mmap(nullptr, size, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
  const int map_errno = errno;
  ::close(fd);  // the mapping keeps the file alive
  if (map == MAP_FAILED) {
    return fail(path, "cannot map " + std::to_string(size) + " bytes: " + std::strerror(map_errno));
  }

  SafetensorsFile file;
  file.path_ = path;
  file.map_ = map;
  file.map_size_ = size;
  auto header = parse_header(path, {static_cast<const std::byte*>(map), size});
  if (!header) return unexpected(header.error());
  file.data_ = static_cast<const std::byte*>(map) + kLengthPrefix + header->length;
  file.tensors_ = std::move(header->tensors);
  file.metadata_ = std::move(header->metadata);
  return file;
}

SafetensorsFile::SafetensorsFile(SafetensorsFile&& other) noexcept
    : path_(std::move(other.path_)),
      map_(std::exchange(other.map_, nullptr)),
      map_size_(std::exchange(other.map_size_, 0)),
      data_(std::exchange(other.data_, nullptr)),
      tensors_(std::move(other.tensors_)),
      metadata_(std::move(other.metadata_)) {}

SafetensorsFile& SafetensorsFile::operator=(SafetensorsFile&& other) noexcept {
  if (this != &other) {
    unmap();
    path_ = std::move(other.path_);
    map_ = std::exchange(other.map_, nullptr);
    map_size_ = std::exchange(other.map_size_, 0);
    data_ = std::exchange(other.data_, nullptr);
    tensors_ = std::move(other.tensors_);
    metadata_ = std::move(other.metadata_);
  }
  return *this;
}

SafetensorsFile::~SafetensorsFile() { unmap(); }

void SafetensorsFile::unmap() noexcept {
  if (map_ != nullptr) munmap(map_, map_size_);
  map_ = nullptr;
  map_size_ = 0;
  data_ = nullptr;
}

const TensorInfo* SafetensorsFile::find(std::string_view name) const noexcept {
  const auto it = std::lower_bound(tensors_.begin(), tensors_.end(), name,
                                   [](const TensorInfo& info, std::string_view key) { return info.name < key; });
  return it != tensors_.end() && it->name == name ? &*it : nullptr;
}

Expected<const TensorInfo*, InitError> SafetensorsFile::checked(std::string_view name, DType dtype,
                                                                std::span<const std::int64_t> expected_shape) const {
  const TensorInfo* info = find(name);
  const auto tensor = [name] { return "tensor " + in_quotes(name); };  // composed only on failure
  if (info == nullptr) return fail(path_, tensor() + " not found");
  if (info->dtype != dtype) {
    return fail(path_, tensor() + " is " + dtype_name(info->dtype) + ", expected " + dtype_name(dtype));
  }
  if (!std::equal(info->shape.begin(), info->shape.end(), expected_shape.begin(), expected_shape.end())) {
    return fail(path_,
                tensor() + " has shape " + shape_string(info->shape) + ", expected " + shape_string(expected_shape));
  }
  return info;
}

namespace {

bool write_all(std::FILE* out, const void* data, std::size_t size) noexcept {
  return size == 0 || std::fwrite(data, 1, size, out) == size;
}

// Writes to `temporary`, then renames it over `path`, so a reader never sees half a file.
std::optional<std::string> write_file(const std::string& path, const std::string& header,
                                      const std::vector<const TensorToWrite*>& order) {
  const std::string temporary = path + ".partial";
  std::FILE* out = std::fopen(temporary.c_str(), "wb");
  if (out == nullptr) return "cannot create " + temporary + ": " + std::strerror(errno);
  std::array<unsigned char, kLengthPrefix> prefix{};
  for (std::size_t i = 0; i < kLengthPrefix; ++i) prefix[i] = static_cast<unsigned char>(header.size() >> (8 * i));
  bool ok = write_all(out, prefix.data(), prefix.size()) && write_all(out, header.data(), header.size());
  for (const TensorToWrite* tensor : order) ok = ok && write_all(out, tensor->data.data(), tensor->data.size());
  int error = ok ? 0 : errno;
  if (std::fclose(out) != 0 && ok) {
    ok = false;
    error = errno;
  }
  if (ok && std::rename(temporary.c_str(), path.c_str()) != 0) {
    ok = false;
    error = errno;
  }
  if (!ok) {
    std::remove(temporary.c_str());
    return std::string("cannot write: ") + std::strerror(error);
  }
  return std::nullopt;
}

}  // namespace

Expected<void, InitError> write_safetensors(const std::string& path, const std::vector<TensorToWrite>& tensors,
                                            const std::map<std::string, std::string>& metadata) {
  std::set<std::string_view> names;
  std::vector<const TensorToWrite*> order;
  for (const TensorToWrite& tensor : tensors) {
    const std::string prefix = "tensor " + in_quotes(tensor.name) + ": ";
    if (tensor.name == kMetadataKey) return fail(path, prefix + "the name is reserved for metadata");
    if (!names.insert(tensor.name).second) return fail(path, prefix + "appears more than once");
    const std::optional<std::size_t> needed = byte_size(tensor.dtype, tensor.shape);
    const std::string described = "shape " + shape_string(tensor.shape) + " of " + dtype_name(tensor.dtype);
    if (!needed) return fail(path, prefix + described + " has a negative extent or overflows");
    if (*needed != tensor.data.size()) {
      return fail(path, prefix + described + " needs " + std::to_string(*needed) + " bytes, data has " +
                            std::to_string(tensor.data.size()));
    }
    order.push_back(&tensor);
  }
  // Largest elements first, then by name: element sizes are powers of two, so each tensor
  // then begins at a multiple of its own element size, aligned without padding (which the
  // format would reject as a hole).
  std::sort(order.begin(), order.end(), [](const TensorToWrite* a, const TensorToWrite* b) {
    const std::size_t size_a = dtype_size(a->dtype);
    const std::size_t size_b = dtype_size(b->dtype);
    return size_a != size_b ? size_a > size_b : a->name < b->name;
  });

  Json header = Json::object();
  std::size_t offset = 0;
  for (const TensorToWrite* tensor : order) {
    Json entry = Json::object();
    entry["dtype"] = dtype_name(tensor->dtype);
    entry["shape"] = tensor->shape;
    entry["data_offsets"] = Json::array({offset, offset + tensor->data.size()});
    header[tensor->name] = std::move(entry);
    offset += tensor->data.size();
  }
  if (!metadata.empty()) header[std::string(kMetadataKey)] = metadata;
  std::string text;
  try {
    text = header.dump();
  } catch (const Json::exception& error) {
    return fail(path, std::string("cannot encode the header: ") + error.what());
  }
  // Spaces after the JSON until the data buffer starts at a multiple of 8 bytes: the mapping
  // is page-aligned, so the F64/I64 tensors at the front, and every tensor after them, are
  // aligned in memory and can be viewed in place as typed arrays.
  text.append((kLengthPrefix - text.size() % kLengthPrefix) % kLengthPrefix, ' ');
  if (auto problem = write_file(path, text, order)) return fail(path, *problem);
  return {};
}

}  // namespace s2d::runtime
