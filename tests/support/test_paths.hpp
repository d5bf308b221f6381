#pragma once
// Where tests find the project's files and the shared data beside the project, and a
// scratch directory of their own. Paths come from the environment CTest sets (see
// tests/CMakeLists.txt), so a test binary run by hand from the build tree finds them too
// when the variables are exported.

#include <filesystem>
#include <string>

namespace s2d::test {

[[nodiscard]] std::filesystem::path source_dir();
[[nodiscard]] std::filesystem::path shared_data_dir();
// A fresh, empty directory under the system temp dir, removed when the process exits.
[[nodiscard]] std::filesystem::path scratch_dir(const std::string& name);

}  // namespace s2d::test
