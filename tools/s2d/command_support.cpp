#include "s2d/command_support.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "cli/arg_parser.hpp"

namespace s2d::tools {

int usage_error(const char* program, const std::string& message) {
  std::fprintf(stderr, "%s: %s\n", program, message.c_str());
  return kExitUsage;
}

bool JsonSink::open(std::string p, std::string& problem) {
  path = std::move(p);
  if (path.empty() || path == "-") return true;
  file.open(path);
  if (!file) {
    problem = "cannot write '" + path + "': " + std::strerror(errno);
    return false;
  }
  return true;
}

bool JsonSink::write(const std::string& text) {
  if (path.empty()) return true;
  if (path == "-") {
    std::fwrite(text.data(), 1, text.size(), stdout);
    std::fputc('\n', stdout);
    return true;
  }
  file << text << "\n";
  file.flush();
  return static_cast<bool>(file);
}

bool ensure_directory(const std::string& dir, std::string& problem) {
  struct stat st {};
  if (::stat(dir.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) return true;
    problem = "'" + dir + "' exists and is not a directory";
    return false;
  }
  if (::mkdir(dir.c_str(), 0755) != 0) {
    problem = "cannot create directory '" + dir + "': " + std::strerror(errno);
    return false;
  }
  return true;
}

std::shared_ptr<const sim::Town> make_town(std::uint64_t seed) {
  auto town = sim::generate_town(sim::sil_town_spec(), seed);
  if (!town) {
    std::fprintf(stderr, "s2d sil: %s\n", town.error().message.c_str());
    return nullptr;
  }
  return std::make_shared<const sim::Town>(std::move(*town));
}

void progress(int done, int total, const std::string& what) {
  constexpr int kWidth = 30;
  const int filled = total > 0 ? done * kWidth / total : kWidth;
  std::string bar(static_cast<std::size_t>(filled), '#');
  bar.resize(kWidth, '-');
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  std::fprintf(stderr, "%s[%s] %2d/%d %s%s", tty ? "\r" : "", bar.c_str(), done, total, what.c_str(),
               tty ? "\033[K" : "\n");
  if (tty && done == total) std::fputc('\n', stderr);
  std::fflush(stderr);
}

int check_numbers(const char* program, const NumberOption* options, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    const NumberOption& o = options[i];
    if (o.text->empty()) continue;
    if (!parse_number(*o.text, *o.value)) {
      std::fprintf(stderr, "%s: --%s: '%s' is not a finite number\n", program, o.name, o.text->c_str());
      return kExitUsage;
    }
    if (*o.value < o.min || *o.value > o.max) {
      std::fprintf(stderr, "%s: --%s: %g is outside [%g, %g]\n", program, o.name, *o.value, o.min, o.max);
      return kExitUsage;
    }
  }
  return 0;
}

}  // namespace s2d::tools
