// Exit codes of the ivm command, as gltfpack and the glTF-Validator use them. Documented in --help.
#pragma once

namespace ivm {

enum ExitCode : int {
    kExitOk = 0,            // success
    kExitFailed = 1,        // some input failed, or validation found errors
    kExitUsage = 2,         // bad command line
    kExitUnavailable = 3,   // a feature not available here (no GPU, format compiled out)
    kExitCannotWrite = 4,   // an output could not be written
    kExitInternal = 5,      // a bug: an internal check failed
    kExitInterrupted = 130  // interrupted; partial outputs removed
};

inline constexpr const char* kExitCodesHelp =
    "Exit codes: 0 success, 1 an input failed or is invalid, 2 usage error, 3 feature unavailable,\n"
    "4 cannot write output, 5 internal error, 130 interrupted.";

}  // namespace ivm
