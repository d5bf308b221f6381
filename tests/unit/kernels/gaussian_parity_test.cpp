// Gaussian5 against OpenCV: cv::filter2D with the same 5 x 5 kernel, BORDER_CONSTANT 0
// (OpenCV also correlates, anchor at the centre), on random maps of awkward shapes.

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>

#include "kernel_test_util.hpp"
#include "s2d/kernels/confidence.hpp"
#include "s2d/kernels/kernel_table.hpp"

namespace s2d::kernels {
namespace {

constexpr double kTolerance = 1e-5;

TEST(GaussianParity, MatchesOpenCvFilter2D) {
  GaussianKernel ramp{};  // asymmetric: pins the orientation, not just the values
  for (std::size_t i = 0; i < ramp.size(); ++i) ramp[i] = 0.004F * static_cast<float>(i + 1);
  const std::vector<std::pair<const char*, GaussianKernel>> kernels = {
      {"sigma1", where2comm_gaussian(1.0F)}, {"sigma2", where2comm_gaussian(2.0F)}, {"ramp", ramp}};
  struct Shape {
    int h, w;
  };
  std::uint32_t seed = 1;
  for (const Shape s : {Shape{192, 576}, Shape{1, 1}, Shape{1, 7}, Shape{1, 600}, Shape{9, 1}, Shape{600, 1}, Shape{2, 3},
                        Shape{7, 33}, Shape{31, 257}, Shape{96, 288}}) {
    std::vector<float> values = test::uniform(static_cast<std::size_t>(s.h * s.w), seed++, 0.0F, 1.0F);
    const cv::Mat src(s.h, s.w, CV_32F, values.data());
    for (const auto& [name, k] : kernels) {
      GaussianKernel taps = k;  // cv::Mat wants mutable memory
      const cv::Mat kernel(5, 5, CV_32F, taps.data());
      cv::Mat expected;
      cv::filter2D(src, expected, CV_32F, kernel, cv::Point(-1, -1), 0.0, cv::BORDER_CONSTANT);
      for (Variant v : supported_variants()) {
        std::vector<float> out(values.size(), test::poison_value());
        Gaussian5Args args;
        args.in = channels_last<const float>(values.data(), s.h, s.w, 1);
        args.out = channels_last(out.data(), s.h, s.w, 1);
        args.kernel = &k;
        kernel_table(v).gaussian5(args);
        double worst = 0.0;
        for (int y = 0; y < s.h; ++y)
          for (int x = 0; x < s.w; ++x) {
            const double e = std::abs(static_cast<double>(out[static_cast<std::size_t>(y * s.w + x)]) -
                                      static_cast<double>(expected.at<float>(y, x)));
            worst = std::isnan(e) ? 1e30 : std::max(worst, e);
          }
        EXPECT_LE(worst, kTolerance) << variant_name(v) << " " << name << " " << s.h << "x" << s.w;
      }
    }
  }
}

}  // namespace
}  // namespace s2d::kernels
