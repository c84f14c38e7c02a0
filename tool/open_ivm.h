// Opening an .ivm file for the commands: map it, parse it, optionally validate it, and describe any
// problem the way `ivm check` reports it (stable code, rule, location).
#pragma once

#include <cstdint>
#include <string>

#include "ivm.h"
#include "mapped_file.h"

namespace ivm {

// A finding about a file: the loader's result with its location, in words and as stable fields.
struct Finding {
    std::string code;      // "IVM_ERROR_SECTION_CHECKSUM"
    std::string severity;  // "error", "warning", "info", "hint"
    std::string message;   // sentence
    std::string location;  // "/bytes/60" for container problems, "/sections/IVMR/17" for data
    uint32_t rule = 0;     // rule number in format/SPEC.md
};

Finding describe(const ivm_diagnostic& diag);

// "what (IVM_ERROR_X, rule N, at LOCATION)" for an error line.
std::string formatFinding(const Finding& finding);

struct OpenedIvm {
    MappedFile map;
    ivm_file file{};
};

// Maps and parses `path`, then runs ivm_validate(checks) when checks != 0 (on all threads:
// validate_parallel.h, the same verdict and diagnostic). On failure returns false;
// `io_error` is set when the file could not be read at all, otherwise `finding` says what is wrong.
bool openIvm(const std::string& path, uint32_t checks, OpenedIvm* out, Finding* finding, std::string* io_error);

// openIvm for the commands that only use the file: on failure reports the problem as an error line
// naming `path` (the I/O error, else the finding) and returns false.
bool openIvmOrReport(const std::string& path, uint32_t checks, OpenedIvm* out);

}  // namespace ivm
