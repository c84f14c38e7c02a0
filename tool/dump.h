// The annotated hex dump of an .ivm file, field by field (`ivm inspect --dump`).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace ivm {

// The dump of a structurally valid file (ivm_parse succeeds); an empty string otherwise. It reads
// only what parse proved to lie inside the buffer, so it is safe on any bytes.
std::string annotatedDump(const std::vector<uint8_t>& bytes);

}  // namespace ivm
