#pragma once
// Bird's-eye pictures: the town's layers, and on top of them whatever a simulation frame
// holds (actors as oriented boxes, LiDAR points, routes and planned waypoints). A Canvas is
// a world region at a fixed scale; OpenCV draws into it and encodes PNG, but stays out of
// this header, so users of the harness need not see it.

#include "s2d/platform/status.hpp"
#include "s2d/sim_harness/geometry.hpp"
#include "s2d/sim_harness/road_network.hpp"

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace s2d::sim {

struct Town;

struct Rgb {
  std::uint8_t r = 0;
  std::uint8_t g = 0;
  std::uint8_t b = 0;
  friend constexpr bool operator==(Rgb, Rgb) noexcept = default;
};

// One set of colours, so pictures from different tools read alike.
struct Palette {
  Rgb background{88, 104, 80};  // open ground
  Rgb road{58, 58, 62};
  Rgb sidewalk{172, 172, 166};
  Rgb crossing{240, 240, 240};
  Rgb lane_line{214, 188, 60};  // road lane centre lines and their direction ticks
  Rgb connector_line{120, 116, 86};
  Rgb building{152, 94, 72};
  Rgb wall{232, 140, 36};
  Rgb parked_car{70, 122, 204};
  Rgb parked_truck{36, 66, 150};
  Rgb rsu{236, 40, 204};
  // Actors and overlays:
  Rgb vehicle{0, 206, 255};
  Rgb bicycle{255, 232, 0};
  Rgb pedestrian{255, 76, 76};
  Rgb ego{60, 255, 60};
  Rgb supporter{160, 255, 160};
  Rgb points{255, 255, 255};
  Rgb route{60, 160, 255};
  Rgb waypoints{255, 60, 255};
  // Outlines by the occlusion rule: hidden from the ego but seen by a supporter (what only
  // collaboration finds), and hidden from every agent.
  Rgb hidden_covered{255, 0, 0};
  Rgb hidden_from_all{120, 120, 120};
};

class Canvas {
 public:
  // A picture of `region` (world metres) at the given scale; at most 20000 pixels a side.
  [[nodiscard]] static Expected<Canvas, InitError> create(Bounds2 region, double metres_per_pixel);

  [[nodiscard]] int width() const noexcept { return width_; }
  [[nodiscard]] int height() const noexcept { return height_; }
  [[nodiscard]] double metres_per_pixel() const noexcept { return mpp_; }
  [[nodiscard]] Bounds2 region() const noexcept { return region_; }

  // World to continuous pixel coordinates (x = column, y = row; north is up) and back.
  [[nodiscard]] Vec2 to_pixel(Vec2 world) const noexcept;
  [[nodiscard]] Vec2 to_world(Vec2 pixel) const noexcept;

  void fill(Rgb colour);
  // Cells of the raster that are drivable, at each pixel's centre.
  void draw_drivable(const DrivableRaster& raster, Rgb colour);
  // A line in world coordinates; width in metres (0: one pixel).
  void draw_polyline(std::span<const Vec2> world, Rgb colour, double width_m = 0.0, bool closed = false);
  void draw_polygon(std::span<const Vec2> world, Rgb colour);  // filled, convex
  // An oriented box's footprint; with mark_heading, a line from its centre to its front.
  void draw_box(const Box3& box, Rgb colour, bool mark_heading = true);
  // World-frame points (a LiDAR sweep after the sensor pose); radius 0: one pixel each.
  void draw_points(std::span<const Vec2> world, Rgb colour, int radius_px = 0);
  void draw_circle(Vec2 centre, double radius_m, Rgb colour, bool filled = true);
  // Text with its lower left corner at a pixel position (frame numbers, legends).
  void draw_text(Vec2 pixel, std::string_view text, Rgb colour, double scale = 0.5);

  [[nodiscard]] Rgb pixel(int col, int row) const noexcept;  // black outside
  [[nodiscard]] Rgb pixel_at(Vec2 world) const noexcept;

  [[nodiscard]] Expected<std::vector<std::uint8_t>, InitError> encode_png() const;
  [[nodiscard]] Expected<void, InitError> write_png(const std::string& path) const;

 private:
  Canvas(Bounds2 region, double mpp, int width, int height);

  Bounds2 region_;
  double mpp_ = 1.0;
  int width_ = 0;
  int height_ = 0;
  std::vector<std::uint8_t> bgr_;  // row-major, 3 bytes a pixel, OpenCV's channel order
};

// The town's layers: ground, drivable area, sidewalks, crossings, lane centre lines with
// direction ticks, buildings, walls, parked vehicles, RSUs.
void draw_town(Canvas& canvas, const Town& town, const Palette& palette = {});
// The same without the static obstacles and RSUs (a simulation frame draws its world's own,
// which a scenario may have changed), and one obstacle in its kind's colour.
void draw_roads(Canvas& canvas, const RoadNetwork& network, const Palette& palette = {});
struct StaticObstacle;
void draw_obstacle(Canvas& canvas, const StaticObstacle& obstacle, const Palette& palette = {});
// The whole town with a 5 m margin, drawn and written as PNG.
[[nodiscard]] Expected<void, InitError> render_town_png(const Town& town, const std::string& path, double metres_per_pixel = 0.25,
                                                        const Palette& palette = {});

}  // namespace s2d::sim
