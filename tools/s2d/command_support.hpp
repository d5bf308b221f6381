#pragma once
// What the s2d subcommands share: usage errors, the JSON destination, output
// directories, the SIL town and a progress bar on stderr.

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <memory>
#include <string>

#include "s2d/sim_harness/scenario.hpp"
#include "s2d/sim_harness/town.hpp"

namespace s2d::tools {

// One line on stderr, exit code 2 (kExitUsage).
int usage_error(const char* program, const std::string& message);

// Opens the JSON destination up front, so a bad path fails before minutes of
// simulation.
// "-" is stdout; an empty path writes nothing.
struct JsonSink {
  std::string path;
  std::ofstream file;
  [[nodiscard]] bool open(std::string p, std::string& problem);
  [[nodiscard]] bool write(const std::string& text);
};

// Creates `dir` unless it is a directory already.
[[nodiscard]] bool ensure_directory(const std::string& dir, std::string& problem);

// The SIL town of `seed`; nullptr (with the reason on stderr) if it cannot be
// generated.
[[nodiscard]] std::shared_ptr<const sim::Town> make_town(std::uint64_t seed);

// A real-valued option given as text, with its accepted range.
struct NumberOption {
  const char* name;
  const std::string* text;  // empty: not given, `value` keeps its default
  double* value;
  double min;
  double max;
};

// Parses every given option into its value; for the first bad one, one line on
// stderr naming the option, and kExitUsage. 0 when all are good.
[[nodiscard]] int check_numbers(const char* program, const NumberOption* options, std::size_t n);

// "[#####-----] 12/40 what" on stderr: redrawn in place on a terminal, a line
// each otherwise.
void progress(int done, int total, const std::string& what);

}  // namespace s2d::tools
