#include <cmath>

#include "reference.hpp"

namespace s2d::kernels::reference {

namespace {

void attention(const AttentionCoreArgs& a) noexcept {
  const auto channels = static_cast<int>(a.query.shape(2));
  const int d = channels / a.heads;
  const float scale = 1.0F / std::sqrt(static_cast<float>(d));
  for (int y = a.row_begin; y < a.row_end; ++y) {
    for (int x = 0; x < static_cast<int>(a.query.shape(1)); ++x) {
      const float* q = &a.query(y, x, 0);
      float* out = &a.output(y, x, 0);
      for (int h = 0; h < a.heads; ++h) {
        float score[kMaxAgents];
        float top = -INFINITY;
        for (int j = 0; j < a.agents; ++j) {
          const float* k = &a.keys[static_cast<std::size_t>(j)](y, x, 0);
          float dot = 0.0F;
          for (int i = h * d; i < (h + 1) * d; ++i) dot += q[i] * k[i];
          score[j] = dot * scale;
          top = std::max(top, score[j]);
        }
        float sum = 0.0F;
        for (int j = 0; j < a.agents; ++j) {
          score[j] = std::exp(score[j] - top);
          sum += score[j];
        }
        for (int i = h * d; i < (h + 1) * d; ++i) out[i] = 0.0F;
        for (int j = 0; j < a.agents; ++j) {
          const auto uj = static_cast<std::size_t>(j);
          const float confidence = a.confidence[uj].empty() ? 1.0F : a.confidence[uj](y, x, 0);
          const float weight = score[j] / sum * confidence;
          const float* v = &a.values[uj](y, x, 0);
          for (int i = h * d; i < (h + 1) * d; ++i) out[i] += weight * v[i];
        }
      }
    }
  }
}

}  // namespace

void fill_attention(KernelTable& table) noexcept { table.attention = &attention; }

}  // namespace s2d::kernels::reference
