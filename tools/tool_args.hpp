#pragma once
// Command-line conventions shared by the tools (tools/*.cpp): a bad command line is reported as
// "PROGRAM: MESSAGE" followed by the tool's usage text on stderr, with exit code 2; -h / --help
// prints the usage text on stdout and exits with 0.
#include <glob.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "f6d/core/error.hpp"

namespace f6d::tools {

/// A tool's name and usage text, and the parsing of option values with its messages.
class CommandLine {
 public:
  constexpr CommandLine(const char* program, const char* usage)
      : program_(program), usage_(usage) {}

  /// Prints "PROGRAM: msg" and the usage text on stderr and exits with code 2.
  [[noreturn]] void usageError(const std::string& msg) const {
    std::fprintf(stderr, "%s: %s\n%s", program_, msg.c_str(), usage_);
    std::exit(2);
  }
  /// Prints the usage text on stdout and exits with code 0.
  [[noreturn]] void printUsage() const {
    std::fputs(usage_, stdout);
    std::exit(0);
  }
  /// The next value of option `opt`: argv[i + 1], with i advanced past it; a usage error
  /// ("OPT needs a value") when there is none.
  const char* value(const std::string& opt, int argc, char** argv, int& i) const {
    if (i + 1 >= argc) usageError(opt + " needs a value");
    return argv[++i];
  }
  /// v as a number (all of it); a usage error naming opt otherwise.
  double toDouble(const std::string& opt, const std::string& v) const {
    char* end = nullptr;
    const double x = std::strtod(v.c_str(), &end);
    if (!end || *end != '\0' || end == v.c_str()) usageError(opt + ": not a number: '" + v + "'");
    return x;
  }
  /// v as a decimal integer (all of it); a usage error naming opt otherwise.
  int toInt(const std::string& opt, const std::string& v) const {
    char* end = nullptr;
    const long x = std::strtol(v.c_str(), &end, 10);
    if (!end || *end != '\0' || end == v.c_str()) usageError(opt + ": not an integer: '" + v + "'");
    return int(x);
  }

 private:
  const char* program_;
  const char* usage_;
};

/// The files matching the glob pattern, sorted by name; InvalidArgument ("WHAT pattern 'P'
/// matches no file", `what` naming the option) when there is none.
inline std::vector<std::string> globFiles(const std::string& pattern, const char* what) {
  glob_t g{};
  const int rc = ::glob(pattern.c_str(), 0, nullptr, &g);
  std::vector<std::string> files;
  if (rc == 0)
    for (std::size_t i = 0; i < g.gl_pathc; ++i) files.emplace_back(g.gl_pathv[i]);
  globfree(&g);
  require(!files.empty(), what, " pattern '", pattern, "' matches no file");
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace f6d::tools
