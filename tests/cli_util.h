// Runs a command-line tool the way a user would and captures what it says.
#ifndef SDDPG_TESTS_CLI_UTIL_H_
#define SDDPG_TESTS_CLI_UTIL_H_

#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "test_util.h"

namespace sddpg::testing {

struct CommandResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

inline std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// `args` is appended to the tool path unquoted: tests pass simple paths only.
inline CommandResult RunTool(const std::string& tool, const std::string& args,
                             const std::string& scratch_dir) {
  const std::string out_path = scratch_dir + "/stdout.txt";
  const std::string err_path = scratch_dir + "/stderr.txt";
  const std::string command = tool + " " + args + " >" + out_path + " 2>" + err_path;
  const int status = std::system(command.c_str());
  CommandResult result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  result.out = Slurp(out_path);
  result.err = Slurp(err_path);
  return result;
}

}  // namespace sddpg::testing

#endif  // SDDPG_TESTS_CLI_UTIL_H_
