// Messages for people on stderr, in one style: "ivm: error: PATH: what (detail)". Each message is
// written whole under a lock, so parallel jobs never interleave their lines.
#pragma once

#include <string>

namespace ivm {

enum class Severity { kError, kWarning, kInfo };

void report(Severity severity, const std::string& path, const std::string& what, const std::string& detail = {},
            const std::string& hint = {});
inline void reportError(const std::string& path, const std::string& what, const std::string& detail = {},
                        const std::string& hint = {}) {
    report(Severity::kError, path, what, detail, hint);
}

// "ivm 0.1.0": the `generator` of every JSON document and of the files' metadata.
inline std::string generatorName() { return std::string("ivm ") + IVM_TOOL_VERSION; }

// Writes text to stderr whole, under the same lock (status lines, progress).
void writeStderr(const std::string& text);

}  // namespace ivm
