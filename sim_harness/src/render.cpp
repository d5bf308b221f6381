#include "s2d/sim_harness/render.hpp"

#include "s2d/sim_harness/town.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>

namespace s2d::sim {

namespace {

// Pixel coordinates go to OpenCV in fixed point with this many fractional bits, so thin
// lines and small boxes land where they are instead of on the nearest whole pixel.
constexpr int kShift = 4;
constexpr double kFixed = 1 << kShift;

cv::Scalar bgr(Rgb c) noexcept { return {static_cast<double>(c.b), static_cast<double>(c.g), static_cast<double>(c.r)}; }

cv::Point fixed(Vec2 pixel) noexcept {
  return {static_cast<int>(std::lround(pixel.x * kFixed)), static_cast<int>(std::lround(pixel.y * kFixed))};
}

InitError error(std::string message) { return InitError{"render: " + std::move(message)}; }

// A header over the canvas's own bytes: no copy, OpenCV draws in place.
cv::Mat view(std::vector<std::uint8_t>& bytes, int width, int height) { return cv::Mat(height, width, CV_8UC3, bytes.data()); }

int thickness_px(double width_m, double mpp) noexcept {
  return width_m <= 0.0 ? 1 : std::max(1, static_cast<int>(std::lround(width_m / mpp)));
}

}  // namespace

Canvas::Canvas(Bounds2 region, double mpp, int width, int height)
    : region_(region), mpp_(mpp), width_(width), height_(height), bgr_(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 3, 0) {}

Expected<Canvas, InitError> Canvas::create(Bounds2 region, double metres_per_pixel) {
  if (!(metres_per_pixel > 0.0)) return platform::unexpected(error("metres per pixel must be positive"));
  const double w = (region.max.x - region.min.x) / metres_per_pixel, h = (region.max.y - region.min.y) / metres_per_pixel;
  if (!(w >= 1.0 && h >= 1.0 && w <= 20000.0 && h <= 20000.0)) {
    char buffer[128];
    std::snprintf(buffer, sizeof buffer, "a canvas of %.0f x %.0f pixels is outside [1, 20000] a side", w, h);
    return platform::unexpected(error(buffer));
  }
  return Canvas(region, metres_per_pixel, static_cast<int>(std::ceil(w)), static_cast<int>(std::ceil(h)));
}

Vec2 Canvas::to_pixel(Vec2 world) const noexcept {
  return {(world.x - region_.min.x) / mpp_, (region_.max.y - world.y) / mpp_};
}

Vec2 Canvas::to_world(Vec2 pixel) const noexcept {
  return {region_.min.x + pixel.x * mpp_, region_.max.y - pixel.y * mpp_};
}

void Canvas::fill(Rgb colour) {
  for (std::size_t i = 0; i < bgr_.size(); i += 3) {
    bgr_[i] = colour.b;
    bgr_[i + 1] = colour.g;
    bgr_[i + 2] = colour.r;
  }
}

void Canvas::draw_drivable(const DrivableRaster& raster, Rgb colour) {
  for (int row = 0; row < height_; ++row)
    for (int col = 0; col < width_; ++col) {
      if (!raster.is_drivable(to_world({col + 0.5, row + 0.5}))) continue;
      std::uint8_t* px = &bgr_[(static_cast<std::size_t>(row) * static_cast<std::size_t>(width_) + static_cast<std::size_t>(col)) * 3];
      px[0] = colour.b;
      px[1] = colour.g;
      px[2] = colour.r;
    }
}

void Canvas::draw_polyline(std::span<const Vec2> world, Rgb colour, double width_m, bool closed) {
  if (world.size() < 2) return;
  std::vector<cv::Point> pts;
  pts.reserve(world.size());
  for (Vec2 p : world) pts.push_back(fixed(to_pixel(p)));
  cv::Mat m = view(bgr_, width_, height_);
  const int thick = thickness_px(width_m, mpp_);
  cv::polylines(m, pts, closed, bgr(colour), thick, thick == 1 ? cv::LINE_AA : cv::LINE_8, kShift);
}

void Canvas::draw_polygon(std::span<const Vec2> world, Rgb colour) {
  if (world.size() < 3) return;
  std::vector<cv::Point> pts;
  for (Vec2 p : world) pts.push_back(fixed(to_pixel(p)));
  cv::Mat m = view(bgr_, width_, height_);
  cv::fillConvexPoly(m, pts, bgr(colour), cv::LINE_8, kShift);
}

void Canvas::draw_box(const Box3& box, Rgb colour, bool mark_heading) {
  const auto corners = box.corners();
  draw_polygon(corners, colour);
  if (mark_heading) {
    const Vec2 front = box.pose.to_parent({0.5 * box.length, 0.0});
    const Vec2 line[2] = {box.pose.position(), front};
    draw_polyline(line, Rgb{20, 20, 20});
  }
}

void Canvas::draw_points(std::span<const Vec2> world, Rgb colour, int radius_px) {
  cv::Mat m = view(bgr_, width_, height_);
  for (Vec2 p : world) {
    const Vec2 px = to_pixel(p);
    if (radius_px <= 0) {
      const auto col = static_cast<int>(std::floor(px.x)), row = static_cast<int>(std::floor(px.y));
      if (col < 0 || row < 0 || col >= width_ || row >= height_) continue;
      std::uint8_t* d = &bgr_[(static_cast<std::size_t>(row) * static_cast<std::size_t>(width_) + static_cast<std::size_t>(col)) * 3];
      d[0] = colour.b;
      d[1] = colour.g;
      d[2] = colour.r;
    } else {
      cv::circle(m, fixed(px), radius_px << kShift, bgr(colour), cv::FILLED, cv::LINE_8, kShift);
    }
  }
}

void Canvas::draw_circle(Vec2 centre, double radius_m, Rgb colour, bool filled) {
  cv::Mat m = view(bgr_, width_, height_);
  const int r = std::max(1, static_cast<int>(std::lround(radius_m / mpp_ * kFixed)));
  cv::circle(m, fixed(to_pixel(centre)), r, bgr(colour), filled ? cv::FILLED : 1, cv::LINE_AA, kShift);
}

void Canvas::draw_text(Vec2 pixel, std::string_view text, Rgb colour, double scale) {
  cv::Mat m = view(bgr_, width_, height_);
  cv::putText(m, std::string(text), {static_cast<int>(pixel.x), static_cast<int>(pixel.y)}, cv::FONT_HERSHEY_SIMPLEX, scale, bgr(colour), 1, cv::LINE_AA);
}

Rgb Canvas::pixel(int col, int row) const noexcept {
  if (col < 0 || row < 0 || col >= width_ || row >= height_) return {};
  const std::uint8_t* px = &bgr_[(static_cast<std::size_t>(row) * static_cast<std::size_t>(width_) + static_cast<std::size_t>(col)) * 3];
  return {px[2], px[1], px[0]};
}

Rgb Canvas::pixel_at(Vec2 world) const noexcept {
  const Vec2 px = to_pixel(world);
  return pixel(static_cast<int>(std::floor(px.x)), static_cast<int>(std::floor(px.y)));
}

Expected<std::vector<std::uint8_t>, InitError> Canvas::encode_png() const {
  std::vector<std::uint8_t> out;
  try {
    const cv::Mat m(height_, width_, CV_8UC3, const_cast<std::uint8_t*>(bgr_.data()));  // read only
    if (!cv::imencode(".png", m, out)) return platform::unexpected(error("OpenCV could not encode the PNG"));
  } catch (const cv::Exception& e) {
    return platform::unexpected(error(std::string("OpenCV could not encode the PNG: ") + e.what()));
  }
  return out;
}

Expected<void, InitError> Canvas::write_png(const std::string& path) const {
  auto png = encode_png();
  if (!png) return platform::unexpected(png.error());
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(path.c_str(), "wb"), &std::fclose);
  if (!file) return platform::unexpected(error(path + ": cannot open for writing: " + std::strerror(errno)));
  if (std::fwrite(png->data(), 1, png->size(), file.get()) != png->size())
    return platform::unexpected(error(path + ": write failed: " + std::strerror(errno)));
  return {};
}

