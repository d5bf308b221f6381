#include "arg_parser.hpp"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "s2d_version.hpp"

namespace s2d::tools {

ArgParser::ArgParser(std::string program, std::string summary)
    : program_(std::move(program)), summary_(std::move(summary)) {}

void ArgParser::flag(const std::string& name, const std::string& help, bool* out) {
  options_.emplace_back(name, "", help, Kind::kFlag, out);
}
void ArgParser::text(const std::string& name, const std::string& metavar, const std::string& help, std::string* out) {
  options_.emplace_back(name, metavar, help, Kind::kText, out);
}
void ArgParser::text_list(const std::string& name, const std::string& metavar, const std::string& help,
                          std::vector<std::string>* out) {
  options_.emplace_back(name, metavar, help + " (repeatable)", Kind::kList, out);
}
void ArgParser::integer(const std::string& name, const std::string& metavar, const std::string& help,
                        std::uint64_t* out, std::uint64_t min, std::uint64_t max) {
  Option& o = options_.emplace_back(name, metavar, help, Kind::kInteger, out);
  o.min = min;
  o.max = max;
}
void ArgParser::choice(const std::string& name, const std::vector<std::string>& choices, const std::string& help,
                       std::string* out) {
  std::string metavar;
  for (const std::string& c : choices) metavar += (metavar.empty() ? "" : "|") + c;
  options_.emplace_back(name, metavar, help, Kind::kChoice, out).choices = choices;
}
void ArgParser::positional(const std::string& metavar, const std::string& help, std::string* out) {
  positionals_.push_back({metavar, help, out});
}

std::optional<int> ArgParser::fail(const std::string& message) const {
  std::fprintf(stderr, "%s: %s (see %s --help)\n", program_.c_str(), message.c_str(), program_.c_str());
  return kExitUsage;
}

const ArgParser::Option* ArgParser::find(const std::string& name) const {
  for (const Option& o : options_) {
    if (o.name == name) return &o;
  }
  return nullptr;
}

std::optional<int> ArgParser::assign(const Option& option, const std::string& value) const {
  switch (option.kind) {
    case Kind::kFlag:
      return fail("--" + option.name + " takes no value");
    case Kind::kText:
      *static_cast<std::string*>(option.out) = value;
      return std::nullopt;
    case Kind::kList:
      static_cast<std::vector<std::string>*>(option.out)->push_back(value);
      return std::nullopt;
    case Kind::kInteger: {
      std::uint64_t parsed = 0;
      const auto [end, error] = std::from_chars(value.data(), value.data() + value.size(), parsed);
      if (error != std::errc() || end != value.data() + value.size() || value.empty()) {
        return fail("--" + option.name + ": '" + value + "' is not a non-negative integer");
      }
      if (parsed < option.min || parsed > option.max) {
        return fail("--" + option.name + ": " + value + " is outside [" + std::to_string(option.min) + ", " +
                    std::to_string(option.max) + "]");
      }
      *static_cast<std::uint64_t*>(option.out) = parsed;
      return std::nullopt;
    }
    case Kind::kChoice:
      for (const std::string& c : option.choices) {
        if (c == value) {
          *static_cast<std::string*>(option.out) = value;
          return std::nullopt;
        }
      }
      return fail("--" + option.name + ": '" + value + "' is not one of " + option.metavar);
  }
  return fail("internal: unhandled option kind");
}

std::optional<int> ArgParser::parse(int argc, const char* const* argv, int first) {
  std::size_t positional_index = 0;
  for (int i = first; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(help().c_str(), stdout);
      return 0;
    }
    if (arg == "--version") {
      std::printf("%s\n", version_line(program_).c_str());
      return 0;
    }
    if (arg.rfind("--", 0) != 0 || arg == "--") {
      if (arg.rfind("-", 0) == 0 && arg.size() > 1) return fail("unknown option '" + arg + "'");
      if (positional_index == positionals_.size()) return fail("unexpected argument '" + arg + "'");
      *positionals_[positional_index++].out = arg;
      continue;
    }
    const std::size_t eq = arg.find('=');
    const std::string name = arg.substr(2, eq == std::string::npos ? std::string::npos : eq - 2);
    const Option* option = find(name);
    if (option == nullptr) return fail("unknown option '--" + name + "'");
    if (option->kind == Kind::kFlag) {
      if (eq != std::string::npos) return fail("--" + name + " takes no value");
      *static_cast<bool*>(option->out) = true;
      continue;
    }
    std::string value;
    if (eq != std::string::npos) {
      value = arg.substr(eq + 1);
    } else if (i + 1 < argc) {
      value = argv[++i];
    } else {
      return fail("--" + name + " needs a value (" + option->metavar + ")");
    }
    if (auto code = assign(*option, value)) return code;
  }
  if (positional_index < positionals_.size()) return fail("missing argument " + positionals_[positional_index].metavar);
  return std::nullopt;
}

namespace {

constexpr std::size_t kHelpColumn = 30;  // where every help text starts, so that they read as one column

// "  NAME" and its help in the help column; a name too long for it puts the help on the next
// line, and the help's own line breaks keep the column.
void help_entry(std::ostringstream& out, const std::string& name, const std::string& help) {
  const std::string margin(kHelpColumn, ' ');
  out << "  " << name;
  if (name.size() + 2 < kHelpColumn) {
    out << std::string(kHelpColumn - 2 - name.size(), ' ');
  } else {
    out << "\n" << margin;
  }
  for (char c : help) {
    out << c;
    if (c == '\n') out << margin;
  }
  out << "\n";
}

}  // namespace

std::string ArgParser::help() const {
  std::ostringstream out;
  out << "usage: " << program_ << " [options]";
  for (const Positional& p : positionals_) out << " " << p.metavar;
  out << "\n\n" << summary_ << "\n";
  if (!positionals_.empty()) {
    out << "\narguments:\n";
    for (const Positional& p : positionals_) help_entry(out, p.metavar, p.help);
  }
  out << "\noptions:\n";
  for (const Option& o : options_) help_entry(out, "--" + o.name + (o.metavar.empty() ? "" : " " + o.metavar), o.help);
  help_entry(out, "--help", "show this help and exit");
  help_entry(out, "--version", "show the version and exit");
  return out.str();
}

std::string version_line(const std::string& program) {
  return program + " " + S2D_VERSION + " (select2drive, " + S2D_BUILD_TYPE + " build)";
}

bool parse_number(const std::string& text, double& out) {
  if (text.empty()) return false;
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (errno != 0 || end != text.c_str() + text.size() || !std::isfinite(v)) return false;
  out = v;
  return true;
}

}  // namespace s2d::tools
