// Turns a PreparedMesh into the bytes of an .ivm file and puts them on disk without ever leaving a
// partial file behind.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "mesh.h"

namespace ivm {

// The file's bytes. Deterministic: the same mesh gives the same bytes (no timestamps, zero padding,
// sections in a fixed order). The result is re-parsed and fully validated before it is returned;
// `error` receives the loader's diagnostic when that fails, and the vector is then empty.
std::vector<uint8_t> serializeIvm(const PreparedMesh& mesh, std::string* error = nullptr);

// Outcome of writeFileAtomic.
enum class WriteStatus { kOk, kExists, kCannotWrite };

// Writes bytes to a temporary file beside `path`, flushes it, then renames it over `path`. Refuses an
// existing `path` unless `overwrite`. On failure no file is left behind; `error` says why.
WriteStatus writeFileAtomic(const std::string& path, const std::vector<uint8_t>& bytes, bool overwrite,
                            std::string* error);

}  // namespace ivm
