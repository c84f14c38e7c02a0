#include "diagnostics.h"

#include <cstdio>
#include <mutex>

namespace ivm {
namespace {
std::mutex& stderrLock() {
    static std::mutex m;
    return m;
}
const char* severityName(Severity s) {
    switch (s) {
    case Severity::kError: return "error";
    case Severity::kWarning: return "warning";
    case Severity::kInfo: return "info";
    }
    return "error";
}
}  // namespace

void writeStderr(const std::string& text) {
    std::lock_guard<std::mutex> lock(stderrLock());
    std::fwrite(text.data(), 1, text.size(), stderr);
    std::fflush(stderr);
}

void report(Severity severity, const std::string& path, const std::string& what, const std::string& detail,
            const std::string& hint) {
    std::string line = std::string("ivm: ") + severityName(severity) + ": ";
    if (!path.empty()) line += path + ": ";
    line += what;
    if (!detail.empty()) line += " (" + detail + ")";
    line += "\n";
    if (!hint.empty()) line += "  hint: " + hint + "\n";
    writeStderr(line);
}

}  // namespace ivm
