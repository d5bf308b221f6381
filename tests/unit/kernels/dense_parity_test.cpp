// nn.Linear and nn.GRUCell against PyTorch: tools/parity/gen_dense.py (run by the CTest
// fixture kernels_parity_dense_data) writes inputs, parameters and torch's outputs; every
// variant must reproduce the outputs to 1e-5.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <sstream>
#include <string>

#include "s2d/kernels/dense.hpp"
#include "s2d/kernels/kernel_table.hpp"
#include "s2d/runtime/safetensors.hpp"

namespace s2d::kernels {
namespace {

constexpr double kTolerance = 1e-5;

struct Tensor {
  std::span<const float> values;
  std::vector<std::int64_t> shape;
  [[nodiscard]] int dim(std::size_t axis) const { return static_cast<int>(shape.at(axis)); }
};

// An F32 tensor of the file, or an empty one when the layer has no such parameter.
Tensor tensor(const runtime::SafetensorsFile& file, const std::string& name) {
  const runtime::TensorInfo* info = file.find(name);
  if (info == nullptr) return {};
  EXPECT_EQ(info->dtype, runtime::DType::kF32) << name;
  const std::span<const std::byte> bytes = file.bytes(*info);
  // open() checked the alignment of every tensor.
  return {{reinterpret_cast<const float*>(bytes.data()), bytes.size() / sizeof(float)}, info->shape};
}

Activation activation_of(const std::string& name) {
  if (name == "relu") return Activation::kRelu;
  if (name == "prelu") return Activation::kPrelu;
  if (name == "sigmoid") return Activation::kSigmoid;
  EXPECT_EQ(name, "none");
  return Activation::kNone;
}

double worst_error(std::span<const float> actual, std::span<const float> expected) {
  EXPECT_EQ(actual.size(), expected.size());
  double worst = 0.0;
  for (std::size_t i = 0; i < std::min(actual.size(), expected.size()); ++i) {
    const double e = std::abs(static_cast<double>(actual[i]) - static_cast<double>(expected[i]));
    worst = std::isnan(e) ? 1e30 : std::max(worst, e);
  }
  return worst;
}

std::vector<float> run_linear(const KernelTable& t, const runtime::SafetensorsFile& f, const std::string& c) {
  const Tensor x = tensor(f, c + ".x"), w = tensor(f, c + ".weight"), b = tensor(f, c + ".bias"), s = tensor(f, c + ".slopes");
  std::vector<float> y(static_cast<std::size_t>(x.dim(0) * w.dim(0)));
  LinearArgs args;
  args.x = x.values;
  args.weight = w.values;
  args.bias = b.values;
  args.slopes = s.values;
  args.batch = x.dim(0);
  args.in = w.dim(1);
  args.out = w.dim(0);
  args.activation = activation_of(f.metadata().at(c + ".activation"));
  args.y = y;
  t.linear(args);
  return y;
}

std::vector<float> run_gru(const KernelTable& t, const runtime::SafetensorsFile& f, const std::string& c) {
  const Tensor x = tensor(f, c + ".x"), h = tensor(f, c + ".h");
  const int hidden = h.dim(1);
  std::vector<float> h_out(h.values.size()), scratch(static_cast<std::size_t>(6 * hidden));
  GruCellArgs args;
  args.x = x.values;
  args.h = h.values;
  args.weight_ih = tensor(f, c + ".weight_ih").values;
  args.weight_hh = tensor(f, c + ".weight_hh").values;
  args.bias_ih = tensor(f, c + ".bias_ih").values;
  args.bias_hh = tensor(f, c + ".bias_hh").values;
  args.batch = x.dim(0);
  args.input = x.dim(1);
  args.hidden = hidden;
  args.scratch = scratch;
  args.h_out = h_out;
  t.gru_cell(args);
  return h_out;
}

TEST(DenseParity, LinearAndGruCellMatchPyTorch) {
  const char* path = std::getenv("S2D_DENSE_PARITY_FILE");
  ASSERT_NE(path, nullptr) << "S2D_DENSE_PARITY_FILE is not set: run through CTest (fixture kernels_parity_dense_data)";
  auto file = runtime::SafetensorsFile::open(path);
  ASSERT_TRUE(file.has_value()) << file.error().message;
  const auto& metadata = file->metadata();
  ASSERT_TRUE(metadata.contains("cases"));
  std::stringstream names(metadata.at("cases"));
  std::vector<std::string> cases;
  for (std::string c; std::getline(names, c, ',');) cases.push_back(c);
  ASSERT_EQ(cases.size(), 10u);
  for (Variant v : supported_variants()) {
    const KernelTable& t = kernel_table(v);
    for (const std::string& c : cases) {
      const std::string kind = metadata.at(c + ".kind");
      const bool linear = kind == "linear";
      const std::vector<float> actual = linear ? run_linear(t, *file, c) : run_gru(t, *file, c);
      const double error = worst_error(actual, tensor(*file, c + (linear ? ".y" : ".h_out")).values);
      EXPECT_LE(error, kTolerance) << variant_name(v) << " " << c;
      std::printf("%-7s %-24s max |c++ - torch| = %.2e\n", variant_name(v), c.c_str(), error);
    }
  }
}

}  // namespace
}  // namespace s2d::kernels
