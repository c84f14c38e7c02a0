// format/SPEC.md against the code: the worked example is regenerated and must appear verbatim, every
// result code must appear with its rule number, and tests/data/example.ivm must be exactly the bytes
// the writer makes of the example mesh today.
//
// After a deliberate format change, run the suite once with IVM_UPDATE_EXAMPLE=1 in the environment:
// it rewrites the example block of SPEC.md and tests/data/example.ivm, then review the diff.
#include <gtest/gtest.h>

#include <cstddef>
#include <cstdio>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <fstream>
#include <string>

#include "ivm.h"
#include "stages/stages.h"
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
    const std::vector<uint8_t> bytes = serializeIvm(makeExampleFileMesh());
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
    const std::vector<uint8_t> bytes = serializeIvm(makeExampleFileMesh(), &error);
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
    EXPECT_EQ(file.section_count, 10u);  // the nine of makeExampleMesh() plus BVHN
    ASSERT_NE(file.metadata, nullptr);
    EXPECT_EQ(std::string(file.metadata, file.metadata_size), makeExampleMesh().metadata_json);
    EXPECT_EQ(file.normals, nullptr);
    EXPECT_EQ(file.texcoords, nullptr);
    EXPECT_EQ(file.error_bounds, nullptr);
    EXPECT_NE(file.bvh, nullptr);  // BVHN format 1, and it passed rules 27 to 29 above (IVM_CHECK_ALL)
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

// Section 13's prose says what BVHN the converter's stage builds for the example and that it moves
// nothing else; every expected value here is derived from the mesh by hand (in the comments), so a
// change in the builder that alters the example fails here as well as in the verbatim dump above.
TEST(GoldenFile, ExampleBvhnIsWhatSection13Describes) {
    const PreparedMesh before = makeExampleMesh();
    const PreparedMesh m = makeExampleFileMesh();
    // Already in leaf and reference order: the stage moves no triangle, vertex or cluster.
    EXPECT_EQ(m.records, before.records);
    EXPECT_EQ(m.indices, before.indices);
    EXPECT_EQ(m.positions, before.positions);
    EXPECT_EQ(m.triangle_flags, before.triangle_flags);
    EXPECT_EQ(m.source_triangles, before.source_triangles);
    EXPECT_EQ(m.source_vertices, before.source_vertices);
    ASSERT_EQ(m.clusters.size(), before.clusters.size());
    EXPECT_EQ(std::memcmp(m.clusters.data(), before.clusters.data(), m.clusters.size() * sizeof(ivm_cluster)), 0);

    // Header, top root, one bottom root per cluster (each cluster has one non-degenerate triangle).
    ASSERT_EQ(m.bvh.size(), 4u);
    ivm_bvh_header h;
    std::memcpy(&h, &m.bvh[0], sizeof h);
    EXPECT_EQ(h.width, 8u);
    EXPECT_EQ(h.top_node_count, 1u);
    EXPECT_EQ(h.cluster_refs, 2u);
    EXPECT_EQ(h.max_leaf_triangles, 1u);
    EXPECT_EQ(h.top_depth, 1u);
    EXPECT_EQ(h.bottom_depth, 1u);

    // Mesh-frame bounds: rounded to float32, then one ulp outwards (wide_bvh.cpp roundDown/roundUp),
    // even where the float64 sum is exact. Cluster 0: [0,1]^3 + (0.5,0,0); cluster 1: [1,1]x[0,1]^2 + (2,0,0).
    const float inf = std::numeric_limits<float>::infinity();
    auto down = [&](float v) { return std::nextafter(v, -inf); };
    auto up = [&](float v) { return std::nextafter(v, inf); };
    const float ref_lo[2][3] = {{down(0.5f), down(0.0f), down(0.0f)}, {down(3.0f), down(0.0f), down(0.0f)}};
    const float ref_hi[2][3] = {{up(1.5f), up(1.0f), up(1.0f)}, {up(3.0f), up(1.0f), up(1.0f)}};
    EXPECT_EQ(down(0.0f), -std::numeric_limits<float>::denorm_min());  // the prose's "-1e-45"
    for (int k = 0; k < 3; ++k) {
        EXPECT_EQ(h.bounds_lo[k], std::fmin(ref_lo[0][k], ref_lo[1][k])) << k;
        EXPECT_EQ(h.bounds_hi[k], std::fmax(ref_hi[0][k], ref_hi[1][k])) << k;
    }
    const ivm_bvh_node& top = m.bvh[1];
    for (uint32_t c = 0; c < 2; ++c) {
        EXPECT_EQ(top.child[c], 2 + c) << "bottom trees follow the top level in reference order";
        EXPECT_EQ(top.meta[c], IVM_BVH_META_CLUSTER | c);
        for (int k = 0; k < 3; ++k) {
            EXPECT_EQ(top.bounds_lo[k][c], ref_lo[c][k]) << "cluster " << c << " axis " << k;
            EXPECT_EQ(top.bounds_hi[k][c], ref_hi[c][k]) << "cluster " << c << " axis " << k;
        }
    }
    // Leaves in the local frame: exactly the VPOS box of triangle 0 (cluster 0) and triangle 2 (cluster 1).
    const float leaf_lo[2][3] = {{0, 0, 0}, {1, 0, 0}}, leaf_hi[2][3] = {{1, 1, 1}, {1, 1, 1}};
    const uint32_t leaf_first[2] = {0, 2};
    for (uint32_t c = 0; c < 2; ++c) {
        const ivm_bvh_node& leaf = m.bvh[2 + c];
        EXPECT_EQ(leaf.child[0], leaf_first[c]);
        EXPECT_EQ(leaf.meta[0], 1u) << "one triangle: cluster 0's degenerate triangle 1 is in no leaf";
        for (int k = 0; k < 3; ++k) {
            EXPECT_EQ(leaf.bounds_lo[k][0], leaf_lo[c][k]);
            EXPECT_EQ(leaf.bounds_hi[k][0], leaf_hi[c][k]);
        }
    }
    // Every other slot is empty: link 0xFFFFFFFF, meta 0, box +0.0.
    for (size_t e = 1; e < 4; ++e)
        for (int slot = e == 1 ? 2 : 1; slot < 8; ++slot) {
            const ivm_bvh_node& n = m.bvh[e];
            EXPECT_EQ(n.child[slot], IVM_BVH_EMPTY) << "node " << e << " slot " << slot;
            EXPECT_EQ(n.meta[slot], 0u);
            for (int k = 0; k < 3; ++k) {
                EXPECT_TRUE(n.bounds_lo[k][slot] == 0.0f && !std::signbit(n.bounds_lo[k][slot]));
                EXPECT_TRUE(n.bounds_hi[k][slot] == 0.0f && !std::signbit(n.bounds_hi[k][slot]));
            }
        }
}

}  // namespace
}  // namespace ivm::test