// ---- the town ------------------------------------------------------------------------------

namespace {

void draw_crossing(Canvas& canvas, const Crossing& c, Rgb colour) {
  // Zebra bars half a metre wide, a metre apart, running with the traffic.
  const Vec2 along = c.b - c.a;
  const double len = norm(along);
  if (len <= 0.0) return;
  const Vec2 t = (1.0 / len) * along, n{-t.y, t.x};
  const Vec2 half_w = (0.5 * c.width) * n;
  for (double s = 0.25; s + 0.5 <= len; s += 1.0) {
    const Vec2 p0 = c.a + s * t, p1 = c.a + (s + 0.5) * t;
    const Vec2 bar[4] = {p0 - half_w, p1 - half_w, p1 + half_w, p0 + half_w};
    canvas.draw_polygon(bar, colour);
  }
}

void draw_lane(Canvas& canvas, const RoadNetwork& net, const Lane& lane, Rgb colour) {
  canvas.draw_polyline(lane.points, colour);
  // A chevron every 10 m shows the driving direction.
  for (double s = 5.0; s < lane.length() - 1.0; s += 10.0) {
    const Pose2 p = net.pose_at(lane.id, s);
    const Vec2 tip = p.to_parent({0.6, 0.0});
    const Vec2 chevron[3] = {p.to_parent({-0.4, 0.6}), tip, p.to_parent({-0.4, -0.6})};
    canvas.draw_polyline(chevron, colour);
  }
}

Rgb obstacle_colour(ObstacleKind kind, const Palette& p) noexcept {
  switch (kind) {
    case ObstacleKind::kBuilding: return p.building;
    case ObstacleKind::kWall: return p.wall;
    case ObstacleKind::kParkedCar: return p.parked_car;
    case ObstacleKind::kParkedTruck: return p.parked_truck;
  }
  return p.building;
}

}  // namespace

