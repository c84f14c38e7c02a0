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

// One section: its table fields and its payload (size bytes at data; size is normally count * stride,
// but layoutIvm does not insist, so that tests can build malformed files).
struct SectionPayload {
    uint32_t type = 0, flags = 0, stride = 0, format = 0;
    uint64_t count = 0;
    const void* data = nullptr;
    uint64_t size = 0;
};

// Lays out the header, the section table and the payloads (in the given order, each at the next
// multiple of 64, zero padding) with every checksum filled in. No validation: serializeIvm adds it.
std::vector<uint8_t> layoutIvm(const std::vector<SectionPayload>& sections);

// Outcome of writeFileAtomic.
enum class WriteStatus { kOk, kExists, kCannotWrite };

// Writes bytes to a temporary file beside `path`, flushes it, then renames it over `path`. Refuses an
// existing `path` unless `overwrite`. On failure no file is left behind; `error` says why.
WriteStatus writeFileAtomic(const std::string& path, const std::vector<uint8_t>& bytes, bool overwrite,
                            std::string* error);

// Interrupts (SIGINT, SIGTERM): after this call a signal removes every temporary that
// writeFileAtomic has in flight, says so on stderr and exits with 130, so an interrupted batch leaves
// no partial output. Call once, early, from the command's main.
void removeTemporariesOnInterrupt();

}  // namespace ivm
