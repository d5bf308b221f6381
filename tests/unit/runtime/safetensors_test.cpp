#include "s2d/runtime/safetensors.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "test_paths.hpp"

namespace s2d::runtime {
namespace {

namespace fs = std::filesystem;

fs::path scratch() {
  static const fs::path dir = s2d::test::scratch_dir("safetensors");
  return dir;
}

std::string le64(std::uint64_t value) {
  std::string out(8, '\0');
  for (std::size_t i = 0; i < 8; ++i) out[i] = static_cast<char>((value >> (8 * i)) & 0xFF);
  return out;
}

// A file as the format lays it out: length, header, data buffer.
std::string file_bytes(std::string_view header, std::string_view data) {
  return le64(header.size()) + std::string(header) + std::string(data);
}

// Spaces after the JSON until the data buffer starts 8-byte aligned, as real writers do.
std::string padded(std::string header) {
  header.append((8 - (8 + header.size()) % 8) % 8, ' ');
  return header;
}

fs::path write_raw(const std::string& name, const std::string& bytes) {
  const fs::path path = scratch() / name;
  std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return path;
}

template <class T>
std::span<const std::byte> as_bytes(const std::vector<T>& values) {
  return std::as_bytes(std::span(values));
}

template <class T>
std::vector<T> values_of(const SafetensorsFile& file, const TensorInfo& info) {
  const std::span<const std::byte> bytes = file.bytes(info);
  std::vector<T> out(bytes.size() / sizeof(T));
  if (!bytes.empty()) std::memcpy(out.data(), bytes.data(), bytes.size());
  return out;
}

SafetensorsFile open_ok(const fs::path& path) {
  auto file = SafetensorsFile::open(path.string());
  EXPECT_TRUE(file.has_value()) << (file ? "" : file.error().message);
  return std::move(file).value();
}

std::string open_error(const fs::path& path) {
  const auto file = SafetensorsFile::open(path.string());
  EXPECT_FALSE(file.has_value()) << path;
  return file ? std::string() : file.error().message;
}

std::string python_command(const std::string& flag, const fs::path& file) {
  const fs::path script = s2d::test::source_dir() / "tools" / "python" / "s2d_safetensors.py";
  EXPECT_TRUE(fs::exists(script)) << script << " (is S2D_SOURCE_DIR set?)";
  EXPECT_TRUE(fs::exists("/usr/bin/python3")) << "python3 is a build dependency: see tools/setup.sh";
  return "/usr/bin/python3 '" + script.string() + "' " + flag + " '" + file.string() + "'";
}

// --- writing and reading back ----------------------------------------------------------------

struct Sample {
  std::vector<float> w{0.5F, -1.25F, 3.0F, 4.0F, 5.0F, 6.0F};
  std::vector<double> f64{1e300, -2.0};
  std::vector<std::int64_t> i64{-1, std::int64_t{1} << 40, 7};
  std::vector<std::uint8_t> u8{1, 2, 3, 4, 5};
  std::vector<std::uint16_t> bf16{0x3F80, 0x4000, 0xC040};  // 1, 2, -3
  std::vector<std::uint16_t> f16{0x3C00};                   // 1
  std::vector<std::int32_t> scalar{42};
  std::vector<std::uint8_t> flags{1, 0};
  std::vector<std::int16_t> i16{-300, 300};
  std::vector<std::int8_t> i8{-5};
  std::vector<float> none;

