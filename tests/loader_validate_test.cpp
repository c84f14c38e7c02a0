// ivm_validate's interface: each IVM_CHECK_* bit runs its own rules and no others, the checks can be
// combined in any way, and validation neither changes the bytes nor depends on earlier calls.
#include <gtest/gtest.h>

#include <cstring>
#include <functional>
#include <limits>

#include "ivm.h"
#include "support/example_file.h"
#include "support/loader_checks.h"

namespace ivm::test {
namespace {

using Bytes = std::vector<uint8_t>;

struct Broken {
    const char* what;
    uint32_t check;  // the one check that must find it
    ivm_result expected;
    std::function<void(Bytes&)> edit;
    bool fix = true;  // recompute payload checksums after the edit
};

std::vector<Broken> brokenFiles() {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    return {
        {"payload checksum", IVM_CHECK_CHECKSUMS, IVM_ERROR_SECTION_CHECKSUM,
         [](Bytes& b) { b[payloadOf(b, IVM_SECTION_TSRC)] ^= 1; }, false},
        {"padding", IVM_CHECK_PADDING, IVM_ERROR_PADDING_NOT_ZERO, [](Bytes& b) { b[payloadOf(b, IVM_SECTION_TRIS) - 1] = 9; }},
        {"frame", IVM_CHECK_FRAME, IVM_ERROR_BAD_FRAME, [](Bytes& b) { put32(b, payloadOf(b, IVM_SECTION_ORIG) + 24, 5); }},
        {"cluster range", IVM_CHECK_CLUSTERS, IVM_ERROR_CLUSTER_RANGE,
         [](Bytes& b) { put32(b, payloadOf(b, IVM_SECTION_CLUS) + 64 + 24, 0); }},
        {"index", IVM_CHECK_CLUSTERS, IVM_ERROR_INDEX_OUT_OF_RANGE, [](Bytes& b) { put32(b, payloadOf(b, IVM_SECTION_TRIS), 5); }},
        {"bounds", IVM_CHECK_CLUSTERS, IVM_ERROR_CLUSTER_BOUNDS,
         [](Bytes& b) { putFloat(b, payloadOf(b, IVM_SECTION_CLUS) + 40, 0.5f); }},
        {"record value", IVM_CHECK_VALUES, IVM_ERROR_NON_FINITE,
         [nan](Bytes& b) { putFloat(b, payloadOf(b, IVM_SECTION_IVMR) + 4, nan); }},
        {"flags", IVM_CHECK_FLAGS, IVM_ERROR_BAD_TRIANGLE_FLAGS, [](Bytes& b) { b[payloadOf(b, IVM_SECTION_TFLG)] = 0x80; }},
        {"degenerate record", IVM_CHECK_FLAGS, IVM_ERROR_DEGENERATE_RECORD,
         [](Bytes& b) { putFloat(b, payloadOf(b, IVM_SECTION_IVMR) + 48 + 20, 2.0f); }},
    };
}

const uint32_t kChecks[] = {IVM_CHECK_CHECKSUMS, IVM_CHECK_PADDING, IVM_CHECK_FRAME,
                            IVM_CHECK_CLUSTERS,  IVM_CHECK_VALUES,  IVM_CHECK_FLAGS, IVM_CHECK_BVH};

TEST(LoaderValidate, AllIsEveryCheck) {
    uint32_t all = 0;
    for (uint32_t c : kChecks) {
        EXPECT_EQ(all & c, 0u) << "checks overlap";
        all |= c;
    }
    EXPECT_EQ(all, static_cast<uint32_t>(IVM_CHECK_ALL));
}

TEST(LoaderValidate, ValidFilePassesEveryCombination) {
    const Bytes b = fullExampleBytes();
    ExactBuffer buf(b);
    ivm_file f;
    ASSERT_EQ(ivm_parse(buf.data(), buf.size(), &f, nullptr), IVM_OK);
    for (uint32_t checks = 0; checks <= IVM_CHECK_ALL; ++checks) EXPECT_EQ(ivm_validate(&f, checks, nullptr), IVM_OK) << checks;
}

// Each damage is found by its own check, alone or combined with others, and by no other check.
TEST(LoaderValidate, EachCheckFindsOnlyItsOwnProblems) {
    for (const Broken& k : brokenFiles()) {
        Bytes b = exampleBytes();
        k.edit(b);
        if (k.fix) fixAllChecksums(b);
        ExactBuffer buf(b);
        ivm_file f;
        ASSERT_EQ(ivm_parse(buf.data(), buf.size(), &f, nullptr), IVM_OK) << k.what;
        for (uint32_t checks = 0; checks <= IVM_CHECK_ALL; ++checks) {
            ivm_diagnostic diag;
            const ivm_result r = ivm_validate(&f, checks, &diag);
            if (checks & k.check)
                EXPECT_EQ(r, k.expected) << k.what << " with checks " << checks;
            else
                EXPECT_EQ(r, IVM_OK) << k.what << " with checks " << checks << ": " << ivm_result_name(r);
            EXPECT_EQ(diag.result, r);
        }
    }
}

TEST(LoaderValidate, LeavesTheBytesAloneAndIsRepeatable) {
    const Bytes b = fullExampleBytes();
    ExactBuffer buf(b);
    ivm_file f;
    ASSERT_EQ(ivm_parse(buf.data(), buf.size(), &f, nullptr), IVM_OK);
    ivm_file copy;
    std::memcpy(&copy, &f, sizeof f);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(ivm_validate(&f, IVM_CHECK_ALL, nullptr), IVM_OK);
    EXPECT_EQ(std::memcmp(&copy, &f, sizeof f), 0);
    EXPECT_EQ(std::memcmp(buf.data(), b.data(), b.size()), 0);
}

// Two parses of different buffers are independent: no state is kept between calls.
TEST(LoaderValidate, NoStateBetweenFiles) {
    Bytes bad = exampleBytes();
    put32(bad, payloadOf(bad, IVM_SECTION_TRIS), 5);
    fixAllChecksums(bad);
    const Bytes good = exampleBytes();
    ExactBuffer gb(good), bb(bad);
    ivm_file g, k;
    ASSERT_EQ(ivm_parse(gb.data(), gb.size(), &g, nullptr), IVM_OK);
    ASSERT_EQ(ivm_parse(bb.data(), bb.size(), &k, nullptr), IVM_OK);
    EXPECT_EQ(ivm_validate(&k, IVM_CHECK_ALL, nullptr), IVM_ERROR_INDEX_OUT_OF_RANGE);
    EXPECT_EQ(ivm_validate(&g, IVM_CHECK_ALL, nullptr), IVM_OK);
    EXPECT_EQ(ivm_validate(&k, IVM_CHECK_ALL, nullptr), IVM_ERROR_INDEX_OUT_OF_RANGE);
}

}  // namespace
}  // namespace ivm::test
