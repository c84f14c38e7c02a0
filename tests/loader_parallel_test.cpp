// ivm_validate_parallel against ivm_validate: the same result and the same diagnostic for every file,
// valid or damaged, whatever order and threads the tasks run on. The split only engages on a BVHN of
// format 2 with at least 512 nodes (loader/ivm.h, IVM__BVH_MIN_RANGE), so the file here is a
// generated mesh large enough for many ranges, and the damage goes where the ranges' assumed
// states come from: links, slot kinds, empty slots, boxes, leaves and the header's depth and leaf size.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "convert.h"
#include "ivm.h"
#include "stages/stages.h"
#include "support/example_file.h"
#include "support/loader_checks.h"
#include "support/tracer_meshes.h"
#include "writer.h"

namespace ivm::test {
namespace {

using Bytes = std::vector<uint8_t>;

// Runs the tasks on this thread, last one first: any dependence on their order shows.
void runBackwards(void*, uint32_t count, ivm_task task, void* arg) {
    for (uint32_t i = count; i-- > 0;) task(arg, i);
}

void runOnTbb(void*, uint32_t count, ivm_task task, void* arg) {
    tbb::parallel_for(tbb::blocked_range<uint32_t>(0, count, 1), [&](const tbb::blocked_range<uint32_t>& r) {
        for (uint32_t i = r.begin(); i < r.end(); ++i) task(arg, i);
    });
}

// A 43,200-triangle cube with degenerate triangles among them, BVHN of format 2 (the default).
const Bytes& largeFlatFile() {
    static const Bytes bytes = [] {
        const double center[3] = {0.1, -0.2, 0.3};
        std::vector<Triangle> tris = tessellatedCube(60, center, 1.0);
        insertDegenerates(&tris, 97);
        PreparedMesh m = buildMesh(tris, BuildOptions{});
        buildStoredBvh(ConvertSettings{}, &m);
        std::string error;
        Bytes b = serializeIvm(m, &error);
        EXPECT_FALSE(b.empty()) << error;
        return b;
    }();
    return bytes;
}

std::string describe(ivm_result r, const ivm_diagnostic& d) {
    char type[5];
    ivm_section_type_name(d.section_type, type);
    return std::string(ivm_result_name(r)) + " section " + type + " offset " + std::to_string(d.byte_offset) +
           " element " + std::to_string(d.element);
}

// Validates f with ivm_validate and with ivm_validate_parallel through both runners; expects the
// same result and diagnostic from all three. Returns ivm_validate's result.
ivm_result compare(const ivm_file& f, uint32_t checks, const std::string& what) {
    ivm_diagnostic serial, backwards, threads;
    const ivm_result r = ivm_validate(&f, checks, &serial);
    const ivm_result rb = ivm_validate_parallel(&f, checks, &backwards, runBackwards, nullptr);
    const ivm_result rt = ivm_validate_parallel(&f, checks, &threads, runOnTbb, nullptr);
    EXPECT_EQ(describe(rb, backwards), describe(r, serial)) << what << " (tasks backwards)";
    EXPECT_EQ(describe(rt, threads), describe(r, serial)) << what << " (tasks on TBB)";
    return r;
}

TEST(LoaderParallel, TheFileIsSplitAndValid) {
    const Bytes& b = largeFlatFile();
    ASSERT_FALSE(b.empty());
    const ExactBuffer buf(b);
    ivm_file f;
    ASSERT_EQ(ivm_parse(buf.data(), buf.size(), &f, nullptr), IVM_OK);
    ASSERT_EQ(f.bvh_format, IVM_BVH_FORMAT_WIDE8_FLAT);
    // Twice the smallest range, so that the split runs (and here far more: several ranges).
    EXPECT_GE(f.bvh_element_count - 1, 4u * 256u) << "too few nodes to exercise the split";
    EXPECT_EQ(compare(f, IVM_CHECK_ALL, "valid"), IVM_OK);
    EXPECT_EQ(compare(f, IVM_CHECK_BVH, "valid, BVH only"), IVM_OK);
}

// A root with one leaf and no links: the serial scan ends at node 2 and never looks at the rest, so
// it fails only on the node count (element 0). The later ranges, checked from states that assume
// the root's links, fail on their own; their verdicts must be dropped.
TEST(LoaderParallel, AScanThatEndsEarlyIgnoresTheRangesAfterIt) {
    Bytes b = largeFlatFile();
    ASSERT_FALSE(b.empty());
    const size_t at = payloadOf(b, IVM_SECTION_BVHN), root = at + IVM_BVH_STRIDE;
    for (int k = 0; k < 3; ++k) {
        putFloat(b, at + IVM_BVH_HEADER_BOUNDS_LO_OFFSET + 4 * k, -1e30f);
        putFloat(b, at + IVM_BVH_HEADER_BOUNDS_HI_OFFSET + 4 * k, 1e30f);
    }
    for (uint32_t s = 0; s < IVM_BVH_WIDTH; ++s) {
        for (int k = 0; k < 3; ++k) {
            putFloat(b, root + IVM_BVH_NODE_LO_X_OFFSET + 32 * k + 4 * s, s ? 0.0f : -1e30f);
            putFloat(b, root + IVM_BVH_NODE_HI_X_OFFSET + 32 * k + 4 * s, s ? 0.0f : 1e30f);
        }
        // Slot 0: a leaf of triangle 0 alone (cluster 0's first); the others empty.
        put32(b, root + IVM_BVH_NODE_CHILD_OFFSET + 4 * s, s ? IVM_BVH_EMPTY : 0u);
        put32(b, root + IVM_BVH_NODE_META_OFFSET + 4 * s, s ? 0u : IVM_BVH_META_LEAF);
    }
    fixAllChecksums(b);
    const ExactBuffer buf(b);
    ivm_file f;
    ivm_diagnostic d;
    ASSERT_EQ(ivm_parse(buf.data(), buf.size(), &f, nullptr), IVM_OK);
    ASSERT_EQ(ivm_validate(&f, IVM_CHECK_BVH, &d), IVM_ERROR_BVH_STRUCTURE);
    EXPECT_EQ(d.element, 0u) << "the root itself should pass; the scan then ends at node 2";
    EXPECT_EQ(compare(f, IVM_CHECK_BVH, "root without links"), IVM_ERROR_BVH_STRUCTURE);
}

// The finite-value scan goes in blocks of 64 values without an exit (loader/ivm.h ivm__all_finite);
// the diagnostic must still name the first non-finite value, also when a later block, or a later
// value of the same block, holds another. Here on this file because it has arrays of many blocks.
TEST(LoaderParallel, TheFirstNonFiniteValueIsNamed) {
    const Bytes& original = largeFlatFile();
    ASSERT_FALSE(original.empty());
    const size_t vpos = payloadOf(original, IVM_SECTION_VPOS), ivmr = payloadOf(original, IVM_SECTION_IVMR);
    const uint32_t record_floats = get32(original, entryAt(static_cast<uint32_t>(findEntry(original, IVM_SECTION_IVMR)), 32)) / 4;
    struct Case {
        size_t at;           // payload offset
        uint64_t first[2];   // float indices damaged (the first one is the one to name)
        uint64_t per_element;
        uint32_t section;
    };
    const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
    // Positions: both in block 6 (floats 384..447, vertices 128 and 130), in blocks 6 and 7 (vertices
    // 149 and 150), far apart; records (12 floats): in blocks 0 and 1 (triangles 4 and 6), far apart.
    ASSERT_EQ(record_floats, 12u);
    for (const Case& c : {Case{vpos, {384, 390}, 3, IVM_SECTION_VPOS}, Case{vpos, {447, 450}, 3, IVM_SECTION_VPOS},
                          Case{vpos, {1000 * 3 + 2, 5000}, 3, IVM_SECTION_VPOS},
                          Case{ivmr, {59, 76}, record_floats, IVM_SECTION_IVMR},
                          Case{ivmr, {1000ull * record_floats + 5, 3000ull * record_floats}, record_floats, IVM_SECTION_IVMR}}) {
        Bytes b = original;
        putFloat(b, c.at + 4 * c.first[1], nan);
        putFloat(b, c.at + 4 * c.first[0], inf);
        const ExactBuffer buf(b);
        ivm_file f;
        ivm_diagnostic d;
        ASSERT_EQ(ivm_parse(buf.data(), buf.size(), &f, nullptr), IVM_OK);
        ASSERT_EQ(ivm_validate(&f, IVM_CHECK_VALUES, &d), IVM_ERROR_NON_FINITE);
        EXPECT_EQ(d.section_type, c.section);
        EXPECT_EQ(d.element, c.first[0] / c.per_element) << "float " << c.first[0];
    }
}

// Random damage to the BVHN's nodes and header, validated without the payload checksums (which
// would stop at the damage first; the table does not change, so the file still parses).
// Both verdicts must agree on every mutant; most mutants must be rejected (so that the comparison is
// not only of IVM_OK), and some must fail late in element order, past the first range.
TEST(LoaderParallel, DamagedTreesGetTheSameDiagnostic) {
    constexpr uint32_t kAllButChecksums = IVM_CHECK_ALL & ~IVM_CHECK_CHECKSUMS;
    const Bytes& original = largeFlatFile();
    ASSERT_FALSE(original.empty());
    const size_t at = payloadOf(original, IVM_SECTION_BVHN);
    const uint32_t nodes = get32(original, at + IVM_BVH_HEADER_TOP_NODE_COUNT_OFFSET);
    ASSERT_GE(nodes, 1024u);
    std::mt19937_64 rng(2026);
    int rejected = 0, late = 0;
    const int rounds = 200;
    for (int round = 0; round < rounds; ++round) {
        Bytes b = original;
        const int changes = 1 + static_cast<int>(rng() % 3);
        for (int c = 0; c < changes; ++c) {
            const uint32_t node = 1 + static_cast<uint32_t>(rng() % nodes);
            const uint32_t slot = static_cast<uint32_t>(rng() % IVM_BVH_WIDTH);
            const size_t n = at + size_t{node} * IVM_BVH_STRIDE;
            const size_t child = n + IVM_BVH_NODE_CHILD_OFFSET + 4 * slot, meta = n + IVM_BVH_NODE_META_OFFSET + 4 * slot;
            switch (rng() % 9) {
            case 0: put32(b, child, get32(b, child) + 1); break;                    // a link one off
            case 1: put32(b, child, IVM_BVH_EMPTY); break;                          // a slot emptied
            case 2: put32(b, meta, IVM_BVH_META_INNER); break;                      // a leaf made a link
            case 3: put32(b, meta, get32(b, meta) ^ (1u << (rng() % 32))); break;  // a kind, count or cluster
            case 4: putFloat(b, n + 4 * slot + 4 * 8 * (rng() % 6), 0.0f); break;   // a box side moved
            case 5: putFloat(b, n + 4 * slot, std::numeric_limits<float>::quiet_NaN()); break;
            case 6: put32(b, child, static_cast<uint32_t>(rng())); break;
            case 7: put32(b, at + IVM_BVH_HEADER_TOP_DEPTH_OFFSET, get32(b, at + IVM_BVH_HEADER_TOP_DEPTH_OFFSET) + (rng() % 2 ? 1u : -1u)); break;
            default: put32(b, at + IVM_BVH_HEADER_MAX_LEAF_OFFSET, 1 + static_cast<uint32_t>(rng() % 16)); break;
            }
        }
        const ExactBuffer buf(b);
        ivm_file f;
        ivm_diagnostic d;
        if (ivm_parse(buf.data(), buf.size(), &f, nullptr) != IVM_OK) continue;
        const ivm_result r = compare(f, kAllButChecksums, "round " + std::to_string(round));
        compare(f, IVM_CHECK_BVH, "round " + std::to_string(round) + ", BVH only");
        if (r != IVM_OK) ++rejected;
        if (ivm_validate(&f, IVM_CHECK_BVH, &d) != IVM_OK && d.section_type == IVM_SECTION_BVHN &&
            d.element != IVM_NO_LOCATION && d.element > 256)
            ++late;
    }
    // Measured: 191 of 200 rejected, 88 of them failing on the BVHN past node 256 (the first range).
    // The bounds leave wide margins; they guard against a mutation loop that stopped damaging the tree.
    EXPECT_GT(rejected, rounds / 2);
    EXPECT_GT(late, rounds / 4);
}

}  // namespace
}  // namespace ivm::test
