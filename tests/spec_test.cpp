// format/SPEC.md against the code: the worked example is regenerated and must appear verbatim, every
// result code must appear with its rule number, and tests/data/example.ivm must be exactly the bytes
// the writer makes of the example mesh today.
//
// After a deliberate format change, run the suite once with IVM_UPDATE_EXAMPLE=1 in the environment:
// it rewrites the example block of SPEC.md and tests/data/example.ivm, then review the diff.
#include <gtest/gtest.h>

#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

#include "ivm.h"
#include "support/example_file.h"
#include "writer.h"

namespace ivm::test {
namespace {

const char* const kBegin = "<!-- example:begin -->\n";
const char* const kEnd = "<!-- example:end -->";

bool updating() {
    const char* v = std::getenv("IVM_UPDATE_EXAMPLE");
    return v && *v && std::string(v) != "0";
}

std::string readText(const std::string& path) {
    const std::vector<uint8_t> b = readFileBytes(path);
    return std::string(b.begin(), b.end());
}

void writeBytes(const std::string& path, const void* data, size_t size) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
    ASSERT_TRUE(out.good()) << path;
}

TEST(SpecExample, DumpAppearsVerbatimBetweenMarkers) {
    const std::string path = sourcePath("format/SPEC.md");
    std::string spec = readText(path);
    const size_t begin = spec.find(kBegin);
    ASSERT_NE(begin, std::string::npos) << "no " << kBegin << " in " << path;
    const size_t body = begin + std::string(kBegin).size();
    const size_t end = spec.find(kEnd, body);
    ASSERT_NE(end, std::string::npos) << "no " << kEnd << " after the begin marker";
    EXPECT_EQ(spec.find(kBegin, body), std::string::npos) << "two begin markers";

    const std::string expected = exampleSpecBlock();
    if (updating()) {
        spec.replace(body, end - body, expected);
        writeBytes(path, spec.data(), spec.size());
        return;
    }
    EXPECT_EQ(spec.substr(body, end - body), expected)
        << "format/SPEC.md's worked example is out of date; rerun with IVM_UPDATE_EXAMPLE=1 and review the diff";
}

TEST(SpecExample, DumpCoversEveryByteOfTheFile) {
    const std::vector<uint8_t> bytes = serializeIvm(makeExampleMesh());
    ASSERT_FALSE(bytes.empty());
    const std::string dump = annotatedDump(bytes);
    ASSERT_FALSE(dump.empty());
    EXPECT_NE(dump.find("end of file: " + std::to_string(bytes.size()) + " bytes"), std::string::npos);
    const std::string spec = readText(sourcePath("format/SPEC.md"));
    EXPECT_NE(spec.find("A complete file of " + std::to_string(bytes.size()) + " bytes"), std::string::npos)
        << "section 13's prose gives the wrong file size";
    // Each line's offset plus its byte count is the next line's offset: nothing skipped, nothing twice.
    uint64_t expect_at = 0;
    size_t pos = 0;
    while (pos < dump.size()) {
        const size_t eol = dump.find('\n', pos);
        const std::string line = dump.substr(pos, eol - pos);
        pos = eol + 1;
        if (line.rfind("==", 0) == 0 || line.rfind("end of file", 0) == 0) continue;
        const uint64_t at = std::stoull(line.substr(0, 6), nullptr, 16);
        EXPECT_EQ(at, expect_at) << line;
        const std::string field = line.substr(8, 47);
        if (field.rfind("00 ..", 0) == 0) {
            const size_t up = line.find("up to 0x");
            ASSERT_NE(up, std::string::npos) << line;
            expect_at = std::stoull(line.substr(up + 8), nullptr, 16);
            continue;
        }
        size_t n = 0;
        for (size_t i = 0; i + 1 < field.size(); i += 3)
            if (field[i] != ' ') ++n;
        expect_at = at + n;
    }
    EXPECT_EQ(expect_at, bytes.size());
}

TEST(SpecRules, EveryResultCodeIsInTheSpecWithItsRule) {
    const std::string spec = readText(sourcePath("format/SPEC.md"));
    for (int r = 0; r < IVM_RESULT_COUNT; ++r) {
        const ivm_result result = static_cast<ivm_result>(r);
        const std::string name = ivm_result_name(result);
        const uint32_t rule = ivm_result_rule(result);
        EXPECT_NE(spec.find("`" + name + "`"), std::string::npos) << name << " is not in format/SPEC.md";
        if (rule) {
            // The rules table has one row per rule: "| 4 | `IVM_ERROR_HEADER_CHECKSUM` | ...".
            const std::string row = "| " + std::to_string(rule) + " | `" + name + "` |";
            EXPECT_NE(spec.find(row), std::string::npos) << "format/SPEC.md lacks the row " << row;
        }
    }
}

TEST(SpecRules, RuleNumbersAreOneToTwentyNineEachOnce) {
    std::vector<int> seen(30, 0);
    for (int r = 0; r < IVM_RESULT_COUNT; ++r) {
        const uint32_t rule = ivm_result_rule(static_cast<ivm_result>(r));
        ASSERT_LE(rule, 29u);
        if (rule) ++seen[rule];
    }
    for (int k = 1; k <= 29; ++k) EXPECT_EQ(seen[k], 1) << "rule " << k;
}

// The catalogue's rows carry the header's type codes and strides.
TEST(SpecTables, SectionCatalogueMatchesTheHeader) {
    const std::string spec = readText(sourcePath("format/SPEC.md"));
    const struct {
        uint32_t type;
        const char* stride;
    } rows[] = {{IVM_SECTION_ORIG, "32"}, {IVM_SECTION_CLUS, "64"}, {IVM_SECTION_IVMR, "36 or 48"},
                {IVM_SECTION_TRIS, "12"}, {IVM_SECTION_VPOS, "12"}, {IVM_SECTION_TFLG, "1"},
                {IVM_SECTION_TSRC, "4"},  {IVM_SECTION_VSRC, "4"},  {IVM_SECTION_VNRM, "12"},
                {IVM_SECTION_VUV0, "8"},  {IVM_SECTION_TERR, "4"},  {IVM_SECTION_BVHN, "256"},
                {IVM_SECTION_META, "1"}};
    for (const auto& r : rows) {
        char name[5], code[16];
        ivm_section_type_name(r.type, name);
        std::snprintf(code, sizeof code, "0x%08X", r.type);
        const std::string row = "| `" + std::string(name) + "` | `" + code + "` | " + r.stride + " |";
        EXPECT_NE(spec.find(row), std::string::npos) << "format/SPEC.md lacks the catalogue row " << row;
    }
    EXPECT_EQ(IVM_TRIS_STRIDE, 12u);
    EXPECT_EQ(IVM_RECORD_IVM9_STRIDE, 36u);
    EXPECT_EQ(IVM_RECORD_IVM12_STRIDE, 48u);
}

// The header and entry tables give the struct offsets of loader/ivm.h.
TEST(SpecTables, FieldOffsetsMatchTheStructs) {
    const std::string spec = readText(sourcePath("format/SPEC.md"));
    const struct {
        size_t offset, size;
        const char* field;
    } fields[] = {
        {offsetof(ivm_header, version_major), 2, "version_major"},
        {offsetof(ivm_header, version_minor), 2, "version_minor"},
        {offsetof(ivm_header, header_size), 4, "header_size"},
        {offsetof(ivm_header, file_size), 8, "file_size"},
        {offsetof(ivm_header, section_table_offset), 8, "section_table_offset"},
        {offsetof(ivm_header, section_count), 4, "section_count"},
        {offsetof(ivm_header, section_entry_size), 4, "section_entry_size"},
        {offsetof(ivm_header, table_checksum), 4, "table_checksum"},
        {offsetof(ivm_header, header_checksum), 4, "header_checksum"},
        {offsetof(ivm_section_entry, offset), 8, "offset"},
        {offsetof(ivm_section_entry, size), 8, "size"},
        {offsetof(ivm_section_entry, count), 8, "count"},
        {offsetof(ivm_section_entry, stride), 4, "stride"},
        {offsetof(ivm_section_entry, format), 4, "format"},
        {offsetof(ivm_section_entry, checksum), 4, "checksum"},
        {offsetof(ivm_frame, origin_mode), 4, "origin_mode"},
        {offsetof(ivm_cluster, first_triangle), 4, "first_triangle"},
        {offsetof(ivm_cluster, triangle_count), 4, "triangle_count"},
        {offsetof(ivm_cluster, first_vertex), 4, "first_vertex"},
        {offsetof(ivm_cluster, vertex_count), 4, "vertex_count"},
        {offsetof(ivm_cluster, bounds_min), 12, "bounds_min"},
        {offsetof(ivm_cluster, bounds_max), 12, "bounds_max"},
    };
    for (const auto& f : fields) {
        const std::string row = "| " + std::to_string(f.offset) + " | " + std::to_string(f.size) + " | `" + f.field + "` |";
        EXPECT_NE(spec.find(row), std::string::npos) << "format/SPEC.md lacks the field row " << row;
    }
}

TEST(GoldenFile, WriterReproducesTheCheckedInBytes) {
    std::string error;
    const std::vector<uint8_t> bytes = serializeIvm(makeExampleMesh(), &error);
    ASSERT_FALSE(bytes.empty()) << error;
    const std::string path = sourcePath("tests/data/example.ivm");
    if (updating()) writeBytes(path, bytes.data(), bytes.size());
    const std::vector<uint8_t> golden = readFileBytes(path);
    ASSERT_EQ(golden.size(), bytes.size());
    for (size_t i = 0; i < golden.size(); ++i) ASSERT_EQ(golden[i], bytes[i]) << "first difference at byte " << i;
}

TEST(GoldenFile, ParsesAndValidates) {
    const std::vector<uint8_t> golden = readFileBytes(sourcePath("tests/data/example.ivm"));
    ivm_file file;
    ivm_diagnostic diag;
    ASSERT_EQ(ivm_parse(golden.data(), golden.size(), &file, &diag), IVM_OK) << ivm_result_name(diag.result);
    ASSERT_EQ(ivm_validate(&file, IVM_CHECK_ALL, &diag), IVM_OK) << ivm_result_name(diag.result);
    EXPECT_EQ(file.version_major, 1u);
    EXPECT_EQ(file.version_minor, 1u);
    EXPECT_EQ(file.triangle_count, 3u);
    EXPECT_EQ(file.vertex_count, 6u);
    EXPECT_EQ(file.cluster_count, 2u);
    EXPECT_EQ(file.record_format, IVM_RECORD_IVM12);
    EXPECT_EQ(file.record_floats, 12u);
    EXPECT_EQ(file.section_count, 9u);
    ASSERT_NE(file.metadata, nullptr);
    EXPECT_EQ(std::string(file.metadata, file.metadata_size), makeExampleMesh().metadata_json);
    EXPECT_EQ(file.normals, nullptr);
    EXPECT_EQ(file.texcoords, nullptr);
    EXPECT_EQ(file.error_bounds, nullptr);
    EXPECT_EQ(file.bvh_nodes, nullptr);
    EXPECT_EQ(file.triangle_flags[1], IVM_TRI_DEGENERATE | IVM_TRI_REPEATED_INDEX);
}

// The example's records are the exact inverses, so they reproduce the barycentric identities exactly:
// b_k(v_j) = [k == j], and the plane q' . v = 1 at every vertex.
TEST(GoldenFile, RecordsInvertTheirTriangles) {
    const PreparedMesh m = makeExampleMesh();
    for (size_t t = 0; t < m.triangleCount(); ++t) {
        if (m.triangle_flags[t] & IVM_TRI_DEGENERATE) continue;
        for (int j = 0; j < 3; ++j) {
            const float* v = &m.positions[3 * m.indices[3 * t + j]];
            float q = 0;
            for (int k = 0; k < 3; ++k) {
                const float* r = &m.records[12 * t + 4 * k];
                EXPECT_EQ(r[0] * v[0] + r[1] * v[1] + r[2] * v[2], k == j ? 1.0f : 0.0f) << "triangle " << t;
                q += r[3] * v[k];
            }
            EXPECT_EQ(q, 1.0f) << "triangle " << t << " vertex " << j;
        }
    }
}

}  // namespace
}  // namespace ivm::test
