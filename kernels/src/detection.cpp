// Box decoding and the exact BEV IoU of rotated boxes. Scalar and shared by every variant:
// the NMS variants differ only in how often they avoid calling bev_iou, never in its result.

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>

#include "detection_detail.hpp"
#include "s2d/kernels/detection.hpp"

namespace s2d::kernels {

namespace {

// Plain aggregates, left uninitialised where declared: bev_iou runs for every candidate pair
// of NMS, and only the first `n` vertices of a polygon are ever read.
struct Point {
  double x;
  double y;
};

// Clipping a convex polygon by a half-plane adds at most one vertex per crossing, so four
// clips of a quadrilateral stay within 4 * 2^4 vertices even if rounding makes
// near-collinear vertices cross back and forth.
constexpr int kMaxVertices = 64;

struct Polygon {
  std::array<Point, kMaxVertices> v;
  int n = 0;

  void push(Point p) noexcept {
    if (n < kMaxVertices) v[static_cast<std::size_t>(n++)] = p;
  }
};

// The corners counter-clockwise, relative to `origin` (the first box's centre), so the
// coordinates are small and the two boxes' differences keep their precision.
Polygon corners(const detail::PreparedBox& b, Point origin) noexcept {
  const double cx = b.x - origin.x;
  const double cy = b.y - origin.y;
  constexpr std::array<Point, 4> kLocal = {{{1.0, 1.0}, {-1.0, 1.0}, {-1.0, -1.0}, {1.0, -1.0}}};
  Polygon p;
  for (const Point& u : kLocal) {
    const double lx = u.x * b.hl;
    const double ly = u.y * b.hw;
    p.push({cx + b.c * lx - b.s * ly, cy + b.s * lx + b.c * ly});
  }
  return p;
}

// The part of `in` on the left of (or on) the directed line p -> q: the inside of a
// counter-clockwise clip polygon's edge (Sutherland-Hodgman).
void clip(const Polygon& in, Point p, Point q, Polygon& out) noexcept {
  out.n = 0;
  if (in.n == 0) return;
  const double ex = q.x - p.x;
  const double ey = q.y - p.y;
  const auto side = [&](Point v) { return ex * (v.y - p.y) - ey * (v.x - p.x); };
  Point prev = in.v[static_cast<std::size_t>(in.n - 1)];
  double d_prev = side(prev);
  for (int i = 0; i < in.n; ++i) {
    const Point cur = in.v[static_cast<std::size_t>(i)];
    const double d_cur = side(cur);
    // Strictly opposite signs only, so the denominator is never zero; a vertex on the line
    // is kept as it is.
    if ((d_prev < 0.0 && d_cur > 0.0) || (d_prev > 0.0 && d_cur < 0.0)) {
      const double t = d_prev / (d_prev - d_cur);
      out.push({prev.x + t * (cur.x - prev.x), prev.y + t * (cur.y - prev.y)});
    }
    if (d_cur >= 0.0) out.push(cur);
    prev = cur;
    d_prev = d_cur;
  }
}

double area(const Polygon& p) noexcept {
  double twice = 0.0;
  for (int i = 0; i < p.n; ++i) {
    const Point& a = p.v[static_cast<std::size_t>(i)];
    const Point& b = p.v[static_cast<std::size_t>((i + 1) % p.n)];
    twice += a.x * b.y - b.x * a.y;
  }
  return 0.5 * std::abs(twice);
}

}  // namespace

void decode_boxes(std::span<const Candidate> candidates, ConstHwc regression, const BoxGeometry& geometry,
                  std::span<Detection> out) noexcept {
  const std::size_t count = std::min(candidates.size(), out.size());
  const std::int64_t width = regression.shape(1);
  for (std::size_t i = 0; i < count; ++i) {
    const Candidate& c = candidates[i];
    const std::int64_t row = c.cell / width;
    const std::int64_t col = c.cell % width;
    assert(8 * (c.cls + 1) <= regression.shape(2) && "regression map lacks the candidate's class");
    const float* r = &regression(row, col, 8 * c.cls);
    Detection& d = out[i];
    d.x = geometry.x_min + (static_cast<float>(col) + 0.5F + r[0]) * geometry.cell;
    d.y = geometry.y_min + (static_cast<float>(row) + 0.5F + r[1]) * geometry.cell;
    d.z = r[2];
    d.length = std::exp(r[3]);
    d.width = std::exp(r[4]);
    d.height = std::exp(r[5]);
    d.yaw = 0.5F * std::atan2(r[6], r[7]);
    d.score = c.score;
    d.cls = c.cls;
  }
}

namespace detail {

PreparedBox prepare_box(const Detection& b) noexcept {
  PreparedBox p{};
  p.proper = std::isfinite(b.x) && std::isfinite(b.y) && std::isfinite(b.yaw) && std::isfinite(b.length) &&
             std::isfinite(b.width) && b.length > 0.0F && b.width > 0.0F;
  p.x = static_cast<double>(b.x);
  p.y = static_cast<double>(b.y);
  p.c = std::cos(static_cast<double>(b.yaw));
  p.s = std::sin(static_cast<double>(b.yaw));
  p.hl = 0.5 * static_cast<double>(b.length);
  p.hw = 0.5 * static_cast<double>(b.width);
  p.hx = p.hl * std::abs(p.c) + p.hw * std::abs(p.s);
  p.hy = p.hl * std::abs(p.s) + p.hw * std::abs(p.c);
  return p;
}

float prepared_iou(const PreparedBox& a, const PreparedBox& b) noexcept {
  if (!a.proper || !b.proper) return 0.0F;
  // Also what makes the SIMD NMS pretest exact: pairs it skips get exactly 0 here.
  if (std::abs(a.x - b.x) > a.hx + b.hx || std::abs(a.y - b.y) > a.hy + b.hy) return 0.0F;
  const Point origin{a.x, a.y};
  const Polygon clip_polygon = corners(b, origin);
  std::array<Polygon, 2> buffers;
  buffers[0] = corners(a, origin);
  std::size_t current = 0;
  for (std::size_t e = 0; e < 4 && buffers[current].n > 0; ++e) {
    clip(buffers[current], clip_polygon.v[e], clip_polygon.v[(e + 1) % 4], buffers[1 - current]);
    current = 1 - current;
  }
  const double area_a = 4.0 * a.hl * a.hw;
  const double area_b = 4.0 * b.hl * b.hw;
  const double inter = std::min(area(buffers[current]), std::min(area_a, area_b));
  const double iou = inter / (area_a + area_b - inter);
  return static_cast<float>(std::clamp(iou, 0.0, 1.0));
}

}  // namespace detail

float bev_iou(const Detection& a, const Detection& b) noexcept {
  return detail::prepared_iou(detail::prepare_box(a), detail::prepare_box(b));
}

}  // namespace s2d::kernels
