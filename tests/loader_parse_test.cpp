// ivm_parse and the small functions beside it in loader/ivm.h (results, type names, CRC-32C, section
// access), in the header's order. The numbered rules have their own cases in loader_rules_test.cpp;
// random damage is in loader_mutation_test.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <string>

#include "ivm.h"
#include "support/example_file.h"
#include "support/loader_checks.h"
#include "writer.h"

namespace ivm::test {
namespace {

using Bytes = std::vector<uint8_t>;

// ---- results ------------------------------------------------------------------------------------

TEST(LoaderResults, NamesSentencesAndRules) {
    EXPECT_STREQ(ivm_result_name(IVM_OK), "IVM_OK");
    EXPECT_STREQ(ivm_result_name(IVM_ERROR_TRUNCATED), "IVM_ERROR_TRUNCATED");
    EXPECT_STREQ(ivm_result_string(IVM_ERROR_TRUNCATED), "the file is shorter than its header says (truncated)");
    EXPECT_EQ(ivm_result_rule(IVM_OK), 0u);
    EXPECT_EQ(ivm_result_rule(IVM_ERROR_MISALIGNED_BUFFER), 0u);
    EXPECT_EQ(ivm_result_rule(IVM_ERROR_BAD_IDENTIFIER), 1u);
    EXPECT_EQ(ivm_result_rule(IVM_ERROR_DEGENERATE_RECORD), 26u);
    EXPECT_STREQ(ivm_result_name(IVM_RESULT_COUNT), "IVM_UNKNOWN_RESULT");
    EXPECT_STREQ(ivm_result_string(IVM_RESULT_COUNT), "unknown result");
    EXPECT_EQ(ivm_result_rule(IVM_RESULT_COUNT), 0u);
    for (int r = 0; r < IVM_RESULT_COUNT; ++r) {
        const std::string name = ivm_result_name(static_cast<ivm_result>(r));
        EXPECT_EQ(name.rfind(r == 0 ? "IVM_OK" : "IVM_ERROR_", 0), 0u) << name;
        EXPECT_GT(std::strlen(ivm_result_string(static_cast<ivm_result>(r))), 5u) << name;
    }
}

// Rule numbers increase with the enum: the list is in the order of format/SPEC.md.
TEST(LoaderResults, ListIsInRuleOrder) {
    uint32_t last = 0;
    for (int r = 0; r < IVM_RESULT_COUNT; ++r) {
        const uint32_t rule = ivm_result_rule(static_cast<ivm_result>(r));
        if (!rule) continue;
        EXPECT_EQ(rule, last + 1) << ivm_result_name(static_cast<ivm_result>(r));
        last = rule;
    }
    EXPECT_EQ(last, 29u);
}

// ---- section type names ---------------------------------------------------------------------------

TEST(LoaderTypeName, KnownTypesSpellTheirFourCharacters) {
    const struct {
        uint32_t type;
        const char* name;
    } known[] = {{IVM_SECTION_TRIS, "TRIS"}, {IVM_SECTION_IVMR, "IVMR"}, {IVM_SECTION_VPOS, "VPOS"},
                 {IVM_SECTION_CLUS, "CLUS"}, {IVM_SECTION_ORIG, "ORIG"}, {IVM_SECTION_TFLG, "TFLG"},
                 {IVM_SECTION_TSRC, "TSRC"}, {IVM_SECTION_VSRC, "VSRC"}, {IVM_SECTION_VNRM, "VNRM"},
                 {IVM_SECTION_VUV0, "VUV0"}, {IVM_SECTION_TERR, "TERR"}, {IVM_SECTION_BVHN, "BVHN"},
                 {IVM_SECTION_META, "META"}};
    for (const auto& k : known) {
        char out[5];
        ivm_section_type_name(k.type, out);
        EXPECT_STREQ(out, k.name);
        uint32_t from_chars;
        std::memcpy(&from_chars, k.name, 4);  // little-endian host: the code is the characters in order
        EXPECT_EQ(from_chars, k.type) << k.name;
    }
}

TEST(LoaderTypeName, NonPrintableBytesBecomeQuestionMarks) {
    char out[5];
    ivm_section_type_name(0, out);
    EXPECT_STREQ(out, "????");
    ivm_section_type_name(0x7F20417Fu, out);  // DEL, 'A', ' ', DEL
    EXPECT_STREQ(out, "?A ?");
    ivm_section_type_name(0x80FF0A41u, out);
    EXPECT_STREQ(out, "A???");
}

// ---- CRC-32C ------------------------------------------------------------------------------------

TEST(LoaderCrc32c, CheckValue) { EXPECT_EQ(ivm_crc32c(0, "123456789", 9), 0xE3069283u); }

TEST(LoaderCrc32c, KnownVectors) {
    // RFC 3720 (iSCSI) appendix B.4 test patterns.
    uint8_t zeros[32] = {}, ones[32], inc[32], dec[32];
    for (int i = 0; i < 32; ++i) {
        ones[i] = 0xFF;
        inc[i] = static_cast<uint8_t>(i);
        dec[i] = static_cast<uint8_t>(31 - i);
    }
    EXPECT_EQ(ivm_crc32c(0, zeros, 32), 0x8A9136AAu);
    EXPECT_EQ(ivm_crc32c(0, ones, 32), 0x62A8AB43u);
    EXPECT_EQ(ivm_crc32c(0, inc, 32), 0x46DD794Eu);
    EXPECT_EQ(ivm_crc32c(0, dec, 32), 0x113FDB5Cu);
    EXPECT_EQ(ivm_crc32c(0, nullptr, 0), 0u);
    EXPECT_EQ(ivm_crc32c(0x12345678u, "x", 0), 0x12345678u);
}

// Continuing from a previous result equals one pass, for every split point and every alignment of the
// start (the SSE4.2 path handles unaligned heads and tails separately).
TEST(LoaderCrc32c, IncrementalAndUnalignedAgreeWithOnePass) {
    uint8_t data[300];
    for (int i = 0; i < 300; ++i) data[i] = static_cast<uint8_t>(i * 37 + 11);
    for (size_t start = 0; start < 9; ++start) {
        const size_t n = 300 - start;
        uint32_t bitwise = 0xFFFFFFFFu;  // reference: the definition, one bit at a time
        for (size_t i = 0; i < n; ++i) {
            bitwise ^= data[start + i];
            for (int k = 0; k < 8; ++k) bitwise = (bitwise >> 1) ^ (0x82F63B78u & (0u - (bitwise & 1u)));
        }
        bitwise ^= 0xFFFFFFFFu;
        EXPECT_EQ(ivm_crc32c(0, data + start, n), bitwise) << "start " << start;
        for (size_t split = 0; split <= n; split += 7)
            EXPECT_EQ(ivm_crc32c(ivm_crc32c(0, data + start, split), data + start + split, n - split), bitwise)
                << "start " << start << " split " << split;
    }
}

// ---- ivm_parse: arguments ---------------------------------------------------------------------------

TEST(LoaderParse, NullArguments) {
    const Bytes b = exampleBytes();
    ivm_file file;
    ivm_diagnostic diag;
    EXPECT_EQ(ivm_parse(b.data(), b.size(), nullptr, &diag), IVM_ERROR_INVALID_ARGUMENT);
    EXPECT_EQ(diag.result, IVM_ERROR_INVALID_ARGUMENT);
    EXPECT_EQ(ivm_parse(nullptr, b.size(), &file, &diag), IVM_ERROR_INVALID_ARGUMENT);
    EXPECT_EQ(ivm_parse(nullptr, 0, &file, &diag), IVM_ERROR_TRUNCATED);  // no bytes is an empty file
    EXPECT_EQ(ivm_validate(nullptr, IVM_CHECK_ALL, &diag), IVM_ERROR_INVALID_ARGUMENT);
    const ivm_file empty{};
    EXPECT_EQ(ivm_validate(&empty, IVM_CHECK_ALL, nullptr), IVM_ERROR_INVALID_ARGUMENT);
    ivm_section s;
    EXPECT_EQ(ivm_section_at(nullptr, 0, &s), IVM_ERROR_INVALID_ARGUMENT);
    EXPECT_EQ(ivm_find_section(nullptr, IVM_SECTION_TRIS, &s), 0);
}

TEST(LoaderParse, DiagnosticIsOptional) {
    const Bytes b = exampleBytes();
    ExactBuffer buf(b);
    ivm_file file;
    ASSERT_EQ(ivm_parse(buf.data(), buf.size(), &file, nullptr), IVM_OK);
    EXPECT_EQ(ivm_validate(&file, IVM_CHECK_ALL, nullptr), IVM_OK);
    ExactBuffer shorter(b.data(), b.size() - 1);
    EXPECT_EQ(ivm_parse(shorter.data(), shorter.size(), &file, nullptr), IVM_ERROR_TRUNCATED);
}

TEST(LoaderParse, MisalignedBufferIsRejected) {
    const Bytes b = exampleBytes();
    std::vector<uint64_t> storage(b.size() / 8 + 2);
    uint8_t* base = reinterpret_cast<uint8_t*>(storage.data());
    for (size_t shift = 1; shift < 8; ++shift) {
        std::memcpy(base + shift, b.data(), b.size());
        ivm_file file;
        ivm_diagnostic diag;
        EXPECT_EQ(ivm_parse(base + shift, b.size(), &file, &diag), IVM_ERROR_MISALIGNED_BUFFER) << shift;
    }
    std::memcpy(base + 8, b.data(), b.size());  // 8-byte alignment is enough
    ivm_file file;
    EXPECT_EQ(ivm_parse(base + 8, b.size(), &file, nullptr), IVM_OK);
    EXPECT_EQ(ivm_validate(&file, IVM_CHECK_ALL, nullptr), IVM_OK);
}

// ---- ivm_parse: sizes -------------------------------------------------------------------------------

// Every proper prefix, each in an allocation of exactly its size, so that any read past the end is an
// ASan error in the sanitizer build.
TEST(LoaderParse, EveryTruncatedPrefixIsRejected) {
    for (const Bytes& b : {exampleBytes(), fullExampleBytes()}) {
        for (size_t n = 0; n < b.size(); ++n) {
            ExactBuffer buf(b.data(), n);
            ivm_file file;
            ivm_diagnostic diag;
            ASSERT_EQ(ivm_parse(buf.data(), buf.size(), &file, &diag), IVM_ERROR_TRUNCATED) << "prefix of " << n << " bytes";
            ASSERT_EQ(file.bytes, nullptr);
        }
    }
}

TEST(LoaderParse, OneAppendedByteIsRejected) {
    for (uint8_t extra : {0x00, 0x0A, 0xFF}) {
        Bytes b = exampleBytes();
        b.push_back(extra);
        ExactBuffer buf(b);
        ivm_file file;
        ivm_diagnostic diag;
        EXPECT_EQ(ivm_parse(buf.data(), buf.size(), &file, &diag), IVM_ERROR_TRAILING_BYTES);
        EXPECT_EQ(diag.byte_offset, 16u);  // points at file_size
    }
}

// ---- ivm_parse: views -------------------------------------------------------------------------------

TEST(LoaderParse, ViewsPointIntoTheCallersBytes) {
    const Bytes b = fullExampleBytes();
    ExactBuffer buf(b);
    ivm_file f;
    ASSERT_EQ(ivm_parse(buf.data(), buf.size(), &f, nullptr), IVM_OK);
    EXPECT_EQ(viewsInsideBuffer(f, buf.data(), buf.size()), "");
    ASSERT_NE(f.normals, nullptr);
    ASSERT_NE(f.texcoords, nullptr);
    ASSERT_NE(f.error_bounds, nullptr);
    ASSERT_NE(f.source_vertices, nullptr);
    EXPECT_EQ(f.indices[6], 3u);
    EXPECT_EQ(f.positions[3 * 5 + 2], 1.0f);
    EXPECT_EQ(f.frame->translation[2], 5.25);
    EXPECT_EQ(f.clusters[1].first_vertex, 3u);
    EXPECT_EQ(f.records[2 * 12 + 1], -1.0f);
    EXPECT_EQ(f.source_triangles[1], 2u);
    EXPECT_EQ(f.error_bounds[2], 1e-7f);
    EXPECT_EQ(f.texcoords[2 * 5 + 1], 0.75f);
    EXPECT_EQ(f.normals[3 * 5 + 2], -1.0f);
}

TEST(LoaderParse, SectionAccess) {
    const Bytes b = exampleBytes();
    ExactBuffer buf(b);
    ivm_file f;
    ASSERT_EQ(ivm_parse(buf.data(), buf.size(), &f, nullptr), IVM_OK);
    ivm_section s;
    ASSERT_EQ(ivm_section_at(&f, 2, &s), IVM_OK);
    EXPECT_EQ(s.type, IVM_SECTION_IVMR);
    EXPECT_EQ(s.flags, IVM_SECTION_FLAG_REQUIRED);
    EXPECT_EQ(s.stride, IVM_RECORD_IVM12_STRIDE);
    EXPECT_EQ(s.format, IVM_RECORD_IVM12);
    EXPECT_EQ(s.count, 3u);
    EXPECT_EQ(s.size, 144u);
    EXPECT_EQ(s.offset % 64, 0u);
    EXPECT_EQ(s.data, static_cast<const void*>(f.records));
    EXPECT_EQ(s.checksum, ivm_crc32c(0, s.data, s.size));
    EXPECT_EQ(ivm_section_at(&f, f.section_count, &s), IVM_ERROR_INVALID_ARGUMENT);
    EXPECT_EQ(ivm_section_at(&f, 0, nullptr), IVM_ERROR_INVALID_ARGUMENT);

    ASSERT_EQ(ivm_find_section(&f, IVM_SECTION_META, &s), 1);
    EXPECT_EQ(s.data, static_cast<const void*>(f.metadata));
    EXPECT_EQ(ivm_find_section(&f, IVM_SECTION_VNRM, &s), 0);
    EXPECT_EQ(ivm_find_section(&f, IVM_SECTION_TRIS, nullptr), 1);
}

TEST(LoaderParse, Ivm9Records) {
    PreparedMesh m = makeExampleMesh();
    m.record_format = IVM_RECORD_IVM9;
    std::vector<float> nine;
    for (size_t t = 0; t < m.triangleCount(); ++t)
        for (int k = 0; k < 3; ++k)
            for (int j = 0; j < 3; ++j) nine.push_back(m.records[12 * t + 4 * k + j]);
    m.records = nine;
    std::string error;
    const Bytes b = serializeIvm(m, &error);
    ASSERT_FALSE(b.empty()) << error;
    ExactBuffer buf(b);
    ivm_file f;
    ASSERT_EQ(ivm_parse(buf.data(), buf.size(), &f, nullptr), IVM_OK);
    EXPECT_EQ(f.record_format, IVM_RECORD_IVM9);
    EXPECT_EQ(f.record_floats, 9u);
    EXPECT_EQ(f.records[9 * 2 + 1], -1.0f);
    EXPECT_EQ(ivm_validate(&f, IVM_CHECK_ALL, nullptr), IVM_OK);
    ivm_section s;
    ASSERT_EQ(ivm_find_section(&f, IVM_SECTION_IVMR, &s), 1);
    EXPECT_EQ(s.stride, IVM_RECORD_IVM9_STRIDE);
}

TEST(LoaderParse, EmptyMeshIsValid) {
    PreparedMesh m;  // no triangles, no vertices, no clusters: only the frame
    std::string error;
    const Bytes b = serializeIvm(m, &error);
    ASSERT_FALSE(b.empty()) << error;
    ExactBuffer buf(b);
    ivm_file f;
    ASSERT_EQ(ivm_parse(buf.data(), buf.size(), &f, nullptr), IVM_OK);
    EXPECT_EQ(f.triangle_count, 0u);
    EXPECT_EQ(f.indices, nullptr);
    EXPECT_EQ(f.clusters, nullptr);
    ASSERT_NE(f.frame, nullptr);
    EXPECT_EQ(ivm_validate(&f, IVM_CHECK_ALL, nullptr), IVM_OK);
    EXPECT_EQ(viewsInsideBuffer(f, buf.data(), buf.size()), "");
}

// ---- unknown sections --------------------------------------------------------------------------------

RawSection extraSection(uint32_t flags) {
    RawSection x;
    x.type = 0x41525458u;  // "XTRA", unknown to version 1.0
    x.flags = flags;
    x.stride = 4;
    x.format = 9;
    x.count = 3;
    x.payload = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
    return x;
}

TEST(LoaderUnknownSections, OptionalOneIsSkipped) {
    std::vector<RawSection> sections = extractSections(exampleBytes());
    sections.insert(sections.begin() + 3, extraSection(0));
    const Bytes b = assembleIvm(sections);
    std::string problem;
    EXPECT_EQ(parseAndValidate(b, &problem), IVM_OK);
    EXPECT_EQ(problem, "");
    ExactBuffer buf(b);
    ivm_file f;
    ASSERT_EQ(ivm_parse(buf.data(), buf.size(), &f, nullptr), IVM_OK);
    EXPECT_EQ(f.section_count, 10u);
    EXPECT_EQ(f.triangle_count, 3u);
    ivm_section s;
    ASSERT_EQ(ivm_find_section(&f, 0x41525458u, &s), 1);
    EXPECT_EQ(s.count, 3u);
    EXPECT_EQ(static_cast<const uint8_t*>(s.data)[11], 12);
}

TEST(LoaderUnknownSections, RequiredOneIsRefused) {
    std::vector<RawSection> sections = extractSections(exampleBytes());
    sections.push_back(extraSection(IVM_SECTION_FLAG_REQUIRED));
    const Bytes b = assembleIvm(sections);
    ExactBuffer buf(b);
    ivm_file f;
    ivm_diagnostic diag;
    EXPECT_EQ(ivm_parse(buf.data(), buf.size(), &f, &diag), IVM_ERROR_UNKNOWN_REQUIRED_SECTION);
    EXPECT_EQ(diag.section_type, 0x41525458u);
    EXPECT_EQ(diag.element, 9u);
}

TEST(LoaderUnknownSections, TheirChecksumsAndPaddingAreStillChecked) {
    std::vector<RawSection> sections = extractSections(exampleBytes());
    sections.push_back(extraSection(0));
    Bytes b = assembleIvm(sections);
    b[b.size() - 1] ^= 1;
    std::string problem;
    EXPECT_EQ(parseAndValidate(b, &problem), IVM_ERROR_SECTION_CHECKSUM);
    EXPECT_EQ(problem, "");
}

TEST(LoaderUnknownSections, EmptyOnesNeedNoOffset) {
    std::vector<RawSection> sections = extractSections(exampleBytes());
    RawSection x = extraSection(0);
    x.count = 0;
    x.payload.clear();
    sections.insert(sections.begin(), x);
    std::string problem;
    EXPECT_EQ(parseAndValidate(assembleIvm(sections), &problem), IVM_OK);
    EXPECT_EQ(problem, "");
}

// BVHN is reserved for 1.x: any stride and format, bounds and checksum checked, contents not read.
TEST(LoaderUnknownSections, ReservedBvhnIsAcceptedWithAnyLayout) {
    std::vector<RawSection> sections = extractSections(exampleBytes());
    RawSection bvh;
    bvh.type = IVM_SECTION_BVHN;
    bvh.stride = 32;
    bvh.format = 77;
    bvh.count = 2;
    bvh.payload.assign(64, 0xAB);
    sections.push_back(bvh);
    const Bytes b = assembleIvm(sections);
    ExactBuffer buf(b);
    ivm_file f;
    ASSERT_EQ(ivm_parse(buf.data(), buf.size(), &f, nullptr), IVM_OK);
    EXPECT_EQ(f.bvh_nodes_size, 64u);
    ASSERT_NE(f.bvh_nodes, nullptr);
    EXPECT_EQ(f.bvh_nodes[63], 0xAB);
    EXPECT_EQ(f.bvh, nullptr);  // an unknown format: no tree to follow
    EXPECT_EQ(f.bvh_format, 0u);
    EXPECT_EQ(ivm_validate(&f, IVM_CHECK_ALL, nullptr), IVM_OK);
}

// The two known BVHN formats give the tree's views and say which format they are.
TEST(LoaderParse, BvhViewsSayTheirFormat) {
    const struct {
        Bytes bytes;
        uint32_t format;
    } files[] = {{fullExampleBytes(), IVM_BVH_FORMAT_WIDE8}, {flatExampleBytes(), IVM_BVH_FORMAT_WIDE8_FLAT}};
    for (const auto& file : files) {
        ExactBuffer buf(file.bytes);
        ivm_file f;
        ASSERT_EQ(ivm_parse(buf.data(), buf.size(), &f, nullptr), IVM_OK);
        ivm_section s;
        ASSERT_TRUE(ivm_find_section(&f, IVM_SECTION_BVHN, &s));
        EXPECT_EQ(s.format, file.format);
        EXPECT_EQ(f.bvh_format, file.format);
        EXPECT_EQ(static_cast<const void*>(f.bvh), s.data);
        EXPECT_EQ(static_cast<const void*>(f.bvh_elements), s.data);
        EXPECT_EQ(f.bvh_element_count, s.count);
        EXPECT_EQ(ivm_validate(&f, IVM_CHECK_ALL, nullptr), IVM_OK);
    }
}

// The writer's fixed section order is not required: a reader accepts any table order whose payloads
// increase in offset.
TEST(LoaderParse, AnyTableOrderIsAccepted) {
    std::vector<RawSection> sections = extractSections(fullExampleBytes());
    std::reverse(sections.begin(), sections.end());
    std::string problem;
    EXPECT_EQ(parseAndValidate(assembleIvm(sections), &problem), IVM_OK);
    EXPECT_EQ(problem, "");
}

TEST(LoaderParse, AllSectionsAtTheMaximumCount) {
    std::vector<RawSection> sections = extractSections(exampleBytes());
    for (uint32_t i = 0; sections.size() < IVM_MAX_SECTIONS; ++i) {
        RawSection x = extraSection(0);
        x.type = 0x30303030u + (i % 10) + ((i / 10) % 10 << 8) + ((i / 100) << 16);  // "000" .. "999"-ish
        if (i % 2) x.payload.clear(), x.count = 0;
        sections.push_back(x);
    }
    std::string problem;
    EXPECT_EQ(parseAndValidate(assembleIvm(sections), &problem), IVM_OK);
    EXPECT_EQ(problem, "");
}

}  // namespace
}  // namespace ivm::test
