#include "validate_parallel.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace ivm {
namespace {

// ivm_validate_parallel's tasks on TBB's threads (loader/ivm.h: each index once, any order).
void runOnTbb(void*, uint32_t count, ivm_task task, void* arg) {
    tbb::parallel_for(tbb::blocked_range<uint32_t>(0, count, 1), [&](const tbb::blocked_range<uint32_t>& r) {
        for (uint32_t i = r.begin(); i < r.end(); ++i) task(arg, i);
    });
}

}  // namespace

// The groups: on the dragon the checks took 0.051 s on one thread (checksums 0.011, clusters 0.005,
// values and flags 0.007, BVH 0.029), and the BVH check alone was the longest part of the writer
// that no other thread could share. Each check is safe alone: the loader bounds every access by the
// parsed section sizes, never by an earlier check's verdict (its BVH check says so where it reads
// cluster ranges). The groups keep ivm_validate's order, and the first group that fails in that
// order gives the diagnostic, which is what one sequential call stopping at its first failure
// reports. Checks the loader may add later run in a last group.
ivm_result validateInParallel(const ivm_file& file, uint32_t wanted, ivm_diagnostic* diag) {
    constexpr uint32_t kGroups[] = {IVM_CHECK_CHECKSUMS | IVM_CHECK_PADDING | IVM_CHECK_FRAME, IVM_CHECK_CLUSTERS,
                                    IVM_CHECK_VALUES | IVM_CHECK_FLAGS, IVM_CHECK_BVH};
    constexpr size_t kCount = sizeof kGroups / sizeof kGroups[0];
    uint32_t checks[kCount + 1];
    uint32_t covered = 0;
    for (size_t g = 0; g < kCount; ++g) {
        checks[g] = kGroups[g] & wanted;
        covered |= kGroups[g];
    }
    checks[kCount] = wanted & ~covered;
    ivm_result results[kCount + 1];
    ivm_diagnostic diags[kCount + 1];
    tbb::parallel_for(tbb::blocked_range<size_t>(0, kCount + 1, 1), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t g = r.begin(); g < r.end(); ++g)
            results[g] = checks[g] ? ivm_validate_parallel(&file, checks[g], &diags[g], runOnTbb, nullptr) : IVM_OK;
    });
    for (size_t g = 0; g <= kCount; ++g)
        if (results[g] != IVM_OK) {
            if (diag) *diag = diags[g];
            return results[g];
        }
    return IVM_OK;
}

}  // namespace ivm
