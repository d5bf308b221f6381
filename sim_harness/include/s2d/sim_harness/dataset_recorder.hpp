#pragma once
// From a route run to dataset frames: what the ego and its supporters sensed, the ground
// truth and the expert's plan of one sensed frame, in the layout of docs/sil_dataset.md.
//
// Agent 0 is the ego; the others are every agent swept in that frame, in agent order. The
// boxes are every road user but the ego itself (its own body is no detection target), and
// point labels of static obstacles and the ground become -1, as the format says.

#include <cstdint>
#include <string>
#include <vector>

#include "s2d/sim_harness/dataset.hpp"
#include "s2d/sim_harness/lidar.hpp"
#include "s2d/sim_harness/suite.hpp"

namespace s2d::sim {

// The LiDAR spec as the JSON text DatasetMeta::lidar holds.
[[nodiscard]] std::string lidar_spec_json(const LidarSpec& spec);

class DatasetRecorder {
 public:
  explicit DatasetRecorder(DatasetWriter& writer) noexcept : writer_(&writer) {}

  // Writes the frame of `view` (which must carry a sensed frame with the ego's sweep) as
  // dataset frame `index`.
  [[nodiscard]] platform::Expected<void, platform::InitError> record(const FrameView& view, std::uint64_t index);

 private:
  DatasetWriter* writer_;
  std::vector<DatasetBox> boxes_;
  std::vector<std::size_t> box_of_object_;  // SIZE_MAX for the ego
  std::vector<DatasetAgent> agents_;
  std::vector<std::vector<std::int32_t>> labels_;
  std::vector<std::int32_t> parked_ids_;  // ascending: the frame lists them by obstacle index
  std::vector<std::vector<std::uint32_t>> visibility_;
};

}  // namespace s2d::sim