void draw_roads(Canvas& canvas, const RoadNetwork& net, const Palette& palette) {
  canvas.fill(palette.background);
  canvas.draw_drivable(net.raster(), palette.road);
  for (const Sidewalk& s : net.sidewalks()) canvas.draw_polyline(s.points, palette.sidewalk, s.width);
  for (const Crossing& c : net.crossings()) draw_crossing(canvas, c, palette.crossing);
  for (const Lane& lane : net.lanes())
    if (lane.is_connector()) draw_lane(canvas, net, lane, palette.connector_line);
  for (const Lane& lane : net.lanes())
    if (!lane.is_connector()) draw_lane(canvas, net, lane, palette.lane_line);
}

void draw_obstacle(Canvas& canvas, const StaticObstacle& o, const Palette& palette) {
  canvas.draw_box(o.box, obstacle_colour(o.kind, palette), false);
}

void draw_town(Canvas& canvas, const Town& town, const Palette& palette) {
  draw_roads(canvas, town.network, palette);
  for (const StaticObstacle& o : town.obstacles) draw_obstacle(canvas, o, palette);
  for (const RsuSite& rsu : town.rsus) {
    canvas.draw_circle(rsu.pose.position(), 1.2, palette.rsu, true);
    const Vec2 look[2] = {rsu.pose.position(), rsu.pose.to_parent({4.0, 0.0})};
    canvas.draw_polyline(look, palette.rsu, 0.3);
  }
}

Expected<void, InitError> render_town_png(const Town& town, const std::string& path, double metres_per_pixel, const Palette& palette) {
  Bounds2 region = town.bounds();
  region.min = region.min - Vec2{5.0, 5.0};
  region.max = region.max + Vec2{5.0, 5.0};
  auto canvas = Canvas::create(region, metres_per_pixel);
  if (!canvas) return platform::unexpected(canvas.error());
  draw_town(*canvas, town, palette);
  return canvas->write_png(path);
}

}  // namespace s2d::sim
