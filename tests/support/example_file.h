// The worked example of format/SPEC.md: a tiny mesh, the annotated hex dump of its file, and small
// tools to edit .ivm bytes in tests (rebuild a file from raw sections, fix checksums after an edit).
// The dump is generated here and compared verbatim with the specification by spec_test.cpp, so the
// document cannot drift from the code; tests/data/example.ivm holds the same bytes (spec_test.cpp, GoldenFile).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "mesh.h"

namespace ivm::test {

// Three triangles in two clusters, IVM12 records, a short META:
//   cluster 0 (origin 0.5, 0, 0): triangle 0 = vertices 0 1 2 at the unit points (M = I, so M^-1 = I),
//                                 triangle 1 = 0 1 1, degenerate (repeated index), record all zero;
//   cluster 1 (origin 2, 0, 0):   triangle 2 = vertices 3 4 5 at (1,0,0) (1,1,0) (1,1,1).
// Every inverse is exact in float32, so the records are exactly the inverse, with no rounding.
// These arrays are what the stages before the BVH stage leave; see makeExampleFileMesh for the file.
PreparedMesh makeExampleMesh();

// The mesh of the worked example's file (tests/data/example.ivm, format/SPEC.md section 13):
// makeExampleMesh() after the converter's own last stage, buildStoredBvh, so the file carries BVHN
// exactly as `ivm convert` writes it. The example is already in leaf order, so the stage only adds
// the BVHN elements (spec_test.cpp checks that it moves nothing).
PreparedMesh makeExampleFileMesh();

// The annotated dump of any structurally valid .ivm file: one line per field (header, every table
// entry, every element of the known sections), runs of zero padding collapsed to one line.
// Returns an empty string when the bytes do not parse.
std::string annotatedDump(const std::vector<uint8_t>& bytes);

// The block that format/SPEC.md must contain verbatim between <!-- example:begin --> and
// <!-- example:end -->: a fenced code block holding annotatedDump(serializeIvm(makeExampleFileMesh())).
std::string exampleSpecBlock();

// Path of a file in the source tree ("tests/data/example.ivm" -> absolute path).
std::string sourcePath(const std::string& relative);

std::vector<uint8_t> readFileBytes(const std::string& path);

// ---- editing .ivm bytes ----------------------------------------------------------------------

// One section as a test describes it; assembleIvm lays sections out in the given order, 64-aligned,
// with correct size, checksums and header, exactly as the writer would.
struct RawSection {
    uint32_t type = 0;
    uint32_t flags = 0;
    uint32_t stride = 1;
    uint32_t format = 0;
    uint64_t count = 0;
    std::vector<uint8_t> payload;
};

std::vector<RawSection> extractSections(const std::vector<uint8_t>& bytes);  // of a structurally valid file
std::vector<uint8_t> assembleIvm(const std::vector<RawSection>& sections);

uint64_t get64(const std::vector<uint8_t>& b, size_t at);
uint32_t get32(const std::vector<uint8_t>& b, size_t at);
void put64(std::vector<uint8_t>& b, size_t at, uint64_t v);
void put32(std::vector<uint8_t>& b, size_t at, uint32_t v);
void put16(std::vector<uint8_t>& b, size_t at, uint16_t v);
void putFloat(std::vector<uint8_t>& b, size_t at, float v);
void putDouble(std::vector<uint8_t>& b, size_t at, double v);

// Byte offset of field `field_offset` of section-table entry `index`.
size_t entryAt(uint32_t index, uint32_t field_offset = 0);
// Table index of the first entry of `type`, or -1.
int findEntry(const std::vector<uint8_t>& b, uint32_t type);
// Payload offset of the section of `type` (the file must have it).
size_t payloadOf(const std::vector<uint8_t>& b, uint32_t type);

// Recompute checksums after an edit. Each reads the (possibly edited) header fields and stays inside
// the buffer whatever they say; out-of-range values are left as they are.
void fixSectionChecksums(std::vector<uint8_t>& b);  // every entry whose payload lies in the buffer
void fixTableChecksum(std::vector<uint8_t>& b);
void fixHeaderChecksum(std::vector<uint8_t>& b);
void fixAllChecksums(std::vector<uint8_t>& b);  // sections, then table, then header

}  // namespace ivm::test
