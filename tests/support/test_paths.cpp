#include "test_paths.hpp"

#include <unistd.h>

#include <cstdlib>
#include <vector>

namespace s2d::test {

namespace {

std::filesystem::path from_env(const char* name, const std::filesystem::path& fallback) {
  const char* value = std::getenv(name);
  return value != nullptr && *value != '\0' ? std::filesystem::path(value) : fallback;
}

struct ScratchRoot {
  std::filesystem::path path;
  ScratchRoot() {
    path = std::filesystem::temp_directory_path() / ("s2d-test-" + std::to_string(getpid()));
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~ScratchRoot() {
    std::error_code ignored;
    std::filesystem::remove_all(path, ignored);
  }
};

}  // namespace

std::filesystem::path source_dir() { return from_env("S2D_SOURCE_DIR", std::filesystem::current_path()); }

std::filesystem::path shared_data_dir() {
  return from_env("S2D_SHARED_DATA_DIR", source_dir() / ".." / "shared" / "data");
}

std::filesystem::path scratch_dir(const std::string& name) {
  static ScratchRoot root;
  std::filesystem::path dir = root.path / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace s2d::test
