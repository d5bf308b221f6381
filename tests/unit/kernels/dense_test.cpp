#include "s2d/kernels/dense.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "kernel_test_util.hpp"
#include "s2d/kernels/kernel_table.hpp"
#include "s2d/platform/alloc_counter.hpp"

namespace s2d::kernels {
namespace {

using test::is_poison;
using test::poison_value;
using test::uniform;

// A span of n floats inside a poisoned buffer, with guards to check that nothing outside it
// is written and that all of it is.
class PoisonedSpan {
 public:
  explicit PoisonedSpan(std::size_t n, std::size_t guard = 37) : n_(n), guard_(guard), storage_(n + 2 * guard, poison_value()) {}
  [[nodiscard]] std::span<float> span() { return std::span(storage_).subspan(guard_, n_); }
  [[nodiscard]] std::span<const float> cspan() const { return std::span(storage_).subspan(guard_, n_); }
  [[nodiscard]] std::size_t damage() const {
    std::size_t d = 0;
    for (std::size_t i = 0; i < storage_.size(); ++i) d += (i < guard_ || i >= guard_ + n_) && !is_poison(storage_[i]) ? 1U : 0U;
    return d;
  }
  [[nodiscard]] std::size_t unwritten() const {
    std::size_t u = 0;
    for (float v : cspan()) u += is_poison(v) ? 1U : 0U;
    return u;
  }

