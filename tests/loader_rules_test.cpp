// Every numbered rule of format/SPEC.md, provoked on purpose: a valid file is edited into one that
// breaks exactly that rule (checksums recomputed where the rule lies deeper than them) and the loader
// must answer with the rule's code. The last test checks that rules 1 to 29 all have a case.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <set>

#include "ivm.h"
#include "support/example_file.h"
#include "support/loader_checks.h"

namespace ivm::test {
namespace {

using Bytes = std::vector<uint8_t>;

enum class Fix {
    kNone,         // the edit alone
    kHeader,       // then the header checksum
    kTableHeader,  // then the table and header checksums
    kAll,          // then payload, table and header checksums
};

struct RuleCase {
    const char* what;
    ivm_result expected;
    Fix fix;
    std::function<void(Bytes&)> edit;
    uint32_t checks = IVM_CHECK_ALL;
    bool full = false;  // start from fullExampleBytes() (all optional sections)
    bool flat = false;  // start from flatExampleBytes() (the same with a format 2 BVHN)
};

// A case on flatExampleBytes(), checksums fixed after the edit.
RuleCase flatCase(const char* what, ivm_result expected, std::function<void(Bytes&)> edit, Fix fix = Fix::kAll) {
    return {what, expected, fix, std::move(edit), IVM_CHECK_ALL, false, true};
}

size_t entry(const Bytes& b, uint32_t type, uint32_t field) {
    const int i = findEntry(b, type);
    if (i < 0) throw std::runtime_error("no such section");
    return entryAt(static_cast<uint32_t>(i), field);
}
size_t payload(const Bytes& b, uint32_t type) { return payloadOf(b, type); }

constexpr uint32_t kEntryFlags = 4, kEntryOffset = 8, kEntrySize = 16, kEntryCount = 24, kEntryStride = 32,
                   kEntryFormat = 36, kEntryReserved = 44;
constexpr uint32_t kXtra = 0x41525458u;  // "XTRA"
constexpr uint32_t kXsrc = 0x43525358u;  // "XSRC"
const float kNaN = std::numeric_limits<float>::quiet_NaN();
const float kInf = std::numeric_limits<float>::infinity();

// Size and count of an element-wise section, together (rule 9 stays satisfied).
void setCount(Bytes& b, uint32_t type, uint64_t count) {
    const uint32_t stride = get32(b, entry(b, type, kEntryStride));
    put64(b, entry(b, type, kEntryCount), count);
    put64(b, entry(b, type, kEntrySize), count * stride);
    if (!count) put64(b, entry(b, type, kEntryOffset), 0);
}

size_t cluster(const Bytes& b, uint32_t c, uint32_t field) { return payload(b, IVM_SECTION_CLUS) + 64 * c + field; }
size_t vertex(const Bytes& b, uint32_t v, uint32_t k) { return payload(b, IVM_SECTION_VPOS) + 12 * v + 4 * k; }
size_t record(const Bytes& b, uint32_t t, uint32_t k) { return payload(b, IVM_SECTION_IVMR) + 48 * t + 4 * k; }
size_t index(const Bytes& b, uint32_t t, uint32_t k) { return payload(b, IVM_SECTION_TRIS) + 12 * t + 4 * k; }
size_t flags(const Bytes& b, uint32_t t) { return payload(b, IVM_SECTION_TFLG) + t; }
// BVHN (fullExampleBytes): element e, and the root of the first bottom tree (the first slot of the top
// root is the reference to cluster 0).
size_t bvhElement(const Bytes& b, uint32_t e) { return payload(b, IVM_SECTION_BVHN) + size_t{IVM_BVH_STRIDE} * e; }
size_t firstBottomRoot(const Bytes& b) { return bvhElement(b, get32(b, bvhElement(b, 1) + IVM_BVH_NODE_CHILD_OFFSET)); }
// Format 2 (flatExampleBytes): field `offset` of slot `s` of node `e`, or of the header.
size_t flatSlot(const Bytes& b, uint32_t e, uint32_t offset, uint32_t s) { return bvhElement(b, e) + offset + 4 * s; }
size_t flatHeader(const Bytes& b, uint32_t offset) { return bvhElement(b, 0) + offset; }
uint32_t flatLeaf(uint32_t cluster, uint32_t triangles) {
    return IVM_BVH_META_LEAF | (cluster << IVM_BVH_LEAF_CLUSTER_SHIFT) | (triangles - 1);
}

std::vector<RuleCase> cases() {
    return {
        // ---- parse: header --------------------------------------------------------------------
        {"identifier: other bytes", IVM_ERROR_BAD_IDENTIFIER, Fix::kNone, [](Bytes& b) { b[1] = 'J'; }},
        {"identifier: high bit stripped (7-bit channel)", IVM_ERROR_BAD_IDENTIFIER, Fix::kNone, [](Bytes& b) { b[0] &= 0x7F; }},
        {"identifier: CR LF turned into LF", IVM_ERROR_BAD_IDENTIFIER, Fix::kNone, [](Bytes& b) { b.erase(b.begin() + 4); }},
        {"identifier: LF turned into CR LF", IVM_ERROR_BAD_IDENTIFIER, Fix::kNone, [](Bytes& b) { b.insert(b.begin() + 7, 0x0D); }},
        {"not an .ivm file at all", IVM_ERROR_BAD_IDENTIFIER, Fix::kNone, [](Bytes& b) { b.assign({'s', 'o', 'l', 'i', 'd', ' ', 'x', '\n'}); }},
        {"truncated: last byte missing", IVM_ERROR_TRUNCATED, Fix::kNone, [](Bytes& b) { b.pop_back(); }},
        {"truncated: inside the identifier", IVM_ERROR_TRUNCATED, Fix::kNone, [](Bytes& b) { b.resize(5); }},
        {"truncated: inside the header", IVM_ERROR_TRUNCATED, Fix::kNone, [](Bytes& b) { b.resize(40); }},
        {"truncated: header only", IVM_ERROR_TRUNCATED, Fix::kNone, [](Bytes& b) { b.resize(64); }},
        {"truncated: table longer than the file", IVM_ERROR_TRUNCATED, Fix::kTableHeader, [](Bytes& b) { put32(b, 32, 255); }},
        {"truncated: empty input", IVM_ERROR_TRUNCATED, Fix::kNone, [](Bytes& b) { b.clear(); }},
        {"major version 2", IVM_ERROR_UNSUPPORTED_VERSION, Fix::kHeader, [](Bytes& b) { put16(b, 8, 2); }},
        {"major version 0, checksum not fixed", IVM_ERROR_UNSUPPORTED_VERSION, Fix::kNone, [](Bytes& b) { put16(b, 8, 0); }},
        {"header bit flip", IVM_ERROR_HEADER_CHECKSUM, Fix::kNone, [](Bytes& b) { b[17] ^= 0x10; }},
        {"minor version changed, checksum not fixed", IVM_ERROR_HEADER_CHECKSUM, Fix::kNone, [](Bytes& b) { put16(b, 10, 2); }},
        {"header checksum itself changed", IVM_ERROR_HEADER_CHECKSUM, Fix::kNone, [](Bytes& b) { b[63] ^= 1; }},
        {"header_size 65", IVM_ERROR_BAD_HEADER, Fix::kHeader, [](Bytes& b) { put32(b, 12, 65); }},
        {"section_table_offset 128", IVM_ERROR_BAD_HEADER, Fix::kHeader, [](Bytes& b) { put64(b, 24, 128); }},
        {"section_entry_size 40", IVM_ERROR_BAD_HEADER, Fix::kHeader, [](Bytes& b) { put32(b, 36, 40); }},
        {"header flags 1", IVM_ERROR_BAD_HEADER, Fix::kHeader, [](Bytes& b) { put32(b, 40, 1); }},
        {"header reserved[1] 1", IVM_ERROR_BAD_HEADER, Fix::kHeader, [](Bytes& b) { put32(b, 52, 1); }},
        {"section_count 257", IVM_ERROR_BAD_HEADER, Fix::kHeader, [](Bytes& b) { put32(b, 32, 257); }},
        {"one byte appended", IVM_ERROR_TRAILING_BYTES, Fix::kNone, [](Bytes& b) { b.push_back(0); }},
        {"file_size one less than the bytes", IVM_ERROR_TRAILING_BYTES, Fix::kHeader, [](Bytes& b) { put64(b, 16, b.size() - 1); }},
        {"file_size one more than the bytes", IVM_ERROR_TRUNCATED, Fix::kHeader, [](Bytes& b) { put64(b, 16, b.size() + 1); }},
        {"table bit flip", IVM_ERROR_TABLE_CHECKSUM, Fix::kNone, [](Bytes& b) { b[entryAt(3, kEntryOffset)] ^= 0x40; }},
        {"table edited, header checksum fixed", IVM_ERROR_TABLE_CHECKSUM, Fix::kHeader, [](Bytes& b) { b[entryAt(7, kEntryFlags)] = 1; }},
        // ---- parse: section entries -------------------------------------------------------------
        {"entry flags bit 1", IVM_ERROR_BAD_SECTION_ENTRY, Fix::kTableHeader, [](Bytes& b) { put32(b, entryAt(2, kEntryFlags), 3); }},
        {"entry reserved 1", IVM_ERROR_BAD_SECTION_ENTRY, Fix::kTableHeader, [](Bytes& b) { put32(b, entryAt(0, kEntryReserved), 1); }},
        {"size not count x stride", IVM_ERROR_SECTION_SIZE, Fix::kTableHeader,
         [](Bytes& b) { put64(b, entry(b, IVM_SECTION_TRIS, kEntrySize), 37); }},
        {"stride 0 with a size", IVM_ERROR_SECTION_SIZE, Fix::kTableHeader,
         [](Bytes& b) { put32(b, entry(b, IVM_SECTION_META, kEntryStride), 0); }},
        {"count x stride overflows 64 bits", IVM_ERROR_SECTION_SIZE, Fix::kTableHeader,
         [](Bytes& b) { put64(b, entry(b, IVM_SECTION_TRIS, kEntryCount), (1ull << 62) + 3); }},
        {"payload past the end of the file", IVM_ERROR_SECTION_BOUNDS, Fix::kTableHeader,
         [](Bytes& b) { put64(b, entry(b, IVM_SECTION_META, kEntryOffset), b.size()); }},
        {"payload over the header", IVM_ERROR_SECTION_BOUNDS, Fix::kTableHeader,
         [](Bytes& b) { put64(b, entry(b, IVM_SECTION_ORIG, kEntryOffset), 0); }},
        {"payload over the section table", IVM_ERROR_SECTION_BOUNDS, Fix::kTableHeader,
         [](Bytes& b) { put64(b, entry(b, IVM_SECTION_ORIG, kEntryOffset), 448); }},
        {"offset near 2^64 (wraps when added)", IVM_ERROR_SECTION_BOUNDS, Fix::kTableHeader,
         [](Bytes& b) { put64(b, entry(b, IVM_SECTION_ORIG, kEntryOffset), ~uint64_t{63}); }},
        {"empty section with an offset", IVM_ERROR_SECTION_BOUNDS, Fix::kTableHeader,
         [](Bytes& b) {
             put64(b, entry(b, IVM_SECTION_META, kEntrySize), 0);
             put64(b, entry(b, IVM_SECTION_META, kEntryCount), 0);
         }},
        {"offset not a multiple of 64", IVM_ERROR_SECTION_ALIGNMENT, Fix::kTableHeader,
         [](Bytes& b) { put64(b, entry(b, IVM_SECTION_ORIG, kEntryOffset), 520); }},
        {"two payloads overlap", IVM_ERROR_SECTION_OVERLAP, Fix::kTableHeader,
         [](Bytes& b) { put64(b, entry(b, IVM_SECTION_CLUS, kEntryOffset), 512); }},
        {"entries not in offset order", IVM_ERROR_SECTION_OVERLAP, Fix::kTableHeader,
         [](Bytes& b) { std::swap_ranges(b.begin() + entryAt(0), b.begin() + entryAt(1), b.begin() + entryAt(1)); }},
        {"type twice", IVM_ERROR_DUPLICATE_SECTION, Fix::kTableHeader,
         [](Bytes& b) { put32(b, entry(b, IVM_SECTION_VSRC, 0), IVM_SECTION_TSRC); }},
        {"unknown type flagged required", IVM_ERROR_UNKNOWN_REQUIRED_SECTION, Fix::kTableHeader,
         [](Bytes& b) {
             put32(b, entry(b, IVM_SECTION_META, kEntryFlags), IVM_SECTION_FLAG_REQUIRED);
             put32(b, entry(b, IVM_SECTION_META, 0), kXtra);
         }},
        {"IVMR format IVM9 with the IVM12 stride", IVM_ERROR_SECTION_LAYOUT, Fix::kTableHeader,
         [](Bytes& b) { put32(b, entry(b, IVM_SECTION_IVMR, kEntryFormat), IVM_RECORD_IVM9); }},
        {"IVMR format 3", IVM_ERROR_SECTION_LAYOUT, Fix::kTableHeader,
         [](Bytes& b) { put32(b, entry(b, IVM_SECTION_IVMR, kEntryFormat), 3); }},
        {"TRIS stride 6 (size still count x stride)", IVM_ERROR_SECTION_LAYOUT, Fix::kTableHeader,
         [](Bytes& b) {
             put32(b, entry(b, IVM_SECTION_TRIS, kEntryStride), 6);
             put64(b, entry(b, IVM_SECTION_TRIS, kEntryCount), 6);
         }},
        {"META format 1", IVM_ERROR_SECTION_LAYOUT, Fix::kTableHeader,
         [](Bytes& b) { put32(b, entry(b, IVM_SECTION_META, kEntryFormat), 1); }},
        {"no TSRC (its entry renamed)", IVM_ERROR_MISSING_SECTION, Fix::kTableHeader,
         [](Bytes& b) {
             put32(b, entry(b, IVM_SECTION_TSRC, kEntryFlags), 0);
             put32(b, entry(b, IVM_SECTION_TSRC, 0), kXsrc);
         }},
        {"no ORIG (its entry renamed)", IVM_ERROR_MISSING_SECTION, Fix::kTableHeader,
         [](Bytes& b) {
             put32(b, entry(b, IVM_SECTION_ORIG, kEntryFlags), 0);
             put32(b, entry(b, IVM_SECTION_ORIG, 0), kXtra);
         }},
        {"TFLG count differs from TRIS", IVM_ERROR_COUNT_MISMATCH, Fix::kTableHeader, [](Bytes& b) { setCount(b, IVM_SECTION_TFLG, 2); }},
        {"IVMR count differs from TRIS", IVM_ERROR_COUNT_MISMATCH, Fix::kTableHeader, [](Bytes& b) { setCount(b, IVM_SECTION_IVMR, 2); }},
        {"VSRC count differs from VPOS", IVM_ERROR_COUNT_MISMATCH, Fix::kTableHeader, [](Bytes& b) { setCount(b, IVM_SECTION_VSRC, 5); }},
        {"VNRM count differs from VPOS", IVM_ERROR_COUNT_MISMATCH, Fix::kTableHeader, [](Bytes& b) { setCount(b, IVM_SECTION_VNRM, 5); }, IVM_CHECK_ALL, true},
        {"TERR count differs from TRIS", IVM_ERROR_COUNT_MISMATCH, Fix::kTableHeader, [](Bytes& b) { setCount(b, IVM_SECTION_TERR, 4); }, IVM_CHECK_ALL, true},
        {"no frame element", IVM_ERROR_COUNT_MISMATCH, Fix::kTableHeader, [](Bytes& b) { setCount(b, IVM_SECTION_ORIG, 0); }},
        {"no cluster for three triangles", IVM_ERROR_COUNT_MISMATCH, Fix::kTableHeader, [](Bytes& b) { setCount(b, IVM_SECTION_CLUS, 0); }},
        // ---- validate ---------------------------------------------------------------------------
        {"payload bit flip", IVM_ERROR_SECTION_CHECKSUM, Fix::kNone, [](Bytes& b) { b[vertex(b, 4, 1)] ^= 4; }},
        {"META byte changed", IVM_ERROR_SECTION_CHECKSUM, Fix::kNone, [](Bytes& b) { b[payload(b, IVM_SECTION_META) + 3] = 'X'; }},
        {"padding after the table not zero", IVM_ERROR_PADDING_NOT_ZERO, Fix::kAll, [](Bytes& b) { b[0x1f5] = 1; }},
        {"padding after a payload not zero", IVM_ERROR_PADDING_NOT_ZERO, Fix::kAll, [](Bytes& b) { b[flags(b, 3)] = 0x80; }},
        {"origin mode 2", IVM_ERROR_BAD_FRAME, Fix::kAll, [](Bytes& b) { put32(b, payload(b, IVM_SECTION_ORIG) + 24, 2); }},
        {"frame reserved 1", IVM_ERROR_BAD_FRAME, Fix::kAll, [](Bytes& b) { put32(b, payload(b, IVM_SECTION_ORIG) + 28, 1); }},
        {"translation NaN", IVM_ERROR_BAD_FRAME, Fix::kAll,
         [](Bytes& b) { putDouble(b, payload(b, IVM_SECTION_ORIG) + 8, std::numeric_limits<double>::quiet_NaN()); }},
        {"cluster origin infinite", IVM_ERROR_BAD_FRAME, Fix::kAll,
         [](Bytes& b) { putDouble(b, cluster(b, 1, 16), std::numeric_limits<double>::infinity()); }},
        {"global origin mode with a cluster origin", IVM_ERROR_BAD_FRAME, Fix::kAll,
         [](Bytes& b) { put32(b, payload(b, IVM_SECTION_ORIG) + 24, IVM_ORIGIN_GLOBAL); }},
        {"cluster 1 starts at the wrong triangle", IVM_ERROR_CLUSTER_RANGE, Fix::kAll, [](Bytes& b) { put32(b, cluster(b, 1, 24), 1); }},
        {"cluster 1 starts at the wrong vertex", IVM_ERROR_CLUSTER_RANGE, Fix::kAll, [](Bytes& b) { put32(b, cluster(b, 1, 32), 2); }},
        {"cluster 1 runs past the triangles", IVM_ERROR_CLUSTER_RANGE, Fix::kAll, [](Bytes& b) { put32(b, cluster(b, 1, 28), 2); }},
        {"cluster 1 runs past the vertices", IVM_ERROR_CLUSTER_RANGE, Fix::kAll, [](Bytes& b) { put32(b, cluster(b, 1, 36), 0xFFFFFFFFu); }},
        {"clusters leave a triangle uncovered", IVM_ERROR_CLUSTER_RANGE, Fix::kAll, [](Bytes& b) { put32(b, cluster(b, 1, 28), 0); }},
        {"index into another cluster", IVM_ERROR_INDEX_OUT_OF_RANGE, Fix::kAll, [](Bytes& b) { put32(b, index(b, 2, 0), 0); }},
        {"index past the vertices", IVM_ERROR_INDEX_OUT_OF_RANGE, Fix::kAll, [](Bytes& b) { put32(b, index(b, 2, 2), 6); }},
        {"index 2^32 - 1", IVM_ERROR_INDEX_OUT_OF_RANGE, Fix::kAll, [](Bytes& b) { put32(b, index(b, 0, 1), 0xFFFFFFFFu); }},
        {"position NaN", IVM_ERROR_NON_FINITE, Fix::kAll, [](Bytes& b) { putFloat(b, vertex(b, 4, 1), kNaN); }},
        {"position infinite (values check only)", IVM_ERROR_NON_FINITE, Fix::kAll, [](Bytes& b) { putFloat(b, vertex(b, 0, 2), kInf); }, IVM_CHECK_VALUES},
        {"record infinite", IVM_ERROR_NON_FINITE, Fix::kAll, [](Bytes& b) { putFloat(b, record(b, 2, 5), -kInf); }},
        {"normal NaN", IVM_ERROR_NON_FINITE, Fix::kAll,
         [](Bytes& b) { putFloat(b, payload(b, IVM_SECTION_VNRM) + 16, kNaN); }, IVM_CHECK_ALL, true},
        {"texture coordinate infinite", IVM_ERROR_NON_FINITE, Fix::kAll,
         [](Bytes& b) { putFloat(b, payload(b, IVM_SECTION_VUV0) + 44, kInf); }, IVM_CHECK_ALL, true},
        {"error bound NaN", IVM_ERROR_NON_FINITE, Fix::kAll,
         [](Bytes& b) { putFloat(b, payload(b, IVM_SECTION_TERR) + 8, kNaN); }, IVM_CHECK_ALL, true},
        {"vertex outside its cluster's box", IVM_ERROR_CLUSTER_BOUNDS, Fix::kAll, [](Bytes& b) { putFloat(b, cluster(b, 0, 52), 0.5f); }},
        {"cluster box inverted", IVM_ERROR_CLUSTER_BOUNDS, Fix::kAll, [](Bytes& b) { putFloat(b, cluster(b, 1, 44), 2.0f); }},
        {"cluster box NaN", IVM_ERROR_CLUSTER_BOUNDS, Fix::kAll, [](Bytes& b) { putFloat(b, cluster(b, 1, 60), kNaN); }},
        {"cluster box infinite", IVM_ERROR_CLUSTER_BOUNDS, Fix::kAll, [](Bytes& b) { putFloat(b, cluster(b, 1, 52), kInf); }},
        {"unknown triangle flag", IVM_ERROR_BAD_TRIANGLE_FLAGS, Fix::kAll, [](Bytes& b) { b[flags(b, 0)] = 0x40; }},
        {"DEGENERATE without a reason", IVM_ERROR_BAD_TRIANGLE_FLAGS, Fix::kAll, [](Bytes& b) { b[flags(b, 1)] = IVM_TRI_DEGENERATE; }},
        {"reason without DEGENERATE", IVM_ERROR_BAD_TRIANGLE_FLAGS, Fix::kAll, [](Bytes& b) { b[flags(b, 1)] = IVM_TRI_REPEATED_INDEX; }},
        {"degenerate record not zero", IVM_ERROR_DEGENERATE_RECORD, Fix::kAll, [](Bytes& b) { putFloat(b, record(b, 1, 11), 1.0f); }},
        {"degenerate record holds -0 (one bit)", IVM_ERROR_DEGENERATE_RECORD, Fix::kAll, [](Bytes& b) { putFloat(b, record(b, 1, 0), -0.0f); }},
        // ---- BVHN (rules 15, 27 to 29), on the full example, whose BVHN has a top root referring to
        // both clusters and one bottom tree per cluster, each a root with one leaf slot.
        {"BVHN format 1 with stride 128", IVM_ERROR_SECTION_LAYOUT, Fix::kTableHeader,
         [](Bytes& b) {
             put32(b, entry(b, IVM_SECTION_BVHN, kEntryStride), 128);
             put64(b, entry(b, IVM_SECTION_BVHN, kEntryCount), 2 * get64(b, entry(b, IVM_SECTION_BVHN, kEntryCount)));
         }, IVM_CHECK_ALL, true},
        {"BVHN header width 4", IVM_ERROR_BVH_STRUCTURE, Fix::kAll,
         [](Bytes& b) { put32(b, bvhElement(b, 0) + IVM_BVH_HEADER_WIDTH_OFFSET, 4); }, IVM_CHECK_ALL, true},
        {"BVHN header top_depth wrong", IVM_ERROR_BVH_STRUCTURE, Fix::kAll,
         [](Bytes& b) { put32(b, bvhElement(b, 0) + IVM_BVH_HEADER_TOP_DEPTH_OFFSET, 2); }, IVM_CHECK_ALL, true},
        {"BVHN empty slot with a meta word", IVM_ERROR_BVH_STRUCTURE, Fix::kAll,
         [](Bytes& b) { put32(b, bvhElement(b, 1) + IVM_BVH_NODE_META_OFFSET + 4 * 7, 3); }, IVM_CHECK_ALL, true},
        {"BVHN cluster reference to a cluster that does not exist", IVM_ERROR_BVH_STRUCTURE, Fix::kAll,
         [](Bytes& b) { put32(b, bvhElement(b, 1) + IVM_BVH_NODE_META_OFFSET, IVM_BVH_META_CLUSTER | 9); }, IVM_CHECK_ALL, true},
        {"BVHN inner link to itself (a cycle)", IVM_ERROR_BVH_STRUCTURE, Fix::kAll,
         [](Bytes& b) {
             put32(b, bvhElement(b, 1) + IVM_BVH_NODE_META_OFFSET, 0);
             put32(b, bvhElement(b, 1) + IVM_BVH_NODE_CHILD_OFFSET, 1);
         }, IVM_CHECK_ALL, true},
        {"BVHN leaf starts past its cluster's first triangle", IVM_ERROR_BVH_LEAVES, Fix::kAll,
         [](Bytes& b) { put32(b, firstBottomRoot(b) + IVM_BVH_NODE_CHILD_OFFSET, 1); }, IVM_CHECK_ALL, true},
        {"BVHN leaf box does not hold its triangle", IVM_ERROR_BVH_BOUNDS, Fix::kAll,
         [](Bytes& b) { putFloat(b, firstBottomRoot(b) + IVM_BVH_NODE_HI_X_OFFSET, 0.5f); }, IVM_CHECK_ALL, true},
        {"BVHN box with a NaN", IVM_ERROR_BVH_BOUNDS, Fix::kAll,
         [](Bytes& b) { putFloat(b, bvhElement(b, 1) + IVM_BVH_NODE_LO_Y_OFFSET, kNaN); }, IVM_CHECK_ALL, true},
        {"BVHN cluster box does not hold the moved cluster root", IVM_ERROR_BVH_BOUNDS, Fix::kAll,
         [](Bytes& b) { putFloat(b, bvhElement(b, 1) + IVM_BVH_NODE_HI_X_OFFSET, 0.0f); }, IVM_CHECK_ALL, true},
        // ---- BVHN format 2 (rules 15, 27 to 29), on flatExampleBytes(): node 1 = [inner -> node 2, leaf
        // of triangle 2 in cluster 1], node 2 = [leaf of triangle 0, leaf of the degenerate triangle 1],
        // both of cluster 0, whose origin is (0.5, 0, 0).
        flatCase("BVHN format 2 with stride 128", IVM_ERROR_SECTION_LAYOUT,
                 [](Bytes& b) {
                     put32(b, entry(b, IVM_SECTION_BVHN, kEntryStride), 128);
                     put64(b, entry(b, IVM_SECTION_BVHN, kEntryCount), 2 * get64(b, entry(b, IVM_SECTION_BVHN, kEntryCount)));
                 }, Fix::kTableHeader),
        flatCase("BVHN format 2: top_node_count not count - 1", IVM_ERROR_BVH_STRUCTURE,
                 [](Bytes& b) { put32(b, flatHeader(b, IVM_BVH_HEADER_TOP_NODE_COUNT_OFFSET), 1); }),
        flatCase("BVHN format 2: cluster_refs 1", IVM_ERROR_BVH_STRUCTURE,
                 [](Bytes& b) { put32(b, flatHeader(b, IVM_BVH_HEADER_CLUSTER_REFS_OFFSET), 1); }),
        flatCase("BVHN format 2: bottom_depth 1", IVM_ERROR_BVH_STRUCTURE,
                 [](Bytes& b) { put32(b, flatHeader(b, IVM_BVH_HEADER_BOTTOM_DEPTH_OFFSET), 1); }),
        flatCase("BVHN format 2: max_leaf_triangles not the largest leaf", IVM_ERROR_BVH_STRUCTURE,
                 [](Bytes& b) { put32(b, flatHeader(b, IVM_BVH_HEADER_MAX_LEAF_OFFSET), 2); }),
        flatCase("BVHN format 2: top_depth 1 for a tree of two levels", IVM_ERROR_BVH_STRUCTURE,
                 [](Bytes& b) { put32(b, flatHeader(b, IVM_BVH_HEADER_TOP_DEPTH_OFFSET), 1); }),
        flatCase("BVHN format 2: a reserved header word", IVM_ERROR_BVH_STRUCTURE, [](Bytes& b) { put32(b, flatHeader(b, 56), 1); }),
        flatCase("BVHN format 2: a slot meta of format 1 (a bare leaf count)", IVM_ERROR_BVH_STRUCTURE,
                 [](Bytes& b) { put32(b, flatSlot(b, 1, IVM_BVH_NODE_META_OFFSET, 1), 1); }),
        flatCase("BVHN format 2: a leaf naming no cluster", IVM_ERROR_BVH_STRUCTURE,
                 [](Bytes& b) { put32(b, flatSlot(b, 1, IVM_BVH_NODE_META_OFFSET, 1), flatLeaf(9, 1)); }),
        flatCase("BVHN format 2: a leaf longer than max_leaf_triangles", IVM_ERROR_BVH_STRUCTURE,
                 [](Bytes& b) { put32(b, flatSlot(b, 1, IVM_BVH_NODE_META_OFFSET, 1), flatLeaf(1, 2)); }),
        flatCase("BVHN format 2: an inner link to itself (a cycle)", IVM_ERROR_BVH_STRUCTURE,
                 [](Bytes& b) { put32(b, flatSlot(b, 1, IVM_BVH_NODE_CHILD_OFFSET, 0), 1); }),
        flatCase("BVHN format 2: an inner link past the last node", IVM_ERROR_BVH_STRUCTURE,
                 [](Bytes& b) { put32(b, flatSlot(b, 1, IVM_BVH_NODE_CHILD_OFFSET, 0), 3); }),
        flatCase("BVHN format 2: a leaf outside its cluster", IVM_ERROR_BVH_LEAVES,
                 [](Bytes& b) { put32(b, flatSlot(b, 1, IVM_BVH_NODE_CHILD_OFFSET, 1), 1); }),
        flatCase("BVHN format 2: the walk skips a non-degenerate triangle", IVM_ERROR_BVH_LEAVES,
                 [](Bytes& b) { put32(b, flatSlot(b, 2, IVM_BVH_NODE_CHILD_OFFSET, 0), 1); }),
        flatCase("BVHN format 2: a leaf starts before the previous one ended", IVM_ERROR_BVH_LEAVES,
                 [](Bytes& b) {  // the first leaf grows to triangles 0 and 1, which the next one repeats
                     put32(b, flatSlot(b, 2, IVM_BVH_NODE_META_OFFSET, 0), flatLeaf(0, 2));
                     put32(b, flatHeader(b, IVM_BVH_HEADER_MAX_LEAF_OFFSET), 2);
                 }),
        flatCase("BVHN format 2: a non-degenerate triangle and no nodes", IVM_ERROR_BVH_LEAVES,
                 [](Bytes& b) {
                     std::vector<RawSection> sections = extractSections(b);
                     for (RawSection& s : sections)
                         if (s.type == IVM_SECTION_BVHN) {
                             s.count = 1;
                             s.payload.assign(IVM_BVH_STRIDE, 0);
                             s.payload[0] = IVM_BVH_WIDTH;
                         }
                     b = assembleIvm(sections);
                 }, Fix::kNone),
        flatCase("BVHN format 2: an inner box misses its child's boxes", IVM_ERROR_BVH_BOUNDS,
                 [](Bytes& b) { putFloat(b, flatSlot(b, 1, IVM_BVH_NODE_HI_X_OFFSET, 0), 1.0f); }),
        flatCase("BVHN format 2: a leaf box in the cluster frame (x up to 1, not 0.5 + 1)", IVM_ERROR_BVH_BOUNDS,
                 [](Bytes& b) { putFloat(b, flatSlot(b, 2, IVM_BVH_NODE_HI_X_OFFSET, 0), 1.0f); }),
        flatCase("BVHN format 2: the header box misses the root", IVM_ERROR_BVH_BOUNDS,
                 [](Bytes& b) { putFloat(b, flatHeader(b, IVM_BVH_HEADER_BOUNDS_HI_OFFSET), 0.0f); }),
        flatCase("BVHN format 2: a box with an infinity", IVM_ERROR_BVH_BOUNDS,
                 [](Bytes& b) { putFloat(b, flatSlot(b, 2, IVM_BVH_NODE_HI_Z_OFFSET, 1), kInf); }),
        // ---- edits that stay valid --------------------------------------------------------------
        flatCase("BVHN format 2 as written", IVM_OK, [](Bytes&) {}, Fix::kNone),
        flatCase("BVHN format 2: a leaf box larger than needed, inside its parent's", IVM_OK,
                 [](Bytes& b) { putFloat(b, flatSlot(b, 2, IVM_BVH_NODE_HI_X_OFFSET, 1), 1.5f); }),
        {"BVHN of an unknown format is ignored", IVM_OK, Fix::kAll,
         [](Bytes& b) {
             put32(b, entry(b, IVM_SECTION_BVHN, kEntryFormat), 9);
             put32(b, bvhElement(b, 0), 77);
         }, IVM_CHECK_ALL, true},
        {"newer minor version", IVM_OK, Fix::kHeader, [](Bytes& b) { put16(b, 10, 7); }},
        {"ILL_CONDITIONED alone is informative", IVM_OK, Fix::kAll, [](Bytes& b) { b[flags(b, 2)] = IVM_TRI_ILL_CONDITIONED; }},
        {"optional section flagged required", IVM_OK, Fix::kTableHeader,
         [](Bytes& b) { put32(b, entry(b, IVM_SECTION_VSRC, kEntryFlags), IVM_SECTION_FLAG_REQUIRED); }},
        {"required section not flagged required", IVM_OK, Fix::kTableHeader,
         [](Bytes& b) { put32(b, entry(b, IVM_SECTION_TRIS, kEntryFlags), 0); }},
        {"unknown optional section", IVM_OK, Fix::kTableHeader, [](Bytes& b) { put32(b, entry(b, IVM_SECTION_META, 0), kXtra); }},
        {"global origin mode with zero cluster origins", IVM_OK, Fix::kAll,
         [](Bytes& b) {
             put32(b, payload(b, IVM_SECTION_ORIG) + 24, IVM_ORIGIN_GLOBAL);
             putDouble(b, cluster(b, 0, 0), 0.0);
             putDouble(b, cluster(b, 1, 0), 0.0);
         }},
        {"every optional section", IVM_OK, Fix::kNone, [](Bytes&) {}, IVM_CHECK_ALL, true},
    };
}

ivm_result run(const RuleCase& c, ivm_diagnostic* diag) {
    Bytes b = c.flat ? flatExampleBytes() : c.full ? fullExampleBytes() : exampleBytes();
    c.edit(b);
    switch (c.fix) {
    case Fix::kNone: break;
    case Fix::kHeader: fixHeaderChecksum(b); break;
    case Fix::kTableHeader:
        fixTableChecksum(b);
        fixHeaderChecksum(b);
        break;
    case Fix::kAll: fixAllChecksums(b); break;
    }
    ExactBuffer buf(b);
    ivm_file file;
    ivm_result r = ivm_parse(buf.data(), buf.size(), &file, diag);
    if (r == IVM_OK) r = ivm_validate(&file, c.checks, diag);
    return r;
}

TEST(LoaderRules, EachCaseGivesItsCode) {
    for (const RuleCase& c : cases()) {
        ivm_diagnostic diag;
        const ivm_result r = run(c, &diag);
        EXPECT_EQ(r, c.expected) << c.what << ": got " << ivm_result_name(r) << ", expected " << ivm_result_name(c.expected);
        EXPECT_EQ(diag.result, r) << c.what;
    }
}

TEST(LoaderRules, EveryRuleHasACase) {
    std::set<uint32_t> covered;
    for (const RuleCase& c : cases()) covered.insert(ivm_result_rule(c.expected));
    for (uint32_t rule = 1; rule <= 29; ++rule) EXPECT_TRUE(covered.count(rule)) << "no case for rule " << rule;
}

// The diagnostic points at the offending bytes or element.
TEST(LoaderRules, DiagnosticsLocateTheProblem) {
    ivm_diagnostic d;
    RuleCase index_case{"", IVM_ERROR_INDEX_OUT_OF_RANGE, Fix::kAll, [](Bytes& b) { put32(b, index(b, 2, 0), 0); }};
    ASSERT_EQ(run(index_case, &d), IVM_ERROR_INDEX_OUT_OF_RANGE);
    EXPECT_EQ(d.section_type, IVM_SECTION_TRIS);
    EXPECT_EQ(d.element, 2u);

    RuleCase padding_case{"", IVM_ERROR_PADDING_NOT_ZERO, Fix::kAll, [](Bytes& b) { b[0x1f5] = 1; }};
    ASSERT_EQ(run(padding_case, &d), IVM_ERROR_PADDING_NOT_ZERO);
    EXPECT_EQ(d.byte_offset, 0x1f5u);

    RuleCase size_case{"", IVM_ERROR_SECTION_SIZE, Fix::kTableHeader, [](Bytes& b) { put64(b, entryAt(3, kEntrySize), 37); }};
    ASSERT_EQ(run(size_case, &d), IVM_ERROR_SECTION_SIZE);
    EXPECT_EQ(d.section_type, IVM_SECTION_TRIS);
    EXPECT_EQ(d.element, 3u);
    EXPECT_EQ(d.byte_offset, entryAt(3, kEntrySize));

    RuleCase flags_case{"", IVM_ERROR_BAD_TRIANGLE_FLAGS, Fix::kAll, [](Bytes& b) { b[flags(b, 2)] = 0x80; }};
    ASSERT_EQ(run(flags_case, &d), IVM_ERROR_BAD_TRIANGLE_FLAGS);
    EXPECT_EQ(d.section_type, IVM_SECTION_TFLG);
    EXPECT_EQ(d.element, 2u);

    // Format 2: a gap in the walk names the skipped triangle, an overlap the node of the leaf.
    ASSERT_EQ(run(flatCase("", IVM_ERROR_BVH_LEAVES, [](Bytes& b) { put32(b, flatSlot(b, 2, IVM_BVH_NODE_CHILD_OFFSET, 0), 1); }), &d),
              IVM_ERROR_BVH_LEAVES);
    EXPECT_EQ(d.section_type, IVM_SECTION_TFLG);
    EXPECT_EQ(d.element, 0u);
    ASSERT_EQ(run(flatCase("", IVM_ERROR_BVH_LEAVES,
                           [](Bytes& b) {
                               put32(b, flatSlot(b, 2, IVM_BVH_NODE_META_OFFSET, 0), flatLeaf(0, 2));
                               put32(b, flatHeader(b, IVM_BVH_HEADER_MAX_LEAF_OFFSET), 2);
                           }),
                  &d),
              IVM_ERROR_BVH_LEAVES);
    EXPECT_EQ(d.section_type, IVM_SECTION_BVHN);
    EXPECT_EQ(d.element, 2u);

    RuleCase ok_case{"", IVM_OK, Fix::kNone, [](Bytes&) {}};
    ASSERT_EQ(run(ok_case, &d), IVM_OK);
    EXPECT_EQ(d.result, IVM_OK);
    EXPECT_EQ(d.section_type, 0u);
    EXPECT_EQ(d.byte_offset, IVM_NO_LOCATION);
    EXPECT_EQ(d.element, IVM_NO_LOCATION);
}

}  // namespace
}  // namespace ivm::test
