// Runs the ivm binary (or any program) as a user would and captures what it says.
#pragma once

#include <string>
#include <vector>

namespace ivm::test {

struct CommandResult {
    int exit_code = -1;  // the process's exit status; 128 + N when killed by signal N
    std::string out;     // stdout
    std::string err;     // stderr
};

// Runs `args` (args[0] is the program path) with no shell, stdin from /dev/null.
CommandResult runCommand(const std::vector<std::string>& args);

// The ivm binary under test: $IVM_BINARY when set, else the one of this build.
std::string ivmBinary();

// A fresh scratch directory under the system temp dir, unique to this process and name.
std::string scratchDirectory(const std::string& name);

}  // namespace ivm::test
