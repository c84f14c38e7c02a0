// The process's allocator policy: fresh memory paid for once, not once per array.
//
// Why: glibc serves every block over its mmap threshold (dynamic, at most 32 MiB) with a fresh mmap
// and unmaps it on free, so each large array of each stage, each repetition of a benchmark and each
// file of a batch is zeroed by the kernel again, 4 KiB page by page (about 25 us a page on the VMs
// this runs on). A conversion of the 871k-triangle dragon allocates about 470 MB in blocks of 1 MiB
// or more while at most about 215 MB are live at once.
//
// applyMemoryPolicy() makes glibc's malloc keep what it was given: large blocks come from the heap
// (no mmap), the heap is not given back to the kernel (trim threshold at its maximum), every thread
// shares the one heap (so a block freed by one job of a batch serves the next job on another
// thread), and the first 1 GiB of the heap is advised for transparent huge pages, so its first touch
// costs one fault per 2 MiB. Freed blocks are reused by later allocations; the heap grows to the
// largest footprint the process needed (plus malloc's fragmentation), not with the number of
// conversions (copies of the dragon with -j 2: 8 files and 24 files both 620 MB), and is returned
// to the kernel at exit. Contents and results never depend on it.
// Costs: the heap's peak stays resident until exit; one heap means one lock for the small blocks
// that threads allocate at the same time (glibc's per-thread caches serve most of them; measured on
// 2 cores only, docs/BENCHMARKS.md "Conversion"). Under strict overcommit the huge-page head is
// left out (memory_policy.cpp).
//
// For the tool's own process only: call it first in main(), before any thread starts (ivm,
// bench_convert, bench_convert_stages, bench_embree). Idempotent. Only glibc's documented
// mallopt() knobs are used; elsewhere (another C library, or a build under AddressSanitizer, whose
// allocator replaces malloc's) it does nothing and returns false.
#pragma once

namespace ivm {

bool applyMemoryPolicy();

}  // namespace ivm
