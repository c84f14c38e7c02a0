#include "memory_policy.h"

#include <algorithm>
#include <climits>
#include <cstddef>
#include <cstdio>
#include <cstdlib>

#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
#include <malloc.h>
#include <unistd.h>
#endif

#include "large_buffer.h"

namespace ivm {
namespace {

#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
bool strictOvercommit() {
    std::FILE* f = std::fopen("/proc/sys/vm/overcommit_memory", "r");
    if (!f) return false;
    const int mode = std::fgetc(f);
    std::fclose(f);
    return mode == '2';
}
#endif

}  // namespace

bool applyMemoryPolicy() {
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
    static bool applied = false;
    if (applied) return true;
    applied = true;
    // One heap for all threads: the blocks are large and few (tens per conversion), and a batch's
    // jobs run on their own threads, which with per-thread arenas would each map their own.
    (void)mallopt(M_ARENA_MAX, 1);
    // Every block from the heap: a mapped block is unmapped on free and its pages zeroed again on
    // the next one.
    (void)mallopt(M_MMAP_MAX, 0);
    // Never shrink the heap (the largest value mallopt accepts; the heap top is given back only when
    // more than that lies free at its end).
    (void)mallopt(M_TRIM_THRESHOLD, INT_MAX);
    // The heap's first part advised for huge pages: grown once here (address space only; no page is
    // touched) and freed into the heap's top, from which the next blocks are cut. 1 GiB, or an
    // eighth of the memory on a smaller machine; what lies beyond is faulted in 4 KiB pages, except
    // large_buffer.h's arrays, which advise themselves. Not under strict overcommit
    // (vm.overcommit_memory 2), where address space counts as committed memory: many conversions
    // run in parallel by a build system would each hold a gigabyte of the machine's commit limit.
    if (strictOvercommit()) return true;
    size_t advised = size_t{1} << 30;
    const long pages = sysconf(_SC_PHYS_PAGES), page_size = sysconf(_SC_PAGESIZE);
    if (pages > 0 && page_size > 0) advised = std::min(advised, size_t(pages) * size_t(page_size) / 8);
    if (void* head = std::malloc(advised)) {
        adviseHugePages(head, advised);
        std::free(head);
    }
    return true;
#else
    return false;
#endif
}

}  // namespace ivm
