// The kernels against PyTorch and OpenCV on the same inputs. PyTorch's outputs come from
// tools/parity/gen_kernels.py (run by CTest before this test into S2D_PARITY_DIR); every
// supported variant, the scalar reference included, must reproduce them.

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdlib>
#include <string>

#include "kernel_test_util.hpp"
#include "s2d/kernels/kernel_table.hpp"
#include "s2d/runtime/safetensors.hpp"

namespace s2d::kernels {
namespace {

const runtime::SafetensorsFile& reference_file() {
  static const runtime::SafetensorsFile file = [] {
    const char* dir = std::getenv("S2D_PARITY_DIR");
    auto opened = runtime::SafetensorsFile::open(std::string(dir != nullptr ? dir : ".") + "/kernels.safetensors");
    if (!opened) {
      ADD_FAILURE() << opened.error().message;
      std::abort();
    }
    return std::move(opened).value();
  }();
  return file;
}

std::span<const float> tensor(const std::string& name) {
  const runtime::TensorInfo* info = reference_file().find(name);
  if (info == nullptr) {
    ADD_FAILURE() << "missing reference tensor " << name;
    return {};
  }
  const auto bytes = reference_file().bytes(*info);
  return {reinterpret_cast<const float*>(bytes.data()), bytes.size() / sizeof(float)};
}

ConstHwc map(const std::string& name) {
  const runtime::TensorInfo* info = reference_file().find(name);
  EXPECT_NE(info, nullptr) << name;
  EXPECT_EQ(info->shape.size(), 3u) << name;
  return channels_last(tensor(name).data(), info->shape[0], info->shape[1], info->shape[2]);
}

Hwc like(std::vector<float>& storage, const ConstHwc& shape_of) {
  storage.assign(static_cast<std::size_t>(shape_of.size()), test::poison_value());
  return channels_last(storage.data(), shape_of.shape(0), shape_of.shape(1), shape_of.shape(2));
}

platform::Arena& arena() {
  static platform::Arena a = std::move(platform::Arena::create(std::size_t{16} << 20)).value();
  return a;
}

class TorchParity : public ::testing::TestWithParam<Variant> {
 protected:
  const KernelTable& k() const { return kernel_table(GetParam()); }
  // Convolution sums of up to a few hundred products in another order than oneDNN's.
  static constexpr double kAtol = 1e-4, kRtol = 1e-4;
};

void conv_all_rows(const KernelTable& k, const PackedConv& plan, ConstHwc in, Hwc out) {
  ConvArgs a;
  a.plan = &plan;
  a.sources[0] = in;
  a.output = out;
  a.row_begin = 0;
  a.row_end = static_cast<int>(out.shape(0));
  k.conv(a);
}

TEST_P(TorchParity, Conv2d) {
  for (auto [name, k, s, p] : {std::tuple{"conv3x3", 3, 1, 1}, std::tuple{"conv3x3s2", 3, 2, 1},
                               std::tuple{"conv1x1", 1, 1, 0}, std::tuple{"conv5x5", 5, 1, 2}}) {
    const std::string n = name;
    const ConstHwc x = map(n + ".x"), y = map(n + ".y");
    Conv2dSpec spec;
    spec.source_channels = {static_cast<int>(x.shape(2))};
    spec.out_channels = static_cast<int>(y.shape(2));
    spec.kernel_h = spec.kernel_w = k;
    spec.stride = s;
    spec.pad_h = spec.pad_w = p;
    auto plan = pack_conv2d(spec, {tensor(n + ".weight"), tensor(n + ".bias"), nullptr, {}}, arena());
    ASSERT_TRUE(plan.has_value()) << plan.error().message;
    std::vector<float> out;
    conv_all_rows(this->k(), *plan, x, like(out, y));
    EXPECT_LE(test::worst_ratio(channels_last<const float>(out.data(), y.shape(0), y.shape(1), y.shape(2)), y, kAtol, kRtol), 1.0) << n;
  }
}

TEST_P(TorchParity, Conv2dBatchNormReluFolded) {
  const ConstHwc x = map("convbn.x"), y = map("convbn.y");
  BatchNorm bn{tensor("convbn.bn_weight"), tensor("convbn.bn_bias"), tensor("convbn.bn_running_mean"),
               tensor("convbn.bn_running_var"), 1e-5F};
  Conv2dSpec spec;
  spec.source_channels = {12};
  spec.out_channels = 16;
  spec.activation = Activation::kRelu;
  auto plan = pack_conv2d(spec, {tensor("convbn.weight"), {}, &bn, {}}, arena());
  ASSERT_TRUE(plan.has_value());
  std::vector<float> out;
  conv_all_rows(k(), *plan, x, like(out, y));
  EXPECT_LE(test::worst_ratio(channels_last<const float>(out.data(), y.shape(0), y.shape(1), y.shape(2)), y, kAtol, kRtol), 1.0);
}

TEST_P(TorchParity, ConvTranspose2dPrelu) {
  for (auto [name, kernel, padding] : {std::tuple{"deconv4x4", 4, 1}, std::tuple{"deconv2x2", 2, 0}}) {
    const std::string n = name;
    const ConstHwc x = map(n + ".x"), y = map(n + ".y");
    auto plan = pack_conv_transpose2d(static_cast<int>(x.shape(2)), static_cast<int>(y.shape(2)), kernel, padding,
                                      Activation::kPrelu,
                                      {tensor(n + ".weight"), tensor(n + ".bias"), nullptr, tensor(n + ".slopes")}, arena());
    ASSERT_TRUE(plan.has_value()) << plan.error().message;
    ASSERT_EQ(plan->out_size(static_cast<int>(x.shape(0))), y.shape(0));
    std::vector<float> out;
    const Hwc o = like(out, y);
    for (int phase = 0; phase < 4; ++phase) {
      conv_all_rows(k(), plan->phases[static_cast<std::size_t>(phase)], x, conv_transpose_phase_view(o, phase / 2, phase % 2));
    }
    EXPECT_LE(test::worst_ratio(o, y, kAtol, kRtol), 1.0) << n;
  }
}

TEST_P(TorchParity, FlowWarpIsGridSampleBorderAlignCorners) {
  const ConstHwc x = map("flow.x"), flow = map("flow.flow"), y = map("flow.y");
  std::vector<float> out;
  FlowWarpArgs a;
  a.input = x;
  a.flow = flow;
  a.output = like(out, y);
  a.row_begin = 0;
  a.row_end = static_cast<int>(y.shape(0));
  k().flow_warp(a);
  EXPECT_LE(test::worst_ratio(a.output, y, 1e-5, 1e-5), 1.0);
}

TEST_P(TorchParity, AffineWarpIsAffineGridPlusGridSampleZeros) {
  const ConstHwc x = map("flow.x");
  const auto theta = tensor("affine.theta");
  for (bool align : {false, true}) {
    const ConstHwc y = map(std::string("affine") + (align ? "1" : "0") + ".y");
    std::vector<float> out;
    AffineWarpArgs a;
    a.input = x;
    a.matrix = pixel_matrix_from_theta({theta[0], theta[1], theta[2], theta[3], theta[4], theta[5]},
                                       static_cast<int>(y.shape(0)), static_cast<int>(y.shape(1)),
                                       static_cast<int>(x.shape(0)), static_cast<int>(x.shape(1)), align);
    a.output = like(out, y);
    a.row_begin = 0;
    a.row_end = static_cast<int>(y.shape(0));
    k().affine_warp(a);
    EXPECT_LE(test::worst_ratio(a.output, y, 1e-5, 1e-4), 1.0) << "align_corners " << align;
  }
}

TEST_P(TorchParity, MultiheadAttentionWithProjections) {
  const ConstHwc y = map("mha.y");
  auto plan = pack_attention(32, 4, tensor("mha.in_proj_weight"), tensor("mha.in_proj_bias"), tensor("mha.out_proj_weight"),
                             tensor("mha.out_proj_bias"), arena());
  ASSERT_TRUE(plan.has_value()) << plan.error().message;
  std::vector<float> out, scratch(fuse_attention_scratch(static_cast<int>(y.shape(1)), 32, 4));
  FuseAttentionArgs a;
  a.plan = &*plan;
  a.agents = 4;
  for (int j = 0; j < 4; ++j) a.features[static_cast<std::size_t>(j)] = map("mha.f" + std::to_string(j));
  a.output = like(out, y);
  a.row_begin = 0;
  a.row_end = static_cast<int>(y.shape(0));
  a.scratch = scratch;
  fuse_attention(k(), a);
  EXPECT_LE(test::worst_ratio(a.output, y, kAtol, kRtol), 1.0);
}

TEST_P(TorchParity, ConfidenceWeightedAttentionWithoutProjections) {
  const ConstHwc y = map("plain.y");
  auto plan = plain_attention(32, 2);
  ASSERT_TRUE(plan.has_value());
  std::vector<float> out;
  FuseAttentionArgs a;
  a.plan = &*plan;
  a.agents = 4;
  for (int j = 0; j < 4; ++j) {
    a.features[static_cast<std::size_t>(j)] = map("mha.f" + std::to_string(j));
    a.confidence[static_cast<std::size_t>(j)] = map("plain.conf" + std::to_string(j));
  }
  a.output = like(out, y);
  a.row_begin = 0;
  a.row_end = static_cast<int>(y.shape(0));
  fuse_attention(k(), a);
  EXPECT_LE(test::worst_ratio(a.output, y, kAtol, kRtol), 1.0);
}

TEST_P(TorchParity, PoolingAndResize) {
  const ConstHwc x = map("pool.x");
  for (auto [name, kind, kernel, stride, padding] :
       {std::tuple{"pool.max2", PoolKind::kMax, 2, 2, 0}, std::tuple{"pool.max3", PoolKind::kMax, 3, 2, 1},
        std::tuple{"pool.avg3", PoolKind::kAverage, 3, 1, 1}}) {
    const ConstHwc y = map(name);
    std::vector<float> out;
    PoolArgs a;
    a.input = x;
    a.output = like(out, y);
    a.kind = kind;
    a.kernel = kernel;
    a.stride = stride;
    a.padding = padding;
    a.row_begin = 0;
    a.row_end = static_cast<int>(y.shape(0));
    k().pool(a);
    EXPECT_LE(test::worst_ratio(a.output, y, 1e-6, 1e-6), 1.0) << name;
  }
  for (auto [name, align] : {std::tuple{"resize.up0", false}, std::tuple{"resize.up1", true}, std::tuple{"resize.down0", false}}) {
    const ConstHwc y = map(name);
    std::vector<float> out;
    ResizeArgs a;
    a.input = x;
    a.output = like(out, y);
    a.align_corners = align;
    a.row_begin = 0;
    a.row_end = static_cast<int>(y.shape(0));
    k().resize(a);
    EXPECT_LE(test::worst_ratio(a.output, y, 1e-5, 1e-5), 1.0) << name;
  }
}

INSTANTIATE_TEST_SUITE_P(Variants, TorchParity, ::testing::ValuesIn(supported_variants()), test::variant_param_name);

// cv::remap and cv::warpAffine round the sampling position to 1/32 pixel (INTER_BITS = 5)
// before interpolating, so they agree with exact bilinear sampling only to within 1/64 pixel
// per axis times the slope between neighbours: 2 * (2 / 64) = 1/16 for inputs in [-1, 1].
class OpenCvParity : public ::testing::TestWithParam<Variant> {};

TEST_P(OpenCvParity, FlowWarpMatchesRemapWithReplicatedBorder) {
  const int h = 23, w = 37, c = 64;
  const auto in = test::uniform(static_cast<std::size_t>(h * w * c), 1);
  const auto flow = test::uniform(static_cast<std::size_t>(h * w * 2), 2, -6.0F, 6.0F);
  cv::Mat src(h, w, CV_32FC(c), const_cast<float*>(in.data())), map_x(h, w, CV_32FC1), map_y(h, w, CV_32FC1), dst;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      map_x.at<float>(y, x) = static_cast<float>(x) + flow[static_cast<std::size_t>((y * w + x) * 2)];
      map_y.at<float>(y, x) = static_cast<float>(y) + flow[static_cast<std::size_t>((y * w + x) * 2 + 1)];
    }
  }
  cv::remap(src, dst, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  std::vector<float> out(in.size());
  FlowWarpArgs a;
  a.input = channels_last(in.data(), h, w, c);
  a.flow = channels_last(flow.data(), h, w, 2);
  a.output = channels_last(out.data(), h, w, c);
  a.row_begin = 0;
  a.row_end = h;
  kernel_table(GetParam()).flow_warp(a);
  EXPECT_LE(test::worst_ratio(a.output, channels_last<const float>(dst.ptr<float>(), h, w, c), 1.0 / 16, 0.0), 1.0);
}

TEST_P(OpenCvParity, AffineWarpMatchesWarpAffineWithZeroBorder) {
  const int h = 19, w = 31, c = 16;
  const auto in = test::uniform(static_cast<std::size_t>(h * w * c), 3);
  const float ca = std::cos(0.7F), sa = std::sin(0.7F);
  const std::array<float, 6> m = {ca, -sa, 9.5F, sa, ca, -3.25F};
  cv::Mat src(h, w, CV_32FC(c), const_cast<float*>(in.data())), dst;
  const cv::Mat matrix = (cv::Mat_<double>(2, 3) << m[0], m[1], m[2], m[3], m[4], m[5]);
  cv::warpAffine(src, dst, matrix, cv::Size(w, h), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, 0);
  std::vector<float> out(in.size());
  AffineWarpArgs a;
  a.input = channels_last(in.data(), h, w, c);
  a.matrix = m;
  a.output = channels_last(out.data(), h, w, c);
  a.row_begin = 0;
  a.row_end = h;
  kernel_table(GetParam()).affine_warp(a);
  EXPECT_LE(test::worst_ratio(a.output, channels_last<const float>(dst.ptr<float>(), h, w, c), 1.0 / 16, 0.0), 1.0);
}

INSTANTIATE_TEST_SUITE_P(Variants, OpenCvParity, ::testing::ValuesIn(supported_variants()), test::variant_param_name);

}  // namespace
}  // namespace s2d::kernels
