#include "bench/cases_eigen.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <memory>
#include <string>

namespace s2d::tools::bench {

namespace {

using RowMajor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct Im2colConv {
  int h, w, c;
  std::vector<float> input, columns, weights, output;

  Im2colConv(int height, int width, int channels)
      : h(height), w(width), c(channels), input(static_cast<std::size_t>(h * w * c), 0.5F),
        columns(static_cast<std::size_t>(h) * static_cast<std::size_t>(w) * 9 * static_cast<std::size_t>(c)),
        weights(static_cast<std::size_t>(9 * c * c), 0.01F), output(static_cast<std::size_t>(h * w * c)) {}

  // Rows [begin, end) of the output: their im2col rows, then one GEMM.
  void run(int begin, int end) {
    const int k = 9 * c;
    for (int y = begin; y < end; ++y) {
      for (int x = 0; x < w; ++x) {
        float* dst = &columns[(static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)) * static_cast<std::size_t>(k)];
        for (int t = 0; t < 9; ++t) {
          const int iy = y + t / 3 - 1, ix = x + t % 3 - 1;
          float* d = dst + t * c;
          if (iy < 0 || iy >= h || ix < 0 || ix >= w) {
            std::fill(d, d + c, 0.0F);
          } else {
            std::copy_n(&input[(static_cast<std::size_t>(iy) * static_cast<std::size_t>(w) + static_cast<std::size_t>(ix)) * static_cast<std::size_t>(c)], c, d);
          }
        }
      }
    }
    const auto rows = static_cast<Eigen::Index>(end - begin) * w;
    const std::size_t first = static_cast<std::size_t>(begin) * static_cast<std::size_t>(w);
    Eigen::Map<const RowMajor> a(&columns[first * static_cast<std::size_t>(k)], rows, k);
    Eigen::Map<const RowMajor> b(weights.data(), k, c);
    Eigen::Map<RowMajor> o(&output[first * static_cast<std::size_t>(c)], rows, c);
    o.noalias() = a * b;
  }
};

}  // namespace

std::vector<BenchCase> eigen_cases(bool quick) {
  std::vector<BenchCase> cases;
#if defined(__x86_64__)
  if (!__builtin_cpu_supports("avx512f")) return cases;
  Eigen::setNbThreads(1);
  for (auto [h, w] : quick ? std::vector<std::pair<int, int>>{{96, 288}} : std::vector<std::pair<int, int>>{{96, 288}, {192, 576}}) {
    auto conv = std::make_shared<Im2colConv>(h, w, 64);
    BenchCase bc;
    bc.name = "conv3x3_64_64_eigen_im2col";
    bc.shape = std::to_string(h) + "x" + std::to_string(w) + "x64";
    bc.flops = 2.0 * h * w * 64 * 64 * 9;
    bc.limit = "fma";
    bc.run = [conv, h](int part, int parts) {
      const auto [begin, end] = share(h, part, parts);
      conv->run(begin, end);
    };
    cases.push_back(bc);
  }
#else
  (void)quick;
#endif
  return cases;
}

}  // namespace s2d::tools::bench
