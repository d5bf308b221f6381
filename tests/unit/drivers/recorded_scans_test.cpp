#include "s2d/drivers/lidar/recorded_scans.hpp"
#include "s2d/runtime/stages/sense_stage.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "scan_files.hpp"
#include "test_paths.hpp"

namespace s2d::drivers {
namespace {

using platform::Errc;
using platform::TimePoint;
using std::chrono::milliseconds;

platform::Arena make_arena(std::size_t bytes = std::size_t{16} << 20) { return std::move(platform::Arena::create(bytes)).value(); }

runtime::ReplayConfig replay_of(std::vector<std::filesystem::path> paths, bool loop = true) {
  runtime::ReplayConfig r;
  r.paths = std::move(paths);
  r.loop = loop;
  return r;
}

std::string load_error(const runtime::ReplayConfig& replay, std::size_t max_points = 1000) {
  platform::Arena arena = make_arena();
  auto scans = RecordedScans::load(replay, max_points, arena);
  EXPECT_FALSE(scans.has_value());
  return scans.has_value() ? "" : scans.error().message;
}

TEST(RecordedScans, DirectoryIsReadInNameOrderAndReplayedInALoop) {
  const auto dir = test::scratch_dir("replay_dir");
  test::write_kitti_scan(dir / "b.bin", test::synthetic_scan(20, 2));
  test::write_kitti_scan(dir / "a.bin", test::synthetic_scan(10, 1));
  test::write_kitti_scan(dir / "c.bin", test::synthetic_scan(30, 3));
  std::ofstream(dir / "notes.txt") << "not a scan";
  platform::Arena arena = make_arena();
  auto scans = RecordedScans::load(replay_of({dir}), 1000, arena);
  ASSERT_TRUE(scans.has_value()) << scans.error().message;
  EXPECT_EQ((*scans)->scan_count(), 3u);
  EXPECT_EQ((*scans)->total_points(), 60u);
  EXPECT_EQ((*scans)->files()[0].filename(), "a.bin");

  std::vector<runtime::PointXYZI> storage(1000);
  runtime::SweepBuffer out(storage);
  const std::size_t expected_sizes[] = {10, 20, 30, 10, 20};
  for (std::uint64_t i = 0; i < 5; ++i) {
    ASSERT_TRUE((*scans)->read_sweep(TimePoint{milliseconds(100 * static_cast<int>(i))}, out).is_ok());
    EXPECT_EQ(out.size(), expected_sizes[i]);
    EXPECT_EQ(out.sequence, i + 1);
    EXPECT_EQ(out.stamp, TimePoint{milliseconds(100 * static_cast<int>(i))});
  }
  const auto first = test::synthetic_scan(10, 1);
  ASSERT_TRUE((*scans)->read_sweep(TimePoint{}, out).is_ok());  // c
  ASSERT_TRUE((*scans)->read_sweep(TimePoint{}, out).is_ok());  // a, the third time
  ASSERT_EQ(out.size(), 10u);
  EXPECT_EQ(out.points()[3].x, first[3][0]);
  EXPECT_EQ(out.points()[3].intensity, first[3][3]);
}

TEST(RecordedScans, FiniteRecordingEnds) {
  const auto dir = test::scratch_dir("replay_once");
  test::write_kitti_scan(dir / "only.bin", test::synthetic_scan(5, 0));
  platform::Arena arena = make_arena();
  auto scans = RecordedScans::load(replay_of({dir / "only.bin"}, false), 100, arena);
  ASSERT_TRUE(scans.has_value());
  std::vector<runtime::PointXYZI> storage(100);
  runtime::SweepBuffer out(storage);
  EXPECT_TRUE((*scans)->read_sweep(TimePoint{}, out).is_ok());
  EXPECT_EQ((*scans)->read_sweep(TimePoint{}, out).code(), Errc::kEndOfStream);
}

TEST(RecordedScans, SmallBufferTruncatesAndSaysHowMuch) {
  const auto dir = test::scratch_dir("replay_trunc");
  test::write_kitti_scan(dir / "s.bin", test::synthetic_scan(50, 0));
  platform::Arena arena = make_arena();
  auto scans = RecordedScans::load(replay_of({dir}), 100, arena);
  ASSERT_TRUE(scans.has_value());
  std::vector<runtime::PointXYZI> storage(16);
  runtime::SweepBuffer out(storage);
  ASSERT_TRUE((*scans)->read_sweep(TimePoint{}, out).is_ok());
  EXPECT_EQ(out.size(), 16u);
  EXPECT_EQ(out.truncated, 34u);
}

TEST(RecordedScans, BadFilesAreInitErrorsNamingTheFile) {
  const auto dir = test::scratch_dir("replay_bad");
  std::ofstream(dir / "odd.bin", std::ios::binary) << "0123456789abcdefXYZ";  // 19 bytes
  std::ofstream(dir / "empty.bin", std::ios::binary).flush();
  test::write_kitti_scan(dir / "big.bin", test::synthetic_scan(2000, 0));
  std::filesystem::create_directories(dir / "nothing_here");

  EXPECT_EQ(load_error(replay_of({dir / "odd.bin"})),
            (dir / "odd.bin").string() + ": size 19 bytes is not a multiple of 16 (float32 x, y, z, intensity per point)");
  EXPECT_EQ(load_error(replay_of({dir / "empty.bin"})), (dir / "empty.bin").string() + ": empty scan");
  EXPECT_EQ(load_error(replay_of({dir / "big.bin"})),
            (dir / "big.bin").string() + ": 2000 points exceed lidar.max_points (1000)");
  EXPECT_EQ(load_error(replay_of({dir / "missing.bin"})),
            (dir / "missing.bin").string() + ": no such scan file or directory");
  EXPECT_EQ(load_error(replay_of({dir / "nothing_here"})),
            (dir / "nothing_here").string() + ": no .bin scans in this directory");
  EXPECT_EQ(load_error(replay_of({})), "no LiDAR scans given (replay.paths is empty)");
}

TEST(RecordedScans, ArenaTooSmallIsAnInitError) {
  const auto dir = test::scratch_dir("replay_arena");
  test::write_kitti_scan(dir / "s.bin", test::synthetic_scan(1000, 0));
  platform::Arena arena = make_arena(4096);
  auto scans = RecordedScans::load(replay_of({dir}), 1000, arena);
  ASSERT_FALSE(scans.has_value());
  EXPECT_NE(scans.error().message.find("arena too small"), std::string::npos);
}

// The two real Velodyne HDL-64E scans from KITTI beside the project (see
// ../shared/data/real_lidar/README.md): the input path must take real density, ring
// pattern and intensity, not only synthetic sweeps.
TEST(RecordedScansSharedData, RealKittiScansLoadWithTheirDocumentedPointCounts) {
  const auto dir = test::shared_data_dir() / "real_lidar";
  if (!std::filesystem::exists(dir / "kitti_000000.bin")) GTEST_SKIP() << "shared data not found at " << dir;
  platform::Arena arena = make_arena();
  auto scans = RecordedScans::load(replay_of({dir}), 131072, arena);
  ASSERT_TRUE(scans.has_value()) << scans.error().message;
  ASSERT_EQ((*scans)->scan_count(), 2u);
  EXPECT_EQ((*scans)->total_points(), 20285u + 17238u);

  std::vector<runtime::PointXYZI> storage(131072);
  runtime::SensedSweep sensed{runtime::SweepBuffer(storage), false};
  runtime::LidarConfig limits;
  platform::Logger logger(platform::LogLevel::kOff, [](const platform::LogRecord&) {});
  runtime::SenseStage stage(**scans, sensed, limits, logger);
  for (int cycle = 0; cycle < 2; ++cycle) {
    runtime::CycleContext context;
    context.now = TimePoint{milliseconds(100 * cycle)};
    ASSERT_TRUE(stage.run(context).is_ok());
    ASSERT_TRUE(sensed.valid);
    float max_x = 0.0F;
    float min_intensity = 1.0F;
    float max_intensity = 0.0F;
    for (const auto& p : sensed.sweep.points()) {
      max_x = std::max(max_x, p.x);
      min_intensity = std::min(min_intensity, p.intensity);
      max_intensity = std::max(max_intensity, p.intensity);
    }
    // Cropped to the front camera: x from ~4.5 m to ~73 m; reflectance in 0..1.
    EXPECT_GT(max_x, 60.0F);
    EXPECT_LT(max_x, 80.0F);
    EXPECT_GE(min_intensity, 0.0F);
    EXPECT_LE(max_intensity, 1.0F);
    EXPECT_GT(max_intensity, 0.5F);
  }
  EXPECT_EQ(stage.count(runtime::SenseStage::kPointsAccepted) + stage.count(runtime::SenseStage::kPointsOutOfRange),
            20285u + 17238u);
  EXPECT_EQ(stage.count(runtime::SenseStage::kPointsNonFinite), 0u);
}

}  // namespace
}  // namespace s2d::drivers
