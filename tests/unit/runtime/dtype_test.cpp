#include "s2d/runtime/dtype.hpp"

#include <gtest/gtest.h>

namespace s2d::runtime {
namespace {

TEST(DType, SizesFollowTheElementWidth) {
  EXPECT_EQ(dtype_size(DType::kF64), 8u);
  EXPECT_EQ(dtype_size(DType::kI64), 8u);
  EXPECT_EQ(dtype_size(DType::kF32), 4u);
  EXPECT_EQ(dtype_size(DType::kI32), 4u);
  EXPECT_EQ(dtype_size(DType::kF16), 2u);
  EXPECT_EQ(dtype_size(DType::kBF16), 2u);
  EXPECT_EQ(dtype_size(DType::kI16), 2u);
  EXPECT_EQ(dtype_size(DType::kI8), 1u);
  EXPECT_EQ(dtype_size(DType::kU8), 1u);
  EXPECT_EQ(dtype_size(DType::kBool), 1u);
  static_assert(dtype_size(DType::kF32) == sizeof(float));
}

TEST(DType, NamesRoundTrip) {
  const std::array all{DType::kF32, DType::kF16, DType::kBF16, DType::kF64, DType::kI8,
                       DType::kU8,  DType::kI16, DType::kI32,  DType::kI64, DType::kBool};
  for (DType dtype : all) {
    const std::optional<DType> parsed = parse_dtype(dtype_name(dtype));
    ASSERT_TRUE(parsed.has_value()) << dtype_name(dtype);
    EXPECT_EQ(*parsed, dtype);
  }
  EXPECT_STREQ(dtype_name(DType::kBF16), "BF16");
  EXPECT_STREQ(dtype_name(DType::kBool), "BOOL");
  static_assert(parse_dtype("I64") == DType::kI64);
}

TEST(DType, ParseRejectsOtherSpellings) {
  EXPECT_FALSE(parse_dtype("f32").has_value());  // the format is case-sensitive
  EXPECT_FALSE(parse_dtype("F99").has_value());
  EXPECT_FALSE(parse_dtype("").has_value());
  EXPECT_FALSE(parse_dtype("F32 ").has_value());
  EXPECT_FALSE(parse_dtype("F8_E4M3").has_value());  // valid safetensors, not supported here
}

}  // namespace
}  // namespace s2d::runtime
