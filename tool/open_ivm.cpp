#include "open_ivm.h"

#include "diagnostics.h"
#include "validate_parallel.h"

namespace ivm {

Finding describe(const ivm_diagnostic& diag) {
    Finding f;
    f.code = ivm_result_name(diag.result);
    f.severity = "error";  // every loader result is an error; warnings come from deeper checks
    f.message = ivm_result_string(diag.result);
    f.rule = ivm_result_rule(diag.result);
    if (diag.section_type != 0 && diag.element != IVM_NO_LOCATION && diag.byte_offset == IVM_NO_LOCATION) {
        char type[5];
        ivm_section_type_name(diag.section_type, type);
        f.location = std::string("/sections/") + type + "/" + std::to_string(diag.element);
    } else if (diag.byte_offset != IVM_NO_LOCATION) {
        f.location = "/bytes/" + std::to_string(diag.byte_offset);
    } else if (diag.section_type != 0) {
        char type[5];
        ivm_section_type_name(diag.section_type, type);
        f.location = std::string("/sections/") + type;
    } else {
        f.location = "/";
    }
    return f;
}

std::string formatFinding(const Finding& f) {
    // Deep findings belong to no loader rule (rule 0); say the rule only where there is one.
    const std::string rule = f.rule ? ", rule " + std::to_string(f.rule) : std::string();
    return f.message + " (" + f.code + rule + ", at " + f.location + ")";
}

bool openIvm(const std::string& path, uint32_t checks, OpenedIvm* out, Finding* finding, std::string* io_error) {
    if (!out->map.open(path, io_error)) return false;
    ivm_diagnostic diag;
    ivm_result r = ivm_parse(out->map.data(), out->map.size(), &out->file, &diag);
    if (r == IVM_OK && checks) r = validateInParallel(out->file, checks, &diag);
    if (r != IVM_OK) {
        if (finding) *finding = describe(diag);
        return false;
    }
    return true;
}

bool openIvmOrReport(const std::string& path, uint32_t checks, OpenedIvm* out) {
    Finding finding;
    std::string io_error;
    if (openIvm(path, checks, out, &finding, &io_error)) return true;
    reportError(path, io_error.empty() ? formatFinding(finding) : io_error);
    return false;
}

}  // namespace ivm
