#pragma once
// `s2d eval ...`: the project's own evaluations (DESIGN section 7).
//   s2d eval perception --policy none|max|where2comm|full --frames N --seed S [--latency-ms L]
//                       [--bandwidth-mhz B] [--pose-noise P,R] [--dump-detections FILE] --json -
//   s2d eval kitti --scans PATH --out DIR [--weights FILE] [--json PATH|-]
//                       the detector on recorded KITTI scans, with BEV pictures
// Usage mistakes are one line on stderr and exit code 2.

namespace s2d::tools {

int eval_perception(int argc, const char* const* argv);
int eval_kitti(int argc, const char* const* argv);

}  // namespace s2d::tools
