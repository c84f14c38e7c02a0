// Exclusive prefix sums over an index range, in parallel: where a stage numbers things one after
// another (the joined tree's nodes, each cluster's first triangle in a new order), a loop over tens
// of thousands of entries on one thread is time the second thread cannot share.
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace ivm {

// Calls write(i, sum of value(0) .. value(i - 1)) for every i in [0, n), after prepare(sum of all n
// values), and returns that total. Sum is a value type with += (default-constructed: zero) whose
// sums do not depend on their grouping (integers), so the result is the serial loop's for any
// thread count: the range goes in blocks of `block` entries, their sums in parallel, the blocks'
// prefix on this thread, then each block's run in parallel. value(i) is asked twice (keep it
// cheap and pure); write(i, ...) once, for any order of i across blocks and in order within one.
template <typename Sum, typename Value, typename Prepare, typename Write>
Sum exclusiveScan(size_t n, const Value& value, const Prepare& prepare, const Write& write, size_t block = 4096) {
    const size_t blocks = (n + block - 1) / block;
    std::vector<Sum> start(blocks);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, blocks), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t b = r.begin(); b != r.end(); ++b) {
            Sum s{};
            for (size_t i = b * block, end = std::min(n, i + block); i < end; ++i) s += value(i);
            start[b] = s;
        }
    });
    Sum total{};
    for (Sum& s : start) {
        const Sum here = s;
        s = total;
        total += here;
    }
    prepare(total);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, blocks), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t b = r.begin(); b != r.end(); ++b) {
            Sum s = start[b];
            for (size_t i = b * block, end = std::min(n, i + block); i < end; ++i) {
                write(i, s);
                s += value(i);
            }
        }
    });
    return total;
}

}  // namespace ivm
