#include "s2d/sim_harness/render.hpp"
#include "s2d/sim_harness/town.hpp"
#include "test_paths.hpp"

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cstdlib>
#include <filesystem>

namespace s2d::sim {
namespace {

Rgb at(const cv::Mat& image, const Canvas& canvas, Vec2 world) {
  const Vec2 px = canvas.to_pixel(world);
  const cv::Vec3b v = image.at<cv::Vec3b>(static_cast<int>(px.y), static_cast<int>(px.x));
  return {v[2], v[1], v[0]};
}

TEST(Canvas, WorldToPixel) {
  auto canvas = Canvas::create({{-10.0, 0.0}, {30.0, 20.0}}, 0.5);
  ASSERT_TRUE(canvas.has_value());
  EXPECT_EQ(canvas->width(), 80);
  EXPECT_EQ(canvas->height(), 40);
  const Vec2 p = canvas->to_pixel({-10.0, 20.0});  // north-west corner is the top left
  EXPECT_DOUBLE_EQ(p.x, 0.0);
  EXPECT_DOUBLE_EQ(p.y, 0.0);
  const Vec2 q = canvas->to_pixel({0.0, 5.0});
  EXPECT_DOUBLE_EQ(q.x, 20.0);
  EXPECT_DOUBLE_EQ(q.y, 30.0);
  const Vec2 back = canvas->to_world(q);
  EXPECT_DOUBLE_EQ(back.x, 0.0);
  EXPECT_DOUBLE_EQ(back.y, 5.0);
  EXPECT_FALSE(Canvas::create({{0, 0}, {1e6, 10}}, 0.1).has_value());
  EXPECT_FALSE(Canvas::create({{0, 0}, {10, 10}}, 0.0).has_value());
}

TEST(Canvas, OverlaysLandWhereTheyShould) {
  auto canvas = Canvas::create({{0.0, 0.0}, {40.0, 40.0}}, 0.25);
  ASSERT_TRUE(canvas.has_value());
  const Palette palette;
  canvas->fill(palette.background);
  const Box3 car{{10.0, 10.0, 0.5}, 0.0, 4.5, 1.8, 1.5};
  canvas->draw_box(car, palette.vehicle);
  EXPECT_EQ(canvas->pixel_at(car.pose.to_parent({-1.5, 0.5})), palette.vehicle);
  EXPECT_EQ(canvas->pixel_at(car.pose.to_parent({0.0, 1.5})), palette.background);
  const std::vector<Vec2> points{{30.1, 30.1}, {31.1, 30.1}};
  canvas->draw_points(points, palette.points);
  EXPECT_EQ(canvas->pixel_at({30.1, 30.1}), palette.points);
  EXPECT_EQ(canvas->pixel_at({30.6, 30.1}), palette.background);
  const std::vector<Vec2> route{{2.0, 35.0}, {20.0, 35.0}};
  canvas->draw_polyline(route, palette.route, 1.0);
  EXPECT_EQ(canvas->pixel_at({11.0, 35.1}), palette.route);
  canvas->draw_circle({30.0, 10.0}, 2.0, palette.waypoints);
  EXPECT_EQ(canvas->pixel_at({30.2, 10.3}), palette.waypoints);
  EXPECT_EQ(canvas->pixel(-1, 3), Rgb{});
}

TEST(Render, TownPngHasTheRightColoursWhereItShould) {
  auto town = generate_town(TownSpec{}, 1);
  ASSERT_TRUE(town.has_value()) << town.error().message;
  const Palette palette;
  Bounds2 region = town->bounds();
  region.min = region.min - Vec2{5.0, 5.0};
  region.max = region.max + Vec2{5.0, 5.0};
  auto canvas = Canvas::create(region, 0.25);
  ASSERT_TRUE(canvas.has_value());
  draw_town(*canvas, *town, palette);
  const std::filesystem::path path = test::scratch_dir("render") / "town.png";
  ASSERT_TRUE(canvas->write_png(path.string()).has_value());
  ASSERT_GT(std::filesystem::file_size(path), 10000u);

  const cv::Mat image = cv::imread(path.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.cols, canvas->width());
  EXPECT_EQ(image.rows, canvas->height());

  // A building's centre.
  const auto building = std::find_if(town->obstacles.begin(), town->obstacles.end(),
                                     [](const StaticObstacle& o) { return o.kind == ObstacleKind::kBuilding; });
  ASSERT_NE(building, town->obstacles.end());
  EXPECT_EQ(at(image, *canvas, building->box.pose.position()), palette.building);

  // A road cell: halfway along a road, on its reference line between the two directions
  // (clear of the centre lines and their ticks), away from crossings.
  int checked = 0;
  for (const Road& road : town->network.roads()) {
    const Vec2 mid = road.reference[road.reference.size() / 2];
    if (!town->crossings_near(mid, 6.0).empty()) continue;
    EXPECT_EQ(at(image, *canvas, mid), palette.road) << "road " << road.id;
    ++checked;
  }
  EXPECT_GT(checked, 10);
  // Open ground well inside a block with no obstacle on it is background; a sidewalk is sidewalk.
  const Sidewalk& walk = town->network.sidewalks()[0];
  EXPECT_EQ(at(image, *canvas, walk.points[walk.points.size() / 2]), palette.sidewalk);
  EXPECT_EQ(at(image, *canvas, region.min + Vec2{1.0, 1.0}), palette.background);

  // Where the render is wanted for a look (S2D_TOWN_PNG=/tmp/town.png), write the whole town there.
  if (const char* out = std::getenv("S2D_TOWN_PNG")) {
    auto written = render_town_png(*town, out);
    EXPECT_TRUE(written.has_value()) << written.error().message;
  }
}

TEST(Render, UnwritablePathIsAClearError) {
  auto canvas = Canvas::create({{0, 0}, {10, 10}}, 0.5);
  ASSERT_TRUE(canvas.has_value());
  auto written = canvas->write_png("/nonexistent-dir/x.png");
  ASSERT_FALSE(written.has_value());
  EXPECT_NE(written.error().message.find("/nonexistent-dir/x.png: cannot open"), std::string::npos) << written.error().message;
}

}  // namespace
}  // namespace s2d::sim
