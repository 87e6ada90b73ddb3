// The `binpick` command: one executable, subcommands, --help everywhere.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

namespace binpick::control {

/// Exit codes of `binpick`, stable for scripts.
enum ExitCode : int {
  kExitOk = 0,
  kExitFailure = 1,      // the command could not do its work (device, I/O, internal error)
  kExitUsage = 2,        // bad command line
  kExitBadConfig = 3,    // the cell configuration has problems
  kExitUnreachable = 4,  // robot ik: the pose cannot be reached
};

/// Runs `binpick` with the arguments after the program name; output to out, errors to err.
int RunCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

}  // namespace binpick::control
