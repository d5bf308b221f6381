#pragma once
// `s2d sil ...`: the software-in-loop harness at the command line.
//   s2d sil list   [--seed N] [--routes N]            scenarios and the route suite
//   s2d sil run    --scenario NAME [--seed N] --driver expert [--json PATH|-] [--render DIR]
//   s2d sil suite  --driver expert [--seed N] [--routes N] --json PATH|-
//   s2d sil dataset --out DIR --frames N [--seed S] [--scenario NAME]  training frames
// Usage mistakes (unknown scenario or driver, a path that cannot be written) are one line on
// stderr and exit code 2.

namespace s2d::tools {

int sil_list(int argc, const char* const* argv);
int sil_run(int argc, const char* const* argv);
int sil_suite(int argc, const char* const* argv);
int sil_dataset(int argc, const char* const* argv);

}  // namespace s2d::tools
