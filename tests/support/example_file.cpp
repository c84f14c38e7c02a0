#include "support/example_file.h"

#include <algorithm>
#include <cinttypes>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include "dump.h"
#include "ivm.h"
#include "stages/stages.h"
#include "writer.h"

#ifndef IVM_SOURCE_DIR
#error "IVM_SOURCE_DIR must name the source tree"
#endif

namespace ivm::test {

PreparedMesh makeExampleMesh() {
    PreparedMesh m;
    m.frame.translation[0] = 100.0;
    m.frame.translation[1] = -20.0;
    m.frame.translation[2] = 5.25;
    m.frame.origin_mode = IVM_ORIGIN_LOCAL;
    m.frame.reserved = 0;

    ivm_cluster c0{};
    c0.origin[0] = 0.5;
    c0.first_triangle = 0;
    c0.triangle_count = 2;
    c0.first_vertex = 0;
    c0.vertex_count = 3;
    for (int k = 0; k < 3; ++k) {
        c0.bounds_min[k] = 0.0f;
        c0.bounds_max[k] = 1.0f;
    }
    ivm_cluster c1{};
    c1.origin[0] = 2.0;
    c1.first_triangle = 2;
    c1.triangle_count = 1;
    c1.first_vertex = 3;
    c1.vertex_count = 3;
    c1.bounds_min[0] = 1.0f;
    c1.bounds_min[1] = 0.0f;
    c1.bounds_min[2] = 0.0f;
    for (int k = 0; k < 3; ++k) c1.bounds_max[k] = 1.0f;
    m.clusters = {c0, c1};

    m.record_format = IVM_RECORD_IVM12;
    m.indices = {0, 1, 2, /**/ 0, 1, 1, /**/ 3, 4, 5};
    m.positions = {1, 0, 0, 0, 1, 0, 0, 0, 1, /* cluster 1 */ 1, 0, 0, 1, 1, 0, 1, 1, 1};
    // Rows (r_k, q'_k). Triangle 0: M = I. Triangle 2: M = [[1 1 1] [0 1 1] [0 0 1]] (columns are the
    // vertices), M^-1 = [[1 -1 0] [0 1 -1] [0 0 1]], q' = r0 + r1 + r2 = (1, 0, 0): the plane x = 1.
    m.records = {
        1, 0, 0, 1, /**/ 0, 1, 0, 1, /**/ 0, 0, 1, 1,   // triangle 0
        0, 0, 0, 0, /**/ 0, 0, 0, 0, /**/ 0, 0, 0, 0,   // triangle 1: degenerate, all zero bits
        1, -1, 0, 1, /**/ 0, 1, -1, 0, /**/ 0, 0, 1, 0  // triangle 2
    };
    m.triangle_flags = {0, IVM_TRI_DEGENERATE | IVM_TRI_REPEATED_INDEX, 0};
    m.source_triangles = {0, 2, 1};
    m.source_vertices = {0, 1, 2, 3, 4, 5};
    m.metadata_json = "{\"source\":\"example.obj\"}";
    return m;
}

PreparedMesh makeExampleFileMesh() {
    PreparedMesh m = makeExampleMesh();
    // The converter's settings but BVHN format 1: the worked example of SPEC section 13 describes
    // format 1's two levels node by node (`ivm convert --bvh two-level`).
    ConvertSettings settings;
    settings.bvh_format = IVM_BVH_FORMAT_WIDE8;
    buildStoredBvh(settings, &m);
    return m;
}

std::string annotatedDump(const std::vector<uint8_t>& bytes) { return ivm::annotatedDump(bytes); }

std::string exampleSpecBlock() {
    std::string error;
    const std::vector<uint8_t> bytes = serializeIvm(makeExampleFileMesh(), &error);
    if (bytes.empty()) throw std::runtime_error("example mesh does not serialize: " + error);
    return "```text\n" + annotatedDump(bytes) + "```\n";
}

std::string sourcePath(const std::string& relative) { return std::string(IVM_SOURCE_DIR) + "/" + relative; }

std::vector<uint8_t> readFileBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error("cannot read " + path);
    return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// ---- editing ------------------------------------------------------------------------------------

uint64_t get64(const std::vector<uint8_t>& b, size_t at) {
    uint64_t v;
    std::memcpy(&v, &b.at(at + 7) - 7, 8);
    return v;
}
uint32_t get32(const std::vector<uint8_t>& b, size_t at) {
    uint32_t v;
    std::memcpy(&v, &b.at(at + 3) - 3, 4);
    return v;
}
void put64(std::vector<uint8_t>& b, size_t at, uint64_t v) { std::memcpy(&b.at(at + 7) - 7, &v, 8); }
void put32(std::vector<uint8_t>& b, size_t at, uint32_t v) { std::memcpy(&b.at(at + 3) - 3, &v, 4); }
void put16(std::vector<uint8_t>& b, size_t at, uint16_t v) { std::memcpy(&b.at(at + 1) - 1, &v, 2); }
void putFloat(std::vector<uint8_t>& b, size_t at, float v) { std::memcpy(&b.at(at + 3) - 3, &v, 4); }
void putDouble(std::vector<uint8_t>& b, size_t at, double v) { std::memcpy(&b.at(at + 7) - 7, &v, 8); }

size_t entryAt(uint32_t index, uint32_t field_offset) {
    return IVM_HEADER_SIZE + size_t{index} * IVM_SECTION_ENTRY_SIZE + field_offset;
}

int findEntry(const std::vector<uint8_t>& b, uint32_t type) {
    const uint32_t n = get32(b, 32);
    for (uint32_t i = 0; i < n && entryAt(i + 1) <= b.size(); ++i)
        if (get32(b, entryAt(i)) == type) return static_cast<int>(i);
    return -1;
}

size_t payloadOf(const std::vector<uint8_t>& b, uint32_t type) {
    const int i = findEntry(b, type);
    if (i < 0) {
        char name[5];
        ivm_section_type_name(type, name);
        throw std::runtime_error(std::string("no section ") + name);
    }
    return static_cast<size_t>(get64(b, entryAt(static_cast<uint32_t>(i), 8)));
}

std::vector<RawSection> extractSections(const std::vector<uint8_t>& bytes) {
    ivm_file file;
    if (ivm_parse(bytes.data(), bytes.size(), &file, nullptr) != IVM_OK) throw std::runtime_error("extractSections: file does not parse");
    std::vector<RawSection> out;
    for (uint32_t i = 0; i < file.section_count; ++i) {
        ivm_section s;
        ivm_section_at(&file, i, &s);
        RawSection r;
        r.type = s.type;
        r.flags = s.flags;
        r.stride = s.stride;
        r.format = s.format;
        r.count = s.count;
        if (s.size) r.payload.assign(static_cast<const uint8_t*>(s.data), static_cast<const uint8_t*>(s.data) + s.size);
        out.push_back(std::move(r));
    }
    return out;
}

std::vector<uint8_t> assembleIvm(const std::vector<RawSection>& sections) {
    std::vector<SectionPayload> payloads;
    for (const RawSection& s : sections)
        payloads.push_back(SectionPayload{s.type, s.flags, s.stride, s.format, s.count,
                                          s.payload.empty() ? nullptr : s.payload.data(), s.payload.size()});
    return layoutIvm(payloads);
}

void fixSectionChecksums(std::vector<uint8_t>& b) {
    if (b.size() < IVM_HEADER_SIZE) return;
    const uint64_t n = get32(b, 32);
    for (uint64_t i = 0; i < n && entryAt(static_cast<uint32_t>(i + 1)) <= b.size(); ++i) {
        const size_t e = entryAt(static_cast<uint32_t>(i));
        const uint64_t offset = get64(b, e + 8), size = get64(b, e + 16);
        if (offset > b.size() || size > b.size() - offset) continue;
        put32(b, e + 40, ivm_crc32c(0, b.data() + offset, static_cast<size_t>(size)));
    }
}

void fixTableChecksum(std::vector<uint8_t>& b) {
    if (b.size() < IVM_HEADER_SIZE) return;
    const uint64_t n = get32(b, 32);
    const uint64_t end = IVM_HEADER_SIZE + n * IVM_SECTION_ENTRY_SIZE;
    if (end > b.size()) return;
    put32(b, 44, ivm_crc32c(0, b.data() + IVM_HEADER_SIZE, static_cast<size_t>(end - IVM_HEADER_SIZE)));
}

void fixHeaderChecksum(std::vector<uint8_t>& b) {
    if (b.size() < IVM_HEADER_SIZE) return;
    put32(b, 60, ivm_crc32c(0, b.data(), 60));
}

void fixAllChecksums(std::vector<uint8_t>& b) {
    fixSectionChecksums(b);
    fixTableChecksum(b);
    fixHeaderChecksum(b);
}

}  // namespace ivm::test