  std::vector<TensorToWrite> tensors() const {
    return {
        {"w", DType::kF32, {2, 3}, as_bytes(w)},        {"f64", DType::kF64, {2}, as_bytes(f64)},
        {"i64", DType::kI64, {3}, as_bytes(i64)},       {"u8", DType::kU8, {5}, as_bytes(u8)},
        {"bf16", DType::kBF16, {3}, as_bytes(bf16)},    {"f16", DType::kF16, {1, 1}, as_bytes(f16)},
        {"scalar", DType::kI32, {}, as_bytes(scalar)},  {"flags", DType::kBool, {2}, as_bytes(flags)},
        {"i16", DType::kI16, {2}, as_bytes(i16)},       {"i8", DType::kI8, {1}, as_bytes(i8)},
        {"empty", DType::kF32, {0, 3}, as_bytes(none)},
    };
  }
};

TEST(Safetensors, RoundTripKeepsDtypesShapesValuesAndMetadata) {
  const Sample sample;
  const std::map<std::string, std::string> metadata{{"profile", "test"}, {"note", "h\u00e9llo \u2713"}};
  const fs::path path = scratch() / "round_trip.safetensors";
  const auto written = write_safetensors(path.string(), sample.tensors(), metadata);
  ASSERT_TRUE(written.has_value()) << written.error().message;

  const SafetensorsFile file = open_ok(path);
  EXPECT_EQ(file.path(), path.string());
  EXPECT_EQ(file.tensor_count(), 11u);
  EXPECT_EQ(file.metadata(), metadata);
  std::vector<std::string> names;
  for (const TensorInfo& info : file.tensors()) names.push_back(info.name);
  EXPECT_EQ(names, (std::vector<std::string>{"bf16", "empty", "f16", "f64", "flags", "i16", "i64", "i8", "scalar", "u8",
                                             "w"}));

  for (const TensorToWrite& expected : sample.tensors()) {
    SCOPED_TRACE(expected.name);
    const TensorInfo* info = file.find(expected.name);
    ASSERT_NE(info, nullptr);
    EXPECT_EQ(info->dtype, expected.dtype);
    EXPECT_EQ(info->shape, expected.shape);
    const std::span<const std::byte> bytes = file.bytes(*info);
    ASSERT_EQ(bytes.size(), expected.data.size());
    EXPECT_EQ(info->end - info->begin, bytes.size());
    if (!bytes.empty()) {
      EXPECT_EQ(std::memcmp(bytes.data(), expected.data.data(), bytes.size()), 0);
      EXPECT_EQ(reinterpret_cast<std::uintptr_t>(bytes.data()) % dtype_size(info->dtype), 0u);
    }
  }
  EXPECT_EQ(values_of<double>(file, *file.find("f64")), sample.f64);
  EXPECT_EQ(values_of<std::int64_t>(file, *file.find("i64")), sample.i64);
  EXPECT_EQ(values_of<std::int16_t>(file, *file.find("i16")), sample.i16);
  EXPECT_EQ(file.find("scalar")->shape.size(), 0u);

  const auto w = file.f32<2>("w", {2, 3});
  ASSERT_TRUE(w.has_value()) << w.error().message;
  EXPECT_TRUE(w->is_contiguous());
  EXPECT_EQ((*w)(0, 1), -1.25F);
  EXPECT_EQ((*w)(1, 2), 6.0F);
  EXPECT_EQ(w->slice0(1)(0), 4.0F);
  const auto empty = file.f32<2>("empty", {0, 3});
  ASSERT_TRUE(empty.has_value()) << empty.error().message;
  EXPECT_TRUE(empty->empty());
}

TEST(Safetensors, WriterPadsTheHeaderSoDataStartsEightByteAligned) {
  const std::vector<std::uint8_t> one{7};
  const std::vector<double> two{1.0, 2.0};
  const fs::path path = scratch() / "padded.safetensors";
  ASSERT_TRUE(write_safetensors(path.string(),
                                {{"a", DType::kU8, {1}, as_bytes(one)}, {"z", DType::kF64, {2}, as_bytes(two)}}, {})
                  .has_value());
  std::ifstream in(path, std::ios::binary);
  std::array<unsigned char, 8> prefix{};
  in.read(reinterpret_cast<char*>(prefix.data()), 8);
  std::uint64_t length = 0;
  for (std::size_t i = 0; i < 8; ++i) length |= std::uint64_t{prefix[i]} << (8 * i);
  EXPECT_EQ((8 + length) % 8, 0u);
  EXPECT_EQ(fs::file_size(path), 8 + length + 1 + 16);

  // The F64 goes first even though "a" sorts before "z": a byte in front would misalign it.
  const SafetensorsFile file = open_ok(path);
  EXPECT_EQ(file.find("z")->begin, 0u);
  EXPECT_EQ(file.find("a")->begin, 16u);
  EXPECT_TRUE(file.metadata().empty());
}

TEST(Safetensors, WriterReplacesAnExistingFile) {
  const std::vector<float> first{1.0F};
  const std::vector<float> second{2.0F, 3.0F};
  const fs::path path = scratch() / "replaced.safetensors";
  ASSERT_TRUE(write_safetensors(path.string(), {{"x", DType::kF32, {1}, as_bytes(first)}}, {}).has_value());
  ASSERT_TRUE(write_safetensors(path.string(), {{"y", DType::kF32, {2}, as_bytes(second)}}, {}).has_value());
  const SafetensorsFile file = open_ok(path);
  EXPECT_EQ(file.find("x"), nullptr);
  ASSERT_NE(file.find("y"), nullptr);
  EXPECT_FALSE(fs::exists(path.string() + ".partial"));
}

TEST(Safetensors, WriterRefusesBadTensors) {
  const std::vector<float> five(5);
  const std::vector<float> six(6);
  const std::string path = (scratch() / "refused.safetensors").string();
  const auto wrong_size = write_safetensors(path, {{"w", DType::kF32, {2, 3}, as_bytes(five)}}, {});
  ASSERT_FALSE(wrong_size.has_value());
  EXPECT_EQ(wrong_size.error().message, path + ": tensor 'w': shape [2,3] of F32 needs 24 bytes, data has 20");

  const auto twice =
      write_safetensors(path, {{"w", DType::kF32, {6}, as_bytes(six)}, {"w", DType::kF32, {6}, as_bytes(six)}}, {});
  ASSERT_FALSE(twice.has_value());
  EXPECT_NE(twice.error().message.find("tensor 'w': appears more than once"), std::string::npos);

  const auto reserved = write_safetensors(path, {{"__metadata__", DType::kF32, {6}, as_bytes(six)}}, {});
  ASSERT_FALSE(reserved.has_value());
  EXPECT_NE(reserved.error().message.find("reserved"), std::string::npos);

  const auto negative = write_safetensors(path, {{"w", DType::kF32, {-1, 6}, as_bytes(six)}}, {});
  ASSERT_FALSE(negative.has_value());
  EXPECT_NE(negative.error().message.find("negative"), std::string::npos);
  EXPECT_FALSE(fs::exists(path));
}

TEST(Safetensors, WriterReportsAnUnwritablePath) {
  const std::vector<float> one{1.0F};
  const std::string path = (scratch() / "no" / "such" / "dir.safetensors").string();
  const auto written = write_safetensors(path, {{"x", DType::kF32, {1}, as_bytes(one)}}, {});
  ASSERT_FALSE(written.has_value());
  EXPECT_EQ(written.error().message.rfind(path + ": cannot create", 0), 0u) << written.error().message;
}

TEST(Safetensors, MoveKeepsTheMappingAndItsViews) {
  const std::vector<float> values{1.0F, 2.0F};
  const fs::path path = scratch() / "move.safetensors";
  ASSERT_TRUE(write_safetensors(path.string(), {{"v", DType::kF32, {2}, as_bytes(values)}}, {}).has_value());
  SafetensorsFile original = open_ok(path);
  const auto view = original.f32<1>("v", {2});
  ASSERT_TRUE(view.has_value());
  SafetensorsFile moved = std::move(original);
  EXPECT_EQ((*view)(1), 2.0F);  // the mapping moved, it was not copied
  EXPECT_EQ(moved.tensor_count(), 1u);
  SafetensorsFile other = open_ok(path);
  other = std::move(moved);
  EXPECT_EQ((*view)(0), 1.0F);
  ASSERT_NE(other.find("v"), nullptr);
  EXPECT_EQ(reinterpret_cast<const float*>(other.bytes(*other.find("v")).data()), view->data());
}

// --- the f32 accessor ------------------------------------------------------------------------

TEST(Safetensors, F32AccessorNamesWhatDiffers) {
  const std::vector<float> w(6, 1.0F);
  const std::vector<std::uint16_t> h{0x3C00, 0x3C00};
  const fs::path path = scratch() / "accessor.safetensors";
  ASSERT_TRUE(write_safetensors(path.string(),
                                {{"w", DType::kF32, {2, 3}, as_bytes(w)}, {"h", DType::kF16, {2}, as_bytes(h)}}, {})
                  .has_value());
  const SafetensorsFile file = open_ok(path);
  const std::string prefix = path.string() + ": ";

  const auto missing = file.f32<1>("nope", {2});
  ASSERT_FALSE(missing.has_value());
  EXPECT_EQ(missing.error().message, prefix + "tensor 'nope' not found");

  const auto half = file.f32<1>("h", {2});
  ASSERT_FALSE(half.has_value());
  EXPECT_EQ(half.error().message, prefix + "tensor 'h' is F16, expected F32");

  const auto transposed = file.f32<2>("w", {3, 2});
  ASSERT_FALSE(transposed.has_value());
  EXPECT_EQ(transposed.error().message, prefix + "tensor 'w' has shape [2,3], expected [3,2]");

  const auto flat = file.f32<1>("w", {6});
  ASSERT_FALSE(flat.has_value());
  EXPECT_EQ(flat.error().message, prefix + "tensor 'w' has shape [2,3], expected [6]");

  EXPECT_EQ(file.find("nope"), nullptr);
  EXPECT_EQ(file.find(""), nullptr);
  EXPECT_EQ(file.find("zzz"), nullptr);
}

// --- hand-crafted files that must be accepted ------------------------------------------------

TEST(Safetensors, AcceptsAHeaderPaddedWithSpaces) {
  const std::string header = R"({"b":{"dtype":"U8","shape":[2],"data_offsets":[0,2]}})" + std::string(13, ' ');
  const SafetensorsFile file = open_ok(write_raw("spaces.safetensors", file_bytes(header, "\x05\x06")));
  ASSERT_EQ(file.tensor_count(), 1u);
  EXPECT_EQ(values_of<std::uint8_t>(file, file.tensors()[0]), (std::vector<std::uint8_t>{5, 6}));
}

TEST(Safetensors, AcceptsAFileWithoutTensors) {
  const SafetensorsFile bare = open_ok(write_raw("bare.safetensors", file_bytes("{}", "")));
  EXPECT_EQ(bare.tensor_count(), 0u);
  EXPECT_TRUE(bare.tensors().empty());
  const SafetensorsFile meta =
      open_ok(write_raw("meta.safetensors", file_bytes(R"({"__metadata__":{"format":"pt"}})", "")));
  EXPECT_EQ(meta.tensor_count(), 0u);
  EXPECT_EQ(meta.metadata().at("format"), "pt");
}

TEST(Safetensors, AcceptsEmptyTensorsAnywhere) {
  // An empty F32 after one byte sits at an odd offset, but has no bytes to misread.
  const std::string header = padded(R"({"a":{"dtype":"U8","shape":[1],"data_offsets":[0,1]},)"
                                    R"("e":{"dtype":"F32","shape":[0,3],"data_offsets":[1,1]},)"
                                    R"("z":{"dtype":"F32","shape":[0],"data_offsets":[0,0]}})");
  const SafetensorsFile file = open_ok(write_raw("empty_tensors.safetensors", file_bytes(header, "\x01")));
  EXPECT_EQ(file.tensor_count(), 3u);
  EXPECT_TRUE(file.bytes(*file.find("e")).empty());
}

TEST(Safetensors, IgnoresUnknownFieldsOfATensor) {
  const std::string header = padded(R"({"b":{"dtype":"U8","shape":[1],"data_offsets":[0,1],"extra":true}})");
  EXPECT_EQ(open_ok(write_raw("extra.safetensors", file_bytes(header, "\x01"))).tensor_count(), 1u);
}

// --- hand-crafted files that must be refused -------------------------------------------------

TEST(Safetensors, MissingFileIsNamed) {
  const std::string path = (scratch() / "does_not_exist.safetensors").string();
  EXPECT_EQ(open_error(path), path + ": file not found");
}

TEST(Safetensors, DirectoryIsRefused) {
  const fs::path dir = scratch() / "a_directory";
  fs::create_directories(dir);
  EXPECT_EQ(open_error(dir), dir.string() + ": not a regular file");
}

TEST(Safetensors, EmptyFileIsTruncated) {
  const fs::path path = write_raw("empty.safetensors", "");
  EXPECT_EQ(open_error(path), path.string() + ": truncated: 0 bytes, a safetensors file needs at least 8");
}

struct BadFile {
  const char* name;
  std::string bytes;
  const char* message;  // a substring of the error, after the path
};

void PrintTo(const BadFile& bad, std::ostream* out) { *out << bad.name; }

std::string one_tensor(std::string_view entry) { return padded(R"({"w":)" + std::string(entry) + "}"); }

const std::string kF32Pair = std::string(8, '\0');

const BadFile kBadFiles[] = {
    {"Truncated", "\x01\x02\x03\x04\x05", "truncated: 5 bytes, a safetensors file needs at least 8"},
    {"HeaderPastEnd", le64(123456) + std::string(92, ' '), "header length 123456 exceeds file size 100"},
    {"HeaderOneBytePastEnd", le64(3) + "{}", "header length 3 exceeds file size 10"},
    {"HeaderOverLimit", le64(200ULL << 20) + "{}", "header length 209715200 exceeds the limit of 104857600 bytes"},
    {"EmptyHeader", file_bytes("", ""), "corrupt header: "},
    {"NotJson", file_bytes(R"({"w": {"dtype")", ""), "corrupt header: [json.exception.parse_error"},
    {"NotAnObject", file_bytes("[1,2]   ", ""), "corrupt header: not a JSON object"},
    {"InvalidUtf8", file_bytes("{\"\xff\":1}", ""), "corrupt header: "},
    {"TrailingGarbageInHeader", file_bytes("{} x", ""), "corrupt header: "},
    {"DuplicateName",
     file_bytes(padded(R"({"w":{"dtype":"U8","shape":[1],"data_offsets":[0,1]},)"
                       R"("w":{"dtype":"U8","shape":[1],"data_offsets":[0,1]}})"),
                "\x01"),
     "corrupt header: 'w' appears more than once"},
    {"EntryNotObject", file_bytes(one_tensor("3"), ""), "tensor 'w': entry is not an object: 3"},
    {"UnknownDtype", file_bytes(one_tensor(R"({"dtype":"F99","shape":[2],"data_offsets":[0,8]})"), kF32Pair),
     "tensor 'w': unknown dtype 'F99'"},
    {"LowercaseDtype", file_bytes(one_tensor(R"({"dtype":"f32","shape":[2],"data_offsets":[0,8]})"), kF32Pair),
     "tensor 'w': unknown dtype 'f32'"},
    {"DtypeNotString", file_bytes(one_tensor(R"({"dtype":4,"shape":[2],"data_offsets":[0,8]})"), kF32Pair),
     "tensor 'w': dtype missing or not a string"},
    {"DtypeMissing", file_bytes(one_tensor(R"({"shape":[2],"data_offsets":[0,8]})"), kF32Pair),
     "tensor 'w': dtype missing or not a string"},
    {"ShapeMissing", file_bytes(one_tensor(R"({"dtype":"F32","data_offsets":[0,8]})"), kF32Pair),
     "tensor 'w': shape missing or not an array"},
    {"ShapeNotArray", file_bytes(one_tensor(R"({"dtype":"F32","shape":2,"data_offsets":[0,8]})"), kF32Pair),
     "tensor 'w': shape missing or not an array"},
    {"ShapeFractional", file_bytes(one_tensor(R"({"dtype":"F32","shape":[2.5],"data_offsets":[0,8]})"), kF32Pair),
     "tensor 'w': shape [2.5] has an extent that is not a non-negative integer"},
    {"ShapeNegative", file_bytes(one_tensor(R"({"dtype":"F32","shape":[-2],"data_offsets":[0,8]})"), kF32Pair),
     "tensor 'w': shape [-2] has an extent that is not a non-negative integer"},
    {"ShapeString", file_bytes(one_tensor(R"({"dtype":"F32","shape":["2"],"data_offsets":[0,8]})"), kF32Pair),
     "tensor 'w': shape [\"2\"] has an extent"},
    {"ShapeTooLarge",
     file_bytes(one_tensor(R"({"dtype":"F32","shape":[9223372036854775808],"data_offsets":[0,8]})"), kF32Pair),
     "has an extent that is not a non-negative integer"},
    {"ShapeOverflows",
     file_bytes(one_tensor(R"({"dtype":"F32","shape":[4294967296,4294967296,4],"data_offsets":[0,8]})"), kF32Pair),
     "tensor 'w': shape [4294967296,4294967296,4] of F32 overflows"},
    {"OffsetsMissing", file_bytes(one_tensor(R"({"dtype":"F32","shape":[2]})"), kF32Pair),
     "tensor 'w': data_offsets must be [begin, end], two non-negative integers; got nothing"},
    {"OffsetsOneInt", file_bytes(one_tensor(R"({"dtype":"F32","shape":[2],"data_offsets":[8]})"), kF32Pair),
     "tensor 'w': data_offsets must be [begin, end], two non-negative integers; got [8]"},
    {"OffsetsThreeInts", file_bytes(one_tensor(R"({"dtype":"F32","shape":[2],"data_offsets":[0,4,8]})"), kF32Pair),
     "data_offsets must be [begin, end]"},
    {"OffsetsFractional", file_bytes(one_tensor(R"({"dtype":"F32","shape":[2],"data_offsets":[0,8.0]})"), kF32Pair),
     "data_offsets must be [begin, end]"},
    {"OffsetsNegative", file_bytes(one_tensor(R"({"dtype":"F32","shape":[2],"data_offsets":[-8,0]})"), kF32Pair),
     "data_offsets must be [begin, end]"},
    {"OffsetsReversed", file_bytes(one_tensor(R"({"dtype":"F32","shape":[2],"data_offsets":[8,0]})"), kF32Pair),
     "tensor 'w': data_offsets [8, 0] have begin > end"},
    {"SizeMismatch",
     file_bytes(one_tensor(R"({"dtype":"F32","shape":[2,3],"data_offsets":[0,20]})"), std::string(20, '\0')),
     "tensor 'w': shape [2,3] of F32 needs 24 bytes, data_offsets give 20"},
    {"OutsideBuffer",
     file_bytes(one_tensor(R"({"dtype":"F32","shape":[2],"data_offsets":[0,8]})"), std::string(4, '\0')),
     "tensor 'w': data_offsets [0, 8] lie outside the data buffer of 4 bytes"},
    {"Overlap",
     file_bytes(padded(R"({"a":{"dtype":"U8","shape":[4],"data_offsets":[0,4]},)"
                       R"("b":{"dtype":"U8","shape":[4],"data_offsets":[2,6]}})"),
                "abcdef"),
     "tensors 'a' and 'b' overlap: data_offsets [0, 4] and [2, 6]"},
    {"SameRangeTwice",
     file_bytes(padded(R"({"a":{"dtype":"U8","shape":[4],"data_offsets":[0,4]},)"
                       R"("b":{"dtype":"I32","shape":[1],"data_offsets":[0,4]}})"),
                "abcd"),
     "tensors 'a' and 'b' overlap"},
    {"EmptyTensorInsideAnother",
     file_bytes(padded(R"({"a":{"dtype":"U8","shape":[4],"data_offsets":[0,4]},)"
                       R"("b":{"dtype":"U8","shape":[0],"data_offsets":[2,2]}})"),
                "abcd"),
     "tensors 'a' and 'b' overlap"},
    {"Hole",
     file_bytes(padded(R"({"a":{"dtype":"U8","shape":[2],"data_offsets":[0,2]},)"
                       R"("b":{"dtype":"U8","shape":[2],"data_offsets":[4,6]}})"),
                "abcdef"),
     "hole in the data buffer: bytes [2, 4) after tensor 'a' belong to no tensor (next is 'b')"},
    {"HoleAtStart", file_bytes(padded(R"({"a":{"dtype":"U8","shape":[2],"data_offsets":[2,4]}})"), "abcd"),
     "hole in the data buffer: bytes [0, 2) at the start"},
    {"TrailingBytes", file_bytes(padded(R"({"a":{"dtype":"U8","shape":[2],"data_offsets":[0,2]}})"), "abcde"),
     "3 trailing bytes [2, 5) of the data buffer belong to no tensor"},
    {"BytesWithoutTensors", file_bytes("{}", "xyz"), "3 trailing bytes [0, 3)"},
    {"MisalignedAfterTensor",
     file_bytes(padded(R"({"a":{"dtype":"U8","shape":[2],"data_offsets":[0,2]},)"
                       R"("w":{"dtype":"F32","shape":[1],"data_offsets":[2,6]}})"),
                "abcdef"),
     "tensor 'w': data at data_offsets begin 2 (file offset "},
    {"MisalignedByHeader", file_bytes(R"({"w":{"dtype":"F64","shape":[1],"data_offsets":[0,8]}}    )", kF32Pair),
     "tensor 'w': data at data_offsets begin 0 (file offset 66) is misaligned for F64, which needs 8-byte alignment"},
    {"MetadataNotString", file_bytes(padded(R"({"__metadata__":{"ok":"yes","k":1}})"), ""),
     "metadata 'k' is not a string: 1"},
    {"MetadataNested", file_bytes(padded(R"({"__metadata__":{"k":{"a":"b"}}})"), ""), "metadata 'k' is not a string"},
    {"MetadataNotObject", file_bytes(padded(R"({"__metadata__":"x"})"), ""), "__metadata__ is not an object"},
};

class SafetensorsRefuses : public ::testing::TestWithParam<BadFile> {};

TEST_P(SafetensorsRefuses, WithAMessageThatStartsWithThePath) {
  const BadFile& bad = GetParam();
  const fs::path path = write_raw(std::string(bad.name) + ".safetensors", bad.bytes);
  const std::string message = open_error(path);
  EXPECT_EQ(message.rfind(path.string() + ": ", 0), 0u) << message;
  EXPECT_NE(message.find(bad.message), std::string::npos) << message;
}

INSTANTIATE_TEST_SUITE_P(BadFiles, SafetensorsRefuses, ::testing::ValuesIn(kBadFiles),
                         [](const ::testing::TestParamInfo<BadFile>& param) { return std::string(param.param.name); });

TEST(Safetensors, MisalignedMessageNamesDtypeAndOffset) {
  const std::string header = padded(R"({"a":{"dtype":"U8","shape":[2],"data_offsets":[0,2]},)"
                                    R"("w":{"dtype":"F32","shape":[1],"data_offsets":[2,6]}})");
  const fs::path path = write_raw("misaligned.safetensors", file_bytes(header, "abcdef"));
  const std::string offset = std::to_string(8 + header.size() + 2);
  EXPECT_EQ(open_error(path), path.string() + ": tensor 'w': data at data_offsets begin 2 (file offset " + offset +
                                  ") is misaligned for F32, which needs 4-byte alignment");
}

// --- against an independent implementation ---------------------------------------------------

TEST(Safetensors, ReadsAFileWrittenByThePythonWriter) {
  const fs::path path = scratch() / "from_python.safetensors";
  ASSERT_EQ(std::system(python_command("--selftest-write", path).c_str()), 0);
  const SafetensorsFile file = open_ok(path);
  EXPECT_EQ(file.tensor_count(), 2u);
  EXPECT_EQ(file.metadata(), (std::map<std::string, std::string>{{"profile", "test"}}));

  const auto w = file.f32<2>("w", {2, 3});
  ASSERT_TRUE(w.has_value()) << w.error().message;
  for (std::int64_t r = 0; r < 2; ++r) {
    for (std::int64_t c = 0; c < 3; ++c) EXPECT_EQ((*w)(r, c), static_cast<float>(r * 3 + c));
  }
  const TensorInfo* idx = file.find("idx");
  ASSERT_NE(idx, nullptr);
  EXPECT_EQ(idx->dtype, DType::kI64);
  EXPECT_EQ(idx->shape, (std::vector<std::int64_t>{4}));
  EXPECT_EQ(values_of<std::int64_t>(file, *idx), (std::vector<std::int64_t>{10, 20, 30, 40}));
}

TEST(Safetensors, PythonReaderAcceptsWhatTheWriterWrites) {
  const std::vector<float> w{0.0F, 1.0F, 2.0F, 3.0F, 4.0F, 5.0F};
  const std::vector<std::int64_t> idx{10, 20, 30, 40};
  const fs::path path = scratch() / "for_python.safetensors";
  ASSERT_TRUE(write_safetensors(path.string(),
                                {{"w", DType::kF32, {2, 3}, as_bytes(w)}, {"idx", DType::kI64, {4}, as_bytes(idx)}},
                                {{"profile", "test"}})
                  .has_value());
  EXPECT_EQ(std::system(python_command("--selftest-read", path).c_str()), 0);

  // And the check has teeth: one value off and the Python side refuses.
  const std::vector<std::int64_t> off{10, 20, 30, 41};
  ASSERT_TRUE(write_safetensors(path.string(),
                                {{"w", DType::kF32, {2, 3}, as_bytes(w)}, {"idx", DType::kI64, {4}, as_bytes(off)}},
                                {{"profile", "test"}})
                  .has_value());
  EXPECT_NE(std::system((python_command("--selftest-read", path) + " 2>/dev/null").c_str()), 0);
}

}  // namespace
}  // namespace s2d::runtime
