// tool/memory_policy.h: with the policy a freed large block is reused (its pages stay mapped, so
// using it again costs no page faults), nothing is mapped per block, and repeated conversions of the
// same mesh (a benchmark's repetitions, a batch's files) do not grow the heap.
//
// Each CTest case runs in its own process (gtest_discover_tests), so applying the policy here changes
// only this test's process; it is what `ivm` does first in main().
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <vector>

#include <malloc.h>
#include <sys/resource.h>

#include "convert.h"
#include "memory_policy.h"
#include "writer.h"

namespace {

long minorFaults() {
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    return usage.ru_minflt;
}

// Keeps the compiler from dropping a buffer that is written but never read.
void escape(void* p) { asm volatile("" : : "r"(p) : "memory"); }

// The heap's bytes below its free top: how far the blocks reach (the policy's first 1 GiB of
// address space lies mostly in that top, unused).
size_t heapInUse() {
    const struct mallinfo2 info = mallinfo2();
    return info.arena - info.keepcost;
}

// A 64 MiB block, every byte written, then freed.
void fillAndFree() {
    std::vector<unsigned char> block(size_t{64} << 20);
    std::memset(block.data(), 1, block.size());
    escape(block.data());
}

TEST(MemoryPolicy, AFreedLargeBlockIsReusedWithoutNewPageFaults) {
    if (!ivm::applyMemoryPolicy()) GTEST_SKIP() << "no glibc malloc to set (another C library or a sanitizer build)";
    fillAndFree();
    const long before = minorFaults();
    fillAndFree();
    const long faults = minorFaults() - before;
    // Without the policy glibc maps the block afresh: 16,385 faults measured (4 KiB pages; with
    // transparent huge pages "always" it would be 32 huge pages plus up to 1,022 pages at the
    // unaligned ends). With it the block's pages are still mapped: 0 faults in each of 6 runs; 16
    // allows for a stray first touch of a code or stack page and stays below both.
    EXPECT_LT(faults, 16);
    EXPECT_EQ(mallinfo2().hblkhd, 0u) << "no block may be served by mmap";
}

// A 256 x 256 grid of unit squares, two triangles each (131,072 triangles): large enough that the
// stages' arrays are megabytes, as in a real conversion.
ivm::SourceMesh grid() {
    constexpr uint32_t n = 256;
    ivm::SourceMesh mesh;
    for (uint32_t i = 0; i <= n; ++i)
        for (uint32_t j = 0; j <= n; ++j) mesh.positions.insert(mesh.positions.end(), {double(i), double(j), 0.1 * ((i * 7 + j * 3) % 5)});
    const auto at = [&](uint32_t i, uint32_t j) { return i * (n + 1) + j; };
    for (uint32_t i = 0; i < n; ++i)
        for (uint32_t j = 0; j < n; ++j) {
            mesh.indices.insert(mesh.indices.end(), {at(i, j), at(i + 1, j), at(i + 1, j + 1)});
            mesh.indices.insert(mesh.indices.end(), {at(i, j), at(i + 1, j + 1), at(i, j + 1)});
        }
    return mesh;
}

std::vector<uint8_t> convertOnce(const ivm::SourceMesh& mesh) {
    ivm::PreparedMesh prepared;
    ivm::ConvertStats stats;
    std::string error;
    EXPECT_TRUE(ivm::prepareMesh(mesh, {}, &prepared, &stats, &error)) << error;
    return ivm::serializeIvm(prepared, &error);
}

TEST(MemoryPolicy, RepeatedConversionsDoNotGrowTheHeap) {
    if (!ivm::applyMemoryPolicy()) GTEST_SKIP() << "no glibc malloc to set (another C library or a sanitizer build)";
    const ivm::SourceMesh mesh = grid();
    const std::vector<uint8_t> first = convertOnce(mesh);
    ASSERT_FALSE(first.empty());
    const size_t heap_after_first = heapInUse();
    const long faults_after_first = minorFaults();
    for (int repetition = 1; repetition < 4; ++repetition) EXPECT_EQ(convertOnce(mesh), first);
    const size_t heap_after_four = heapInUse();
    EXPECT_EQ(mallinfo2().hblkhd, 0u) << "no block may be served by mmap";
    // The heap is never trimmed, so it holds the first conversion's peak; the later ones reuse it.
    // Measured (6 runs): the same bytes in use after one and after four (about 42 MB); 10 % is the
    // margin for malloc placing a block differently.
    EXPECT_LE(heap_after_four, heap_after_first + heap_after_first / 10);
    // And they reuse its pages. Measured, the three later conversions: 0-2 faults with the policy
    // (6 runs), 6,983 without it (glibc maps and unmaps their large arrays afresh); 1,000 lies
    // between with a wide margin on both sides.
    EXPECT_LT(minorFaults() - faults_after_first, 1000);
}

}  // namespace
