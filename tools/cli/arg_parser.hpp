#pragma once
// Command-line parsing for the project's executables. Small on purpose: long options
// (--name value or --name=value), flags, repeatable options, integer options with ranges,
// choices and positional arguments, a generated --help, --version. Any mistake gives a
// single line on stderr that names the program and the argument, and exit code 2.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace s2d::tools {

inline constexpr int kExitUsage = 2;

class ArgParser {
 public:
  ArgParser(std::string program, std::string summary);

  void flag(const std::string& name, const std::string& help, bool* out);
  void text(const std::string& name, const std::string& metavar, const std::string& help, std::string* out);
  void text_list(const std::string& name, const std::string& metavar, const std::string& help,
                 std::vector<std::string>* out);
  void integer(const std::string& name, const std::string& metavar, const std::string& help, std::uint64_t* out,
               std::uint64_t min, std::uint64_t max);
  void choice(const std::string& name, const std::vector<std::string>& choices, const std::string& help,
              std::string* out);
  void positional(const std::string& metavar, const std::string& help, std::string* out);

  // Parses argv[first..argc). Returns nothing when the program should go on; otherwise the
  // exit code: 0 after --help or --version (printed to stdout), 2 after an error.
  [[nodiscard]] std::optional<int> parse(int argc, const char* const* argv, int first = 1);

  [[nodiscard]] std::string help() const;

 private:
  enum class Kind { kFlag, kText, kList, kInteger, kChoice };
  struct Option {
    Option(std::string name_, std::string metavar_, std::string help_, Kind kind_, void* out_)
        : name(std::move(name_)), metavar(std::move(metavar_)), help(std::move(help_)), kind(kind_), out(out_) {}
    std::string name;
    std::string metavar;
    std::string help;
    Kind kind;
    void* out;
    std::uint64_t min = 0;
    std::uint64_t max = 0;
    std::vector<std::string> choices;
  };
  struct Positional {
    std::string metavar;
    std::string help;
    std::string* out;
  };

  std::optional<int> fail(const std::string& message) const;
  std::optional<int> assign(const Option& option, const std::string& value) const;
  const Option* find(const std::string& name) const;

  std::string program_;
  std::string summary_;
  std::vector<Option> options_;
  std::vector<Positional> positionals_;
};

// "s2d 0.1.0 (select2drive, Release build)"
[[nodiscard]] std::string version_line(const std::string& program);

// A whole-string decimal number; anything else (empty, trailing text, nan, inf) is refused,
// so a typo never becomes a value (text options whose values are real numbers).
[[nodiscard]] bool parse_number(const std::string& text, double& out);

}  // namespace s2d::tools
