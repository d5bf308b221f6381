#include "s2d/sim_harness/dataset.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

#include "s2d/runtime/safetensors.hpp"
#include "test_paths.hpp"

namespace s2d::sim {
namespace {

struct SampleFrame {
  std::vector<runtime::PointXYZI> ego_points{{1, 2, 0.5F, 0.3F}, {4, -1, 0.2F, 0.9F}, {7, 0, 1.0F, 0.1F}};
  std::vector<std::int32_t> ego_labels{5, -1, 6};
  std::vector<runtime::PointXYZI> rsu_points{{-3, 1, -4.0F, 0.5F}};
  std::vector<std::uint32_t> ego_visibility{1, 1, 0};
  std::vector<std::uint32_t> rsu_visibility{0, 0, 1};
  std::vector<DatasetBox> boxes{{5, DatasetClass::kVehicle, Box3{{10, 2, 0.1}, 0, 4.5, 1.9, 1.5}, {3, 0}},
                                {6, DatasetClass::kPedestrian, Box3{{7, 0, 0}, 0, 0.6, 0.6, 1.8}, {0, 1.2}},
                                {9, DatasetClass::kBicycle, Box3{{-5, 8, 0}, 1.5, 1.8, 0.6, 1.7}, {1, 1}}};
  std::vector<DatasetAgent> agents;
  DatasetFrame frame;

  SampleFrame() {
    agents.push_back({0, DatasetAgentKind::kEgo, {1, 2, 0.3}, {1.1, 2.05, 0.31}, 1.8, ego_points, ego_labels, ego_visibility});
    agents.push_back({100, DatasetAgentKind::kRsu, {20, 20, 0}, {20, 20, 0}, 5.5, rsu_points, {}, rsu_visibility});
    frame.index = 7;
    frame.time_s = 0.7;
    frame.agents = agents;
    frame.boxes = boxes;
    frame.ego_speed = 8.5;
    for (std::size_t i = 0; i < kExpertWaypoints; ++i) frame.expert_waypoints[i] = {2.0 * static_cast<double>(i + 1), 0.1};
    frame.navigation_target = {35, -4};
  }
};

TEST(Dataset, WritesADocumentedFrameThatReadsBack) {
  const auto dir = test::scratch_dir("dataset") / "out";
  auto writer = DatasetWriter::create(dir, {42, "pedestrian_crossing", R"({"beams": 64})", 0.1});
  ASSERT_TRUE(writer.has_value()) << writer.error().message;
  const SampleFrame sample;
  ASSERT_TRUE(writer->write(sample.frame).has_value());
  ASSERT_TRUE(writer->finish(123.0).has_value());

  auto file = runtime::SafetensorsFile::open((dir / "frames" / "000007.safetensors").string());
  ASSERT_TRUE(file.has_value()) << file.error().message;
  EXPECT_EQ(file->metadata().at("format_version"), "1");
  auto boxes = file->f32<2>("boxes", {3, 9});
  ASSERT_TRUE(boxes.has_value()) << boxes.error().message;
  EXPECT_FLOAT_EQ((*boxes)(0, 2), 0.75F);  // centre height: base 0 + 1.5 / 2
  EXPECT_FLOAT_EQ((*boxes)(2, 2), 1.5F + 0.85F);
  EXPECT_FLOAT_EQ((*boxes)(1, 8), 1.2F);
  auto points = file->f32<2>("agent0.points", {3, 4});
  ASSERT_TRUE(points.has_value());
  EXPECT_FLOAT_EQ((*points)(1, 3), 0.9F);
  EXPECT_NE(file->find("agent0.labels"), nullptr);
  EXPECT_EQ(file->find("agent1.labels"), nullptr);  // optional, and the RSU gave none
  auto waypoints = file->f32<2>("expert.waypoints", {10, 2});
  ASSERT_TRUE(waypoints.has_value());
  EXPECT_FLOAT_EQ((*waypoints)(9, 0), 20.0F);

  std::ifstream meta(dir / "meta.json");
  const std::string text((std::istreambuf_iterator<char>(meta)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("\"frames\": 1"), std::string::npos);
  EXPECT_NE(text.find("\"source\": \"pedestrian_crossing\""), std::string::npos);
}

TEST(Dataset, ThePythonReaderReadsItWithNumpyAlone) {
  const auto scratch = test::scratch_dir("dataset_py");
  const auto dir = scratch / "out";
  auto writer = DatasetWriter::create(dir, {1, "unit", "", 0.1});
  ASSERT_TRUE(writer.has_value());
  SampleFrame sample;
  for (std::uint64_t i = 0; i < 3; ++i) {
    sample.frame.index = i;
    ASSERT_TRUE(writer->write(sample.frame).has_value());
  }
  ASSERT_TRUE(writer->finish(10.0).has_value());
  const auto script = scratch / "check.py";
  std::ofstream(script) << "import sys\nsys.path.insert(0, '" << (test::source_dir() / "tools" / "sil").string()
                        << "')\nfrom sil_dataset import Dataset\n"
                           "d = Dataset(sys.argv[1])\nassert len(d) == 3, len(d)\nf = d.frame(2)\n"
                           "assert f['meta']['frame'] == 2 and f['meta']['agents'][1]['kind'] == 'rsu'\n"
                           "assert f['agent0.points'].shape == (3, 4) and abs(f['agent0.points'][1, 3] - 0.9) < 1e-6\n"
                           "assert list(f['boxes.track_id']) == [5, 6, 9] and list(f['boxes.class']) == [0, 2, 1]\n"
                           "assert list(f['agent1.visibility']) == [0, 0, 1]\n"
                           "assert f['agent0.pose_reported'].dtype.name == 'float64'\n"
                           "assert abs(f['expert.target'][0] - 35) < 1e-6\n";
  const std::string command = "/usr/bin/python3 " + script.string() + " " + dir.string();
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
}

TEST(Dataset, RefusesInconsistentFramesAndExistingDatasets) {
  const auto dir = test::scratch_dir("dataset_bad") / "out";
  auto writer = DatasetWriter::create(dir, {1, "unit", "", 0.1});
  ASSERT_TRUE(writer.has_value());
  SampleFrame sample;
  sample.agents[1].visibility = std::span<const std::uint32_t>(sample.rsu_visibility).first(2);
  sample.frame.agents = sample.agents;
  const auto bad = writer->write(sample.frame);
  ASSERT_FALSE(bad.has_value());
  EXPECT_NE(bad.error().message.find("visibility for 2 boxes, the frame has 3"), std::string::npos);
  ASSERT_TRUE(writer->finish(1.0).has_value());
  const auto again = DatasetWriter::create(dir, {1, "unit", "", 0.1});
  ASSERT_FALSE(again.has_value());
  EXPECT_NE(again.error().message.find("already holds a dataset"), std::string::npos);
}

}  // namespace
}  // namespace s2d::sim
