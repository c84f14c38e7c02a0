// Large arrays without the cost of mapping them 4 KiB at a time.
//
// Why: a conversion fills several arrays of tens of megabytes (the records, the output file), and on
// the machines this runs on (VMs in particular) the first touch of every 4 KiB page is a page fault
// that costs microseconds: for the 83 MB file of an 871k-triangle mesh that was a fifth of the time
// after reading. Asking the kernel for transparent huge pages on such a buffer (madvise
// MADV_HUGEPAGE; honoured when /sys/kernel/mm/transparent_hugepage/enabled is "madvise" or
// "always") makes it one fault per 2 MiB. It is advice only: where the kernel declines, nothing
// changes but the speed. Contents and results never depend on it.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include <sys/mman.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace ivm {

// Below this the page faults do not matter.
constexpr size_t kLargeBufferBytes = size_t{4} << 20;

// Advises huge pages for the whole 2 MiB-aligned pages inside [data, data + bytes).
inline void adviseHugePages(void* data, size_t bytes) {
#ifdef MADV_HUGEPAGE
    constexpr uintptr_t kHuge = uintptr_t{2} << 20;
    const uintptr_t begin = (reinterpret_cast<uintptr_t>(data) + kHuge - 1) & ~(kHuge - 1);
    const uintptr_t end = (reinterpret_cast<uintptr_t>(data) + bytes) & ~(kHuge - 1);
    if (end > begin) (void)::madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#else
    (void)data;
    (void)bytes;
#endif
}

// Writes one zero byte into every 4 KiB page of [data, data + bytes), pages shared out between the
// threads in runs of 2 MiB (one huge page each, so no two threads fault on the same one). For fresh
// storage that is filled afterwards: the bytes written here are overwritten by that fill.
inline void touchPagesInParallel(void* data, size_t bytes) {
    constexpr size_t kPage = size_t{4} << 10, kRun = size_t{2} << 20;
    unsigned char* const base = static_cast<unsigned char*>(data);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, (bytes + kRun - 1) / kRun, 1),
                      [&](const tbb::blocked_range<size_t>& r) {
                          for (size_t run = r.begin(); run < r.end(); ++run) {
                              const size_t end = std::min(bytes, (run + 1) * kRun);
                              for (size_t at = run * kRun; at < end; at += kPage)
                                  static_cast<volatile unsigned char*>(base)[at] = 0;
                          }
                      });
}

// Advice and the parallel first touch for fresh storage of `bytes` (a large allocation only).
inline void prepareFreshStorage(void* data, size_t bytes) {
    adviseHugePages(data, bytes);
    touchPagesInParallel(data, bytes);
}

// v->assign(n, value), with a fresh allocation advised for huge pages and first touched by all
// threads (header comment) when the array is large (a reused allocation is already mapped: nothing
// to gain).
template <typename T>
void assignLarge(std::vector<T>* v, size_t n, const T& value) {
    if (n * sizeof(T) >= kLargeBufferBytes && v->capacity() < n) {
        std::vector<T>().swap(*v);
        v->reserve(n);
        prepareFreshStorage(v->data(), n * sizeof(T));
    }
    v->assign(n, value);
}

// When n elements are large and more than v holds room for: v's elements moved into a fresh
// allocation of capacity n, advised for huge pages and first touched by all threads. resizeLarge and
// reserveLarge below, before their resize / reserve.
template <typename T>
void growIntoFreshStorage(std::vector<T>* v, size_t n) {
    if (n * sizeof(T) >= kLargeBufferBytes && v->capacity() < n) {
        std::vector<T> fresh;
        fresh.reserve(n);
        prepareFreshStorage(fresh.data(), n * sizeof(T));
        fresh.insert(fresh.end(), v->begin(), v->end());
        v->swap(fresh);
    }
}

// The same for v->resize(n) (new elements value-initialised).
template <typename T>
void resizeLarge(std::vector<T>* v, size_t n) {
    growIntoFreshStorage(v, n);
    v->resize(n);
}

// The same for v->reserve(n), for an array that is then filled by push_back/insert (a reader's
// output): without it every 4 KiB page of the reserve is faulted in, one at a time, by the fill.
// Unlike reserve(), this commits the memory (the first touch), so n must already be bounded by the
// input's bytes (a count checked against them), never a header's word alone.
template <typename T>
void reserveLarge(std::vector<T>* v, size_t n) {
    growIntoFreshStorage(v, n);
    v->reserve(n);
}

// v's elements copied into a fresh allocation of exactly their size and the old one freed, when they
// are large: for an array made while larger temporaries were live, which then sits above them in the
// heap and keeps the hole they leave from joining the heap's free top. Contents unchanged.
template <typename T>
void moveIntoFreshStorage(std::vector<T>* v) {
    if (v->size() * sizeof(T) < kLargeBufferBytes) return;
    std::vector<T> fresh(v->begin(), v->end());
    v->swap(fresh);
}

// Scratch bytes that are never zero-filled: new[] of unsigned char leaves them uninitialised, and a
// large one is advised for huge pages before its first touch. For data that is written before it is
// read (a stage's temporary copy of an array); reserve() keeps the old allocation when it is large
// enough, and its contents are then whatever was last written.
// `touch_in_parallel` false: advice only, no parallel first touch, for a caller that must not let its
// thread run other TBB tasks meanwhile (the parallel loop's wait would).
class UninitBuffer {
public:
    void reserve(size_t bytes, bool touch_in_parallel = true) {
        if (bytes <= capacity_) return;
        data_.reset();
        data_.reset(new unsigned char[bytes]);
        capacity_ = bytes;
        if (bytes >= kLargeBufferBytes) {
            if (touch_in_parallel)
                prepareFreshStorage(data_.get(), bytes);
            else
                adviseHugePages(data_.get(), bytes);
        }
    }
    unsigned char* data() { return data_.get(); }

private:
    std::unique_ptr<unsigned char[]> data_;
    size_t capacity_ = 0;
};

}  // namespace ivm