 private:
  std::size_t n_, guard_;
  std::vector<float> storage_;
};

double activate(double v, Activation a, double slope) {
  switch (a) {
    case Activation::kNone: return v;
    case Activation::kRelu: return v > 0 ? v : 0.0;
    case Activation::kPrelu: return v > 0 ? v : v * slope;
    case Activation::kSigmoid: return 1.0 / (1.0 + std::exp(-v));
  }
  return v;
}

double sig(double v) { return 1.0 / (1.0 + std::exp(-v)); }

struct LinearCase {
  int batch, in, out;
  Activation act;
  bool bias;
  int slopes;  // 0, 1 or out
};

const std::vector<LinearCase>& linear_cases() {
  static const std::vector<LinearCase> all = {
      {1, 64, 32, Activation::kRelu, true, 0},   {3, 37, 19, Activation::kNone, true, 0},
      {2, 5, 7, Activation::kSigmoid, false, 0}, {4, 1, 1, Activation::kNone, true, 0},
      {1, 130, 9, Activation::kPrelu, true, 1},  {2, 17, 23, Activation::kPrelu, true, 23},
      {5, 256, 128, Activation::kRelu, true, 0}, {1, 3, 4, Activation::kSigmoid, true, 0},
  };
  return all;
}

struct LinearData {
  std::vector<float> x, w, b, slopes;
};

LinearData linear_data(const LinearCase& c, std::uint32_t seed) {
  const float scale = 1.0F / std::sqrt(static_cast<float>(c.in));  // PyTorch's init range
  LinearData d;
  d.x = uniform(static_cast<std::size_t>(c.batch * c.in), seed, -2.0F, 2.0F);
  d.w = uniform(static_cast<std::size_t>(c.out * c.in), seed + 1, -scale, scale);
  if (c.bias) d.b = uniform(static_cast<std::size_t>(c.out), seed + 2, -scale, scale);
  if (c.slopes > 0) d.slopes = uniform(static_cast<std::size_t>(c.slopes), seed + 3, 0.0F, 0.5F);
  return d;
}

void run_linear(const KernelTable& t, const LinearCase& c, const LinearData& d, std::span<float> y) {
  LinearArgs args;
  args.x = d.x;
  args.weight = d.w;
  args.bias = d.b;
  args.batch = c.batch;
  args.in = c.in;
  args.out = c.out;
  args.activation = c.act;
  args.slopes = d.slopes;
  args.y = y;
  t.linear(args);
}

class Dense : public ::testing::TestWithParam<Variant> {};

// Every variant against nn.Linear's formula in double precision.
TEST_P(Dense, LinearMatchesTheTextbookFormula) {
  const KernelTable& t = kernel_table(GetParam());
  std::uint32_t seed = 1;
  for (const LinearCase& c : linear_cases()) {
    const LinearData d = linear_data(c, seed += 4);
    PoisonedSpan y(static_cast<std::size_t>(c.batch * c.out));
    run_linear(t, c, d, y.span());
    for (int b = 0; b < c.batch; ++b)
      for (int o = 0; o < c.out; ++o) {
        double acc = c.bias ? static_cast<double>(d.b[static_cast<std::size_t>(o)]) : 0.0;
        for (int i = 0; i < c.in; ++i) {
          acc += static_cast<double>(d.w[static_cast<std::size_t>(o * c.in + i)]) *
                 static_cast<double>(d.x[static_cast<std::size_t>(b * c.in + i)]);
        }
        const double slope = c.slopes == 0 ? 0.0 : static_cast<double>(d.slopes[c.slopes == 1 ? 0 : static_cast<std::size_t>(o)]);
        const double expected = activate(acc, c.act, slope);
        EXPECT_NEAR(y.cspan()[static_cast<std::size_t>(b * c.out + o)], expected, 1e-5 * (1.0 + std::abs(expected)))
            << c.in << "->" << c.out << " b" << b << " o" << o;
      }
    EXPECT_EQ(y.damage(), 0u);
    EXPECT_EQ(y.unwritten(), 0u);
  }
}

struct GruCase {
  int batch, input, hidden;
  bool bias;
};

struct GruData {
  std::vector<float> x, h, w_ih, w_hh, b_ih, b_hh;
};

GruData gru_data(const GruCase& c, std::uint32_t seed) {
  const float k = 1.0F / std::sqrt(static_cast<float>(c.hidden));
  const auto h3 = static_cast<std::size_t>(3 * c.hidden);
  GruData d;
  d.x = uniform(static_cast<std::size_t>(c.batch * c.input), seed, -2.0F, 2.0F);
  d.h = uniform(static_cast<std::size_t>(c.batch * c.hidden), seed + 1, -1.0F, 1.0F);
  d.w_ih = uniform(h3 * static_cast<std::size_t>(c.input), seed + 2, -k, k);
  d.w_hh = uniform(h3 * static_cast<std::size_t>(c.hidden), seed + 3, -k, k);
  if (c.bias) {
    d.b_ih = uniform(h3, seed + 4, -k, k);
    d.b_hh = uniform(h3, seed + 5, -k, k);
  }
  return d;
}

void run_gru(const KernelTable& t, const GruCase& c, const GruData& d, std::span<float> scratch, std::span<float> h_out) {
  GruCellArgs args;
  args.x = d.x;
  args.h = d.h;
  args.weight_ih = d.w_ih;
  args.weight_hh = d.w_hh;
  args.bias_ih = d.b_ih;
  args.bias_hh = d.b_hh;
  args.batch = c.batch;
  args.input = c.input;
  args.hidden = c.hidden;
  args.scratch = scratch;
  args.h_out = h_out;
  t.gru_cell(args);
}

const std::vector<GruCase>& gru_cases() {
  static const std::vector<GruCase> all = {{1, 64, 64, true}, {3, 13, 21, true}, {2, 7, 5, false}, {1, 1, 1, true},
                                           {4, 33, 17, true}, {1, 128, 256, true}};
  return all;
}

// Every variant against nn.GRUCell's equations, spelt out in double precision: gates r, z,
// n, the reset applied to (W_hn h + b_hn).
TEST_P(Dense, GruCellMatchesTheTextbookFormula) {
  const KernelTable& t = kernel_table(GetParam());
  std::uint32_t seed = 100;
  for (const GruCase& c : gru_cases()) {
    const GruData d = gru_data(c, seed += 6);
    PoisonedSpan scratch(static_cast<std::size_t>(6 * c.hidden)), h_out(static_cast<std::size_t>(c.batch * c.hidden));
    run_gru(t, c, d, scratch.span(), h_out.span());
    const auto at = [](const std::vector<float>& v, int i) { return static_cast<double>(v[static_cast<std::size_t>(i)]); };
    const auto row = [&](const std::vector<float>& w, const std::vector<float>& x, int cols, int r, int b) {
      double acc = 0.0;
      for (int i = 0; i < cols; ++i) acc += at(w, r * cols + i) * at(x, b * cols + i);
      return acc;
    };
    const auto bias = [&](const std::vector<float>& v, int i) { return v.empty() ? 0.0 : at(v, i); };
    const int hd = c.hidden;
    for (int b = 0; b < c.batch; ++b)
      for (int k = 0; k < hd; ++k) {
        const double r = sig(row(d.w_ih, d.x, c.input, k, b) + bias(d.b_ih, k) + row(d.w_hh, d.h, hd, k, b) + bias(d.b_hh, k));
        const double z = sig(row(d.w_ih, d.x, c.input, hd + k, b) + bias(d.b_ih, hd + k) + row(d.w_hh, d.h, hd, hd + k, b) +
                             bias(d.b_hh, hd + k));
        const double n = std::tanh(row(d.w_ih, d.x, c.input, 2 * hd + k, b) + bias(d.b_ih, 2 * hd + k) +
                                   r * (row(d.w_hh, d.h, hd, 2 * hd + k, b) + bias(d.b_hh, 2 * hd + k)));
        const double expected = (1.0 - z) * n + z * static_cast<double>(d.h[static_cast<std::size_t>(b * hd + k)]);
        EXPECT_NEAR(h_out.cspan()[static_cast<std::size_t>(b * hd + k)], expected, 1e-5) << c.input << "/" << hd << " b" << b << " k" << k;
      }
    EXPECT_EQ(h_out.damage(), 0u);
    EXPECT_EQ(h_out.unwritten(), 0u);
    EXPECT_EQ(scratch.damage(), 0u);
  }
}

TEST_P(Dense, MatchesTheScalarReference) {
  const KernelTable& simd = kernel_table(GetParam());
  const KernelTable& scalar = kernel_table(Variant::kScalar);
  std::uint32_t seed = 300;
  for (const LinearCase& c : linear_cases()) {
    const LinearData d = linear_data(c, seed += 4);
    PoisonedSpan expected(static_cast<std::size_t>(c.batch * c.out)), actual(static_cast<std::size_t>(c.batch * c.out));
    run_linear(scalar, c, d, expected.span());
    run_linear(simd, c, d, actual.span());
    for (std::size_t i = 0; i < actual.cspan().size(); ++i) {
      EXPECT_NEAR(actual.cspan()[i], expected.cspan()[i], 1e-5F * (1.0F + std::abs(expected.cspan()[i])));
    }
    EXPECT_EQ(actual.damage(), 0u);
  }
  for (const GruCase& c : gru_cases()) {
    const GruData d = gru_data(c, seed += 6);
    PoisonedSpan scratch(static_cast<std::size_t>(6 * c.hidden));
    PoisonedSpan expected(static_cast<std::size_t>(c.batch * c.hidden)), actual(static_cast<std::size_t>(c.batch * c.hidden));
    run_gru(scalar, c, d, scratch.span(), expected.span());
    run_gru(simd, c, d, scratch.span(), actual.span());
    for (std::size_t i = 0; i < actual.cspan().size(); ++i) EXPECT_NEAR(actual.cspan()[i], expected.cspan()[i], 2e-6F);
    EXPECT_EQ(actual.damage(), 0u);
    EXPECT_EQ(scratch.damage(), 0u);
  }
}

INSTANTIATE_TEST_SUITE_P(Variants, Dense, ::testing::ValuesIn(supported_variants()), test::variant_param_name);

TEST(DenseKernels, CallsDoNotAllocate) {
  ASSERT_TRUE(platform::counting_active()) << "the allocation hooks are not linked: the counts below would be vacuous";
  const LinearCase lc{2, 96, 33, Activation::kPrelu, true, 33};
  const LinearData ld = linear_data(lc, 1);
  const GruCase gc{2, 40, 37, true};
  const GruData gd = gru_data(gc, 2);
  std::vector<float> y(static_cast<std::size_t>(lc.batch * lc.out)), scratch(6 * 37), h_out(2 * 37);
  for (Variant v : supported_variants()) {
    const KernelTable& t = kernel_table(v);
    const platform::AllocationScope scope;
    run_linear(t, lc, ld, y);
    run_gru(t, gc, gd, scratch, h_out);
    const std::uint64_t allocations = scope.count();
    EXPECT_EQ(allocations, 0u) << variant_name(v);
  }
}

}  // namespace
}  // namespace s2d::kernels
