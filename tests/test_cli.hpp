// `binpick` run in the test's process (control::RunCli), its streams captured.
#pragma once

#include <sstream>
#include <string>
#include <vector>

#include <binpick/control/cli.hpp>

namespace binpick::test {

struct CliRun {
  int code;
  std::string out;
  std::string err;
};

inline CliRun Binpick(std::vector<std::string> args) {
  std::ostringstream out;
  std::ostringstream err;
  const int code = control::RunCli(args, out, err);
  return {code, out.str(), err.str()};
}

}  // namespace binpick::test
