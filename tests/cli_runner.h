// cli_runner.h — runs the real `starref` binary in a test and captures what it prints.
#ifndef STARREF_TESTS_CLI_RUNNER_H_
#define STARREF_TESTS_CLI_RUNNER_H_

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"

namespace starref::testing {

struct CliResult {
  int exit_code = -1;
  std::string out;
  std::string err;
  std::vector<std::string> ErrLines() const { return absl::StrSplit(err, '\n', absl::SkipEmpty()); }
};

inline std::string ReadWholeFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

inline void WriteWholeFile(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

// A scratch directory under the build tree, fresh for each test.
inline std::string ScratchDir(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::path(STARREF_BINARY_DIR) / "test-scratch" / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

// Runs `binary args...` (arguments are single-quoted for the shell; none may contain a quote).
inline CliResult RunCli(const std::string& scratch, const std::string& binary, const std::vector<std::string>& args) {
  std::string command = "'" + binary + "'";
  for (const std::string& a : args) command += " '" + a + "'";
  const std::string out = scratch + "/stdout.txt", err = scratch + "/stderr.txt";
  command += " > '" + out + "' 2> '" + err + "' < /dev/null";
  const int status = std::system(command.c_str());
  CliResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = ReadWholeFile(out);
  r.err = ReadWholeFile(err);
  return r;
}

inline std::string StarrefBinary() { return STARREF_PROGRAM; }

}  // namespace starref::testing

#endif  // STARREF_TESTS_CLI_RUNNER_H_
