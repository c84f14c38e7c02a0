// Cluster stage: group triangles into spatially compact clusters of at most `max_triangles`.
//
// Why clusters: each cluster gets an origin of its own close to its triangles (reorigin.cpp), so
// that the stored float32 local coordinates are small relative to the triangles and the inverse
// matrices stay well conditioned however far the mesh is from the world origin. They are also the
// unit of the two-level BVH (wide_bvh.cpp): a ray pays for entering a cluster (the move into its
// frame) on top of the node visits, so clusters should be what a good BVH over the triangles would
// group anyway.
//
// How, in three steps:
//  1. Cells: triangles sorted by the 63-bit Morton code of their centroid (ties by source index), the
//     ranges split recursively at the highest Morton bit in which their first and last codes differ
//     (octree cell boundaries; a range of one code is cut in the middle) down to at most 8 triangles.
//  2. One binned-SAH build (bvh.h) over the cells' boxes, each cell weighing its triangle count,
//     stopped at the topmost nodes that weigh at most max_triangles: those nodes are the clusters, in
//     the tree's depth-first order. So the top level that build_bvh.cpp builds over the clusters has
//     the SAH tree's top as its natural answer, and no cluster straddles two regions that only the
//     space-filling curve put next to each other. Long thin CAD triangles made clusters cut from the
//     Morton order overlap: 2CylinderEngine's incoherent rays entered 5.5 clusters and tested 20.7
//     triangles a ray, 2.7 and 12.8 with these (docs/BENCHMARKS.md). Cells rather than triangles:
//     a few times fewer primitives for the SAH to bin and partition at every level, at the price of
//     a little quality (2.5 clusters and 12.0 tests with one triangle a primitive).
//  3. Within a cluster the triangles are in median-split order: the range is halved at the median
//     centroid along the longest axis of its centroid box, and each half again. The re-origin stage
//     cuts a cluster that no single origin serves into halves of its range, so its cuts are these
//     median splits: compact halves, each a good subtree for the bottom-level BVH (without it the
//     dragon ends with 8 % more clusters and 30 % more triangles over the 1e-5 error bound). Each
//     half keeps the order its triangles had (a stable partition), so the order is defined by the
//     keys alone and not by how a standard library's std::nth_element arranges its halves: the same
//     bytes from any C++ library.
//
// Deterministic: the sort and the median order break ties by source index, the SAH build uses no
// addresses or thread counts (bvh.h), and every parallel loop writes its own slots.
//
// Vertices: each cluster stores its own copy of the vertices its triangles use (VPOS is local to the
// cluster's origin), sorted by source vertex index; a vertex used by two clusters is stored twice.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <new>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/task_arena.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "bvh.h"
#include "large_buffer.h"
#include "stages/stages.h"

namespace ivm {
namespace {

struct Key {
    uint64_t code;
    uint32_t triangle;
    bool operator<(const Key& o) const { return code != o.code ? code < o.code : triangle < o.triangle; }
};

// Spreads the low 21 bits of v so that two zero bits follow each.
uint64_t spread3(uint64_t v) {
    v &= 0x1fffff;
    v = (v | v << 32) & 0x1f00000000ffffull;
    v = (v | v << 16) & 0x1f0000ff0000ffull;
    v = (v | v << 8) & 0x100f00f00f00f00full;
    v = (v | v << 4) & 0x10c30c30c30c30c3ull;
    v = (v | v << 2) & 0x1249249249249249ull;
    return v;
}

struct Range {
    uint32_t begin, end;
};

// Sorts first[0, size), keys whose codes agree above bit `shift`: a part of more than 32 keys is split
// by the next 8 bits of the code (a count and a scatter through scratch) and each part sorted the same
// way, down to the last bit; only the small parts are comparison-sorted. A comparison sort of a
// larger part was most of sortKeys, one unpredictable branch per comparison (the dragon's buckets
// split once held about a hundred keys a part). Keys are unique, so any correct sort of the parts
// gives the one order.
void refineBucket(Key* first, uint32_t size, int shift, std::vector<Key>* scratch) {
    static constexpr int kDigitBits = 8;
    static constexpr uint32_t kSmall = 32;
    if (size <= kSmall || shift == 0) {
        if (size > 1) std::sort(first, first + size);
        return;
    }
    const int bits = std::min(kDigitBits, shift), low = shift - bits;
    const uint64_t mask = (uint64_t{1} << bits) - 1;
    const auto digit = [&](const Key& k) { return static_cast<size_t>(k.code >> low & mask); };
    uint32_t part_first[(1 << kDigitBits) + 1] = {};
    for (uint32_t i = 0; i < size; ++i) ++part_first[digit(first[i]) + 1];
    for (size_t d = 0; d <= mask; ++d) part_first[d + 1] += part_first[d];
    scratch->resize(std::max<size_t>(scratch->size(), size));
    Key* const out = scratch->data();
    uint32_t next[1 << kDigitBits];
    std::copy(part_first, part_first + mask + 1, next);
    for (uint32_t i = 0; i < size; ++i) out[next[digit(first[i])]++] = first[i];
    std::copy(out, out + size, first);
    for (size_t d = 0; d <= mask; ++d)
        if (part_first[d + 1] - part_first[d] > 1)
            refineBucket(first + part_first[d], part_first[d + 1] - part_first[d], low, scratch);
}

// Sorts keys[0, n) into `sorted` (n slots): a count of each chunk's keys by the top bits of
// their code, a scatter into buckets (each chunk's keys after the earlier chunks' in every bucket),
// then every bucket sorted on its own, all three by all threads. Keys are unique (the triangle breaks
// ties), so the result is the one sorted order, whatever the thread count. tbb::parallel_sort, used
// before, partitioned the whole array on one thread first (its top levels) and compared 16-byte keys
// at every level.
void sortKeys(const Key* keys, size_t n, Key* sorted) {
    // 4096 buckets: few enough write streams for the scatter, and per-chunk counts that fit a cache.
    static constexpr int kBucketBits = 12, kShift = 63 - kBucketBits;  // codes have 63 bits
    constexpr size_t kBuckets = size_t{1} << kBucketBits, kChunk = size_t{1} << 16;
    if (n < kChunk) {
        std::copy(keys, keys + n, sorted);
        std::sort(sorted, sorted + n);
        return;
    }
    const size_t chunks = (n + kChunk - 1) / kChunk;
    std::vector<uint32_t> at(chunks * kBuckets, 0);  // per chunk and bucket: count, then where to write
    const auto bucket = [](const Key& k) { return static_cast<size_t>(k.code >> kShift); };
    tbb::parallel_for(tbb::blocked_range<size_t>(0, chunks, 1), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t c = r.begin(); c < r.end(); ++c) {
            uint32_t* count = &at[c * kBuckets];
            for (size_t i = c * kChunk; i < std::min(n, (c + 1) * kChunk); ++i) ++count[bucket(keys[i])];
        }
    });
    std::vector<uint32_t> bucket_first(kBuckets + 1, 0);
    uint32_t cursor = 0;
    for (size_t b = 0; b < kBuckets; ++b) {
        bucket_first[b] = cursor;
        for (size_t c = 0; c < chunks; ++c) {
            const uint32_t count = at[c * kBuckets + b];
            at[c * kBuckets + b] = cursor;
            cursor += count;
        }
    }
    bucket_first[kBuckets] = cursor;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, chunks, 1), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t c = r.begin(); c < r.end(); ++c) {
            uint32_t* next = &at[c * kBuckets];
            for (size_t i = c * kChunk; i < std::min(n, (c + 1) * kChunk); ++i)
                new (&sorted[next[bucket(keys[i])]++]) Key(keys[i]);
        }
    });
    // Every bucket is then sorted by refineBuckets (below): digit by digit while it is large, a
    // comparison sort only for the small parts.
    tbb::parallel_for(tbb::blocked_range<size_t>(0, kBuckets, 256), [&](const tbb::blocked_range<size_t>& r) {
        std::vector<Key> scratch;
        for (size_t b = r.begin(); b < r.end(); ++b)
            refineBucket(sorted + bucket_first[b], bucket_first[b + 1] - bucket_first[b], kShift, &scratch);
    });
}

// Splits `root` of sorted keys into leaves of at most max elements, passing each to emit(range,
// false) in order. A range of more than max but at most `part` elements is not split here but passed
// whole as emit(range, true), in its place in that order: splitting it later gives the leaves this
// call would have given there, so the parts can be split by other threads (cellsOf).
template <typename Emit>
void splitRanges(const Key* keys, Range root, uint32_t max, uint32_t part, Emit&& emit) {
    // Explicit stack (depth is at most 63 bit levels plus log2(n) middle cuts, but keep it off the
    // call stack anyway); ranges are pushed right first so leaves come out in order.
    std::vector<Range> stack{root};
    while (!stack.empty()) {
        const Range r = stack.back();
        stack.pop_back();
        if (r.end - r.begin <= max) {
            emit(r, false);
            continue;
        }
        if (r.end - r.begin <= part) {
            emit(r, true);
            continue;
        }
        const uint64_t first = keys[r.begin].code, last = keys[r.end - 1].code;
        uint32_t mid;
        if (first == last) {
            // One cell: cut so that the left part is a whole number of full clusters.
            const uint32_t n = r.end - r.begin;
            const uint32_t full = (n / max + 1) / 2;
            mid = r.begin + std::max<uint32_t>(1, full) * max;
            if (mid >= r.end) mid = r.begin + n / 2;
        } else {
            const int bit = 63 - __builtin_clzll(first ^ last);
            const uint64_t mask = uint64_t{1} << bit;
            // First key in the range whose code has that bit set (codes share all higher bits).
            mid = static_cast<uint32_t>(
                std::partition_point(keys + r.begin, keys + r.end,
                                     [&](const Key& k) { return (k.code & mask) == 0; }) -
                keys);
        }
        stack.push_back({mid, r.end});
        stack.push_back({r.begin, mid});
    }
}

// The leaves of splitRanges over all n keys, in order: the top of the recursion on this thread down
// to parts of at most n / 64 keys, the parts split by all threads, then joined in order (the one-thread
// split was the longest serial step of this stage after the zero fills).
std::vector<Range> cellsOf(const Key* keys, uint32_t n, uint32_t max) {
    if (n == 0) return {};
    const uint32_t part = std::max<uint32_t>(4096, n / 64);
    std::vector<Range> items;
    std::vector<uint8_t> is_part;
    splitRanges(keys, Range{0, n}, max, part, [&](Range r, bool whole) {
        items.push_back(r);
        is_part.push_back(whole);
    });
    std::vector<std::vector<Range>> split_parts(items.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, items.size(), 1), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i)
            if (is_part[i])
                splitRanges(keys, items[i], max, 0, [&](Range leaf, bool) { split_parts[i].push_back(leaf); });
    });
    size_t total = 0;
    for (size_t i = 0; i < items.size(); ++i) total += is_part[i] ? split_parts[i].size() : 1;
    std::vector<Range> cells;
    cells.reserve(total);
    for (size_t i = 0; i < items.size(); ++i) {
        if (is_part[i])
            cells.insert(cells.end(), split_parts[i].begin(), split_parts[i].end());
        else
            cells.push_back(items[i]);
    }
    return cells;
}

// Largest magnitude a triangle box coordinate is clamped to (a float32 that SAH arithmetic in
// double cannot overflow): only the grouping sees these boxes, never the file.
constexpr double kBoxLimit = 1e30;

// Most triangles in one cell, the unit the SAH build groups (step 2 of orderTriangles).
constexpr uint32_t kCellTriangles = 8;

// A float's bits as an unsigned integer of the same order (negative zero as zero): a positive
// float's bits with the sign bit raised, a negative one's bits inverted. Centroids are finite.
inline uint32_t orderedBits(float f) {
    f += 0.0f;  // -0 + 0 is +0 (and x + 0 is x otherwise): one integer for both zeros, without a branch
    uint32_t u;
    std::memcpy(&u, &f, sizeof u);
    // Flip all bits of a negative float, only the sign bit of a positive one: the sign as a mask, no
    // branch (the signs of centroids around the mesh's centre are a coin toss for the predictor).
    const uint32_t negative = static_cast<uint32_t>(static_cast<int32_t>(u) >> 31);
    return u ^ (negative | 0x80000000u);
}

// The float of orderedBits(), zero as +0.
inline float fromOrderedBits(uint32_t o) {
    const uint32_t u = o & 0x80000000u ? o & 0x7fffffffu : ~o;
    float f;
    std::memcpy(&f, &u, sizeof f);
    return f;
}

// A triangle's centroid as orderedBits() per axis and its source index: step 2 of orderTriangles keeps
// them in Morton order for step 4.
struct MortonCentroid {
    uint32_t bits[3];
    uint32_t triangle;
};

// A cluster's triangles being put in median-split order, one array per axis: triangle i's centroid
// coordinate on axis j (orderedBits, high half) and its source index (low half) as one integer
// key[j][i], so that integer order is the order (coordinate, then index) of the median splits.
// tmp: where a split's halves are written.
struct MedianLanes {
    std::vector<uint64_t> key[3], tmp[3];

    void resize(size_t m) {
        for (int j = 0; j < 3; ++j) {
            key[j].resize(m);
            tmp[j].resize(m);
        }
    }
};

// The key of rank `rank` (0-based: that many are smaller) among a[0, m), keys distinct. A small set
// counts each key's smaller ones (no data-dependent branch but the found test); a larger one selects
// in a copy (only the value is kept, so how the selection arranges the copy does not matter).
// The small sets' count vectorizes: the clones for the CPU it runs on (the same counts on all).
__attribute__((target_clones("avx512f", "avx2", "default"))) uint64_t smallKeyOfRank(const uint64_t* a, size_t m,
                                                                                     size_t rank) {
    for (size_t i = 0; i < m; ++i) {
        const uint64_t x = a[i];
        uint64_t smaller = 0;
        for (size_t j = 0; j < m; ++j) smaller += a[j] < x;
        if (smaller == rank) return x;
    }
    return a[0];  // not reached: the keys are distinct, so one of them has each rank
}

uint64_t keyOfRank(const uint64_t* a, size_t m, size_t rank, uint64_t* copy) {
    if (m <= 64) return smallKeyOfRank(a, m, rank);
    std::copy(a, a + m, copy);
    std::nth_element(copy, copy + rank, copy + m);
    return copy[rank];
}

// Puts lanes [b, e) in median-split order (header comment): the range's smaller half along the
// longest axis of its centroid box first, each half in the order it had (a stable partition), then
// each half the same way; two triangles stay as they are. Every step is defined by the keys and the
// order of the range, so the result does not depend on the standard library's selection algorithm.
void medianOrder(MedianLanes* lanes, size_t b, size_t e) {
    while (e - b > 2) {
        // The centroid box: min and max of the keys have the min and max coordinates' bits above
        // the index (negative zero among them reads as zero, which changes no extent's order).
        float extent[3];
        for (int j = 0; j < 3; ++j) {
            const uint64_t* const k = lanes->key[j].data();
            uint64_t lo = k[b], hi = k[b];
            for (size_t i = b + 1; i < e; ++i) {
                lo = std::min(lo, k[i]);
                hi = std::max(hi, k[i]);
            }
            extent[j] = fromOrderedBits(static_cast<uint32_t>(hi >> 32)) -
                        fromOrderedBits(static_cast<uint32_t>(lo >> 32));
        }
        int axis = 0;
        for (int j = 1; j < 3; ++j)
            if (extent[j] > extent[axis]) axis = j;
        const size_t m = e - b, half = m / 2;
        const uint64_t* const split = lanes->key[axis].data() + b;
        const uint64_t pivot = keyOfRank(split, m, half, lanes->tmp[axis].data());
        // Stable partition into tmp: keys below the pivot to [0, half), the others to [half, m),
        // each written at the cursor of its side (a select, not a branch).
        size_t left = 0, right = half;
        for (size_t i = 0; i < m; ++i) {
            const bool below = split[i] < pivot;
            const size_t to = below ? left : right;
            for (int j = 0; j < 3; ++j) lanes->tmp[j][to] = lanes->key[j][b + i];
            left += below;
            right += !below;
        }
        for (int j = 0; j < 3; ++j) std::copy(lanes->tmp[j].begin(), lanes->tmp[j].begin() + m, lanes->key[j].begin() + b);
        medianOrder(lanes, b, b + half);
        b += half;
    }
}

// The same order for a cluster of at most 64 triangles, on ranks: each triangle's rank along each
// axis among the cluster's keys (the count of smaller keys, vectorized in the clones), after which
// every step is on bytes. A range's box on an axis is its lowest and highest rank there (the keys of
// those ranks are the extreme keys, whose coordinates give the same extent as above); the median
// is the range's rank mask's half-th set bit, and "below it" the same test as the key compare. So
// this gives medianOrder's arrangement exactly (the tests compare both).
constexpr size_t kSmallMedian = 64;

struct SmallMedian {
    uint8_t rank[3][kSmallMedian], tmp_rank[3][kSmallMedian];
    uint32_t triangle[kSmallMedian], tmp_triangle[kSmallMedian];
    float coord_of_rank[3][kSmallMedian];
};

__attribute__((target_clones("avx512f", "avx2", "default"))) void rankKeys(const uint64_t* key, size_t m,
                                                                          uint8_t* rank) {
    for (size_t i = 0; i < m; ++i) {
        const uint64_t x = key[i];
        uint64_t smaller = 0;
        for (size_t j = 0; j < m; ++j) smaller += key[j] < x;
        rank[i] = static_cast<uint8_t>(smaller);
    }
}

void smallMedianOrder(SmallMedian* s, size_t b, size_t e) {
    while (e - b > 2) {
        float extent[3];
        for (int j = 0; j < 3; ++j) {
            uint8_t lo = s->rank[j][b], hi = s->rank[j][b];
            for (size_t i = b + 1; i < e; ++i) {
                lo = std::min(lo, s->rank[j][i]);
                hi = std::max(hi, s->rank[j][i]);
            }
            extent[j] = s->coord_of_rank[j][hi] - s->coord_of_rank[j][lo];
        }
        int axis = 0;
        for (int j = 1; j < 3; ++j)
            if (extent[j] > extent[axis]) axis = j;
        const size_t m = e - b, half = m / 2;
        const uint8_t* const split = s->rank[axis];
        uint64_t mask = 0;
        for (size_t i = b; i < e; ++i) mask |= uint64_t{1} << split[i];
        for (size_t h = 0; h < half; ++h) mask &= mask - 1;  // drop the half lowest
        const uint8_t pivot = static_cast<uint8_t>(__builtin_ctzll(mask));
        size_t left = 0, right = half;
        for (size_t i = b; i < e; ++i) {
            const bool below = split[i] < pivot;
            const size_t to = below ? left : right;
            for (int j = 0; j < 3; ++j) s->tmp_rank[j][to] = s->rank[j][i];
            s->tmp_triangle[to] = s->triangle[i];
            left += below;
            right += !below;
        }
        for (int j = 0; j < 3; ++j) std::copy(s->tmp_rank[j], s->tmp_rank[j] + m, s->rank[j] + b);
        std::copy(s->tmp_triangle, s->tmp_triangle + m, s->triangle + b);
        smallMedianOrder(s, b, b + half);
        b += half;
    }
}

// The median-split order of lanes' `size` keys, as triangle indices into `order`: by ranks (only for
// at most kSmallMedian keys) or by key selection and stable partition; both give the same order.
void medianSplitOrder(MedianLanes* lanes, SmallMedian* small, size_t size, bool by_ranks, uint32_t* order) {
    if (by_ranks) {
        for (int j = 0; j < 3; ++j) {
            rankKeys(lanes->key[j].data(), size, small->rank[j]);
            for (size_t i = 0; i < size; ++i)
                small->coord_of_rank[j][small->rank[j][i]] =
                    fromOrderedBits(static_cast<uint32_t>(lanes->key[j][i] >> 32));
        }
        for (size_t i = 0; i < size; ++i) small->triangle[i] = static_cast<uint32_t>(lanes->key[0][i]);
        smallMedianOrder(small, 0, size);
        std::copy(small->triangle, small->triangle + size, order);
        return;
    }
    medianOrder(lanes, 0, size);
    for (size_t i = 0; i < size; ++i) order[i] = static_cast<uint32_t>(lanes->key[0][i]);
}

}  // namespace

bool orderTriangles(const SourceMesh& mesh, const std::vector<uint8_t>& source_flags, uint32_t max_triangles,
                    PreparedMesh* out, std::string* error) {
    const size_t n = mesh.triangleCount();
    if (n >= std::numeric_limits<uint32_t>::max() / 3) {
        *error = "too many triangles for 32-bit indices";
        return false;
    }
    const uint32_t max = std::max<uint32_t>(1, max_triangles);
    const double* pos = mesh.positions.data();
    const uint32_t* idx = mesh.indices.data();
    const size_t vertex_count = mesh.vertexCount();

    // Box of the finite corners of triangle t (false when it has none).
    const auto anyCornerBox = [&](size_t t, double* lo, double* hi) {
        bool any = false;
        for (int k = 0; k < 3; ++k) {
            const uint32_t v = idx[3 * t + k];
            if (v >= vertex_count) continue;
            const double* p = pos + 3ull * v;
            if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) continue;
            for (int j = 0; j < 3; ++j) {
                lo[j] = any ? std::min(lo[j], p[j]) : p[j];
                hi[j] = any ? std::max(hi[j], p[j]) : p[j];
            }
            any = true;
        }
        return any;
    };
    // The same box, first the common case at less cost: three valid indices and nine finite
    // coordinates (a sum per axis is finite only then, or falls back where finite corners overflow
    // it), the minima and maxima taken in anyCornerBox's order, so the same values.
    const auto cornerBox = [&](size_t t, double* lo, double* hi) {
        const uint32_t a = idx[3 * t], b = idx[3 * t + 1], c = idx[3 * t + 2];
        if (a < vertex_count && b < vertex_count && c < vertex_count) {
            const double *p0 = pos + 3ull * a, *p1 = pos + 3ull * b, *p2 = pos + 3ull * c;
            bool finite = true;
            for (int j = 0; j < 3; ++j) finite &= std::isfinite(p0[j] + p1[j] + p2[j]);
            if (finite) {
                for (int j = 0; j < 3; ++j) {
                    lo[j] = std::min(std::min(p0[j], p1[j]), p2[j]);
                    hi[j] = std::max(std::max(p0[j], p1[j]), p2[j]);
                }
                return true;
            }
        }
        return anyCornerBox(t, lo, hi);
    };
    struct Bounds {
        double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
    };
    // min/max are exact, so the parallel reduction gives the same box for any split.
    const Bounds all = tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, n, 8192), Bounds{},
        [&](const tbb::blocked_range<size_t>& r, Bounds b) {
            double lo[3], hi[3];
            for (size_t t = r.begin(); t < r.end(); ++t)
                if (cornerBox(t, lo, hi))
                    for (int j = 0; j < 3; ++j) {
                        b.lo[j] = std::min(b.lo[j], 0.5 * lo[j] + 0.5 * hi[j]);
                        b.hi[j] = std::max(b.hi[j], 0.5 * lo[j] + 0.5 * hi[j]);
                    }
            return b;
        },
        [](Bounds a, const Bounds& b) {
            for (int j = 0; j < 3; ++j) {
                a.lo[j] = std::min(a.lo[j], b.lo[j]);
                a.hi[j] = std::max(a.hi[j], b.hi[j]);
            }
            return a;
        });
    // Centroids (box centres) and boxes relative to the centre of the centroids' box, so that
    // float32 keeps their sizes for a mesh far from the world origin. A triangle without finite
    // corners gets the empty box at the centre.
    double centre[3] = {0, 0, 0}, extent = 0;
    for (int j = 0; j < 3; ++j)
        if (all.lo[j] <= all.hi[j]) {
            centre[j] = 0.5 * all.lo[j] + 0.5 * all.hi[j];
            extent = std::max(extent, all.hi[j] - all.lo[j]);
        }
    if (!std::isfinite(centre[0]) || !std::isfinite(centre[1]) || !std::isfinite(centre[2]))
        centre[0] = centre[1] = centre[2] = 0;

    const auto local = [&](double x, int j) {
        return static_cast<float>(std::clamp(x - centre[j], -kBoxLimit, kBoxLimit));
    };

    // 1. Morton order of the centroids (one scale for all axes: cubic cells), ties by index.
    const double scale = extent > 0 && std::isfinite(extent) ? 2097151.0 / extent : 0.0;
    // The float boxes are kept for steps 2 and 4 (cheaper to read back than to recompute). Both
    // arrays are written once by the parallel loop below, so they are not zero-filled first (that
    // was a serial pass over 35 MB of fresh pages for the dragon).
    UninitBuffer unsorted_storage, key_storage, box_storage;
    unsorted_storage.reserve(n * sizeof(Key));
    key_storage.reserve(n * sizeof(Key));
    box_storage.reserve(n * sizeof(Box));
    Key* const unsorted = reinterpret_cast<Key*>(unsorted_storage.data());
    Key* const keys = reinterpret_cast<Key*>(key_storage.data());
    Box* const boxes = reinterpret_cast<Box*>(box_storage.data());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const tbb::blocked_range<size_t>& r) {
        double lo[3], hi[3];
        for (size_t t = r.begin(); t < r.end(); ++t) {
            uint64_t code = 0;
            const bool finite = cornerBox(t, lo, hi);
            new (&boxes[t]) Box;
            for (int j = 0; j < 3; ++j) {
                boxes[t].lo[j] = local(finite ? lo[j] : centre[j], j);
                boxes[t].hi[j] = local(finite ? hi[j] : centre[j], j);
            }
            if (finite) {
                uint64_t q[3];
                for (int j = 0; j < 3; ++j) {
                    const double x = (0.5 * lo[j] + 0.5 * hi[j] - all.lo[j]) * scale;
                    q[j] = static_cast<uint64_t>(std::min(2097151.0, std::max(0.0, x)));
                }
                code = spread3(q[0]) << 2 | spread3(q[1]) << 1 | spread3(q[2]);
            }
            new (&unsorted[t]) Key{code, static_cast<uint32_t>(t)};
        }
    });
    sortKeys(unsorted, n, keys);

    // 2. Cells: the Morton ranges split at octree cell boundaries down to at most kCellTriangles
    // (splitRanges() and cellsOf() above). They are compact and small, so the SAH below loses little
    // by taking them whole, and it has a few times fewer primitives to bin and partition at every level.
    const std::vector<Range> cells = cellsOf(keys, static_cast<uint32_t>(n), std::min(max, kCellTriangles));
    std::vector<Box> cell_boxes;
    resizeLarge(&cell_boxes, cells.size());
    std::vector<uint32_t> cell_weights;
    resizeLarge(&cell_weights, cells.size());
    // This loop reads the boxes in Morton order anyway, so it also keeps what step 4 needs of each
    // triangle (its centroid's bits and index) in that order: step 4 visits the cells in the SAH
    // tree's order, and gathering the boxes there by source index was a third of its time.
    UninitBuffer centroid_storage;
    centroid_storage.reserve(n * sizeof(MortonCentroid));
    MortonCentroid* const centroids = reinterpret_cast<MortonCentroid*>(centroid_storage.data());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, cells.size(), 1024), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t c = r.begin(); c < r.end(); ++c) {
            Box cell;
            for (int j = 0; j < 3; ++j) {
                cell.lo[j] = HUGE_VALF;
                cell.hi[j] = -HUGE_VALF;
            }
            for (uint32_t i = cells[c].begin; i < cells[c].end; ++i) {
                // The boxes are in source order and read here in Morton order: a miss per triangle
                // without it (the keys 16 ahead are already in cache, read in order).
                if (i + 16 < n) __builtin_prefetch(&boxes[keys[i + 16].triangle]);
                const Box& b = boxes[keys[i].triangle];
                MortonCentroid* const m = new (&centroids[i]) MortonCentroid;
                for (int j = 0; j < 3; ++j) {
                    cell.lo[j] = std::min(cell.lo[j], b.lo[j]);
                    cell.hi[j] = std::max(cell.hi[j], b.hi[j]);
                    m->bits[j] = orderedBits(0.5f * b.lo[j] + 0.5f * b.hi[j]);
                }
                m->triangle = keys[i].triangle;
            }
            cell_boxes[c] = cell;
            cell_weights[c] = cells[c].end - cells[c].begin;
        }
    });

    // 3. The SAH tree over the cells, each weighing its triangle count. A set of at most max
    // triangles is a leaf at once (traversal_cost = max_leaf_size: bvh.h's isLeafSet), so the
    // leaves are exactly the topmost nodes that fit a cluster. Above them the split choices are
    // plain SAH: the added constant does not change which split is cheapest.
    BvhSettings settings;
    settings.max_leaf_size = max;
    settings.traversal_cost = static_cast<float>(max);
    const BvhBuild tree = buildBvh(cell_boxes, settings, &cell_weights);

    // 4. Clusters: the leaves in depth-first order, each its cells' triangles in median-split order.
    std::vector<Range> leaves;  // ranges of tree.order
    leaves.reserve(tree.nodes.size() / 2 + 1);  // a binary tree has at most (nodes + 1) / 2 leaves
    for (const BvhNode& node : tree.nodes)
        if (node.isLeaf()) leaves.push_back(Range{node.first_or_second, node.first_or_second + node.count});
    std::vector<uint32_t> first_of_leaf(leaves.size() + 1, 0);
    for (size_t l = 0; l < leaves.size(); ++l) {
        uint32_t count = 0;
        for (uint32_t i = leaves[l].begin; i < leaves[l].end; ++i) count += cell_weights[tree.order[i]];
        first_of_leaf[l + 1] = first_of_leaf[l] + count;
    }
    resizeLarge(&out->source_triangles, n);
    resizeLarge(&out->triangle_flags, n);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
        MedianLanes lanes;
        SmallMedian small;
        for (size_t l = r.begin(); l < r.end(); ++l) {
            const size_t size = first_of_leaf[l + 1] - first_of_leaf[l];
            lanes.resize(size);
            size_t at = 0;
            for (uint32_t i = leaves[l].begin; i < leaves[l].end; ++i) {
                const Range& cell = cells[tree.order[i]];
                for (uint32_t k = cell.begin; k < cell.end; ++k, ++at) {
                    const MortonCentroid& m = centroids[k];
                    for (int j = 0; j < 3; ++j) lanes.key[j][at] = uint64_t{m.bits[j]} << 32 | m.triangle;
                }
            }
            const uint32_t first = first_of_leaf[l];
            uint32_t* const order = &out->source_triangles[first];
            medianSplitOrder(&lanes, &small, size, size <= kSmallMedian, order);
            for (size_t i = 0; i < size; ++i) out->triangle_flags[first + i] = source_flags[order[i]];
        }
    });
    assignLarge(&out->clusters, leaves.size(), ivm_cluster{});
    tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size(), 4096), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t l = r.begin(); l < r.end(); ++l) {
            out->clusters[l].first_triangle = first_of_leaf[l];
            out->clusters[l].triangle_count = first_of_leaf[l + 1] - first_of_leaf[l];
        }
    });
    return true;
}

// How many triangles ahead buildClusterVertices' first pass prefetches a triangle's source indices.
constexpr uint32_t kCornerPrefetch = 8;

// An entry of buildClusterVertices' map that holds no cluster (cluster ids are below 2^32 / 3).
constexpr uint32_t kNoCluster = std::numeric_limits<uint32_t>::max();

bool buildClusterVertices(const SourceMesh& mesh, PreparedMesh* out, std::string* error) {
    const size_t n = out->source_triangles.size();
    const size_t cluster_count = out->clusters.size();
    const uint32_t* idx = mesh.indices.data();
    const size_t vertex_count = mesh.vertexCount();
    const uint32_t* order = out->source_triangles.data();
    // Per thread, a map with one entry per source vertex (4 bytes each), where its memory stays below
    // half of what the source positions take (plus 64 MiB); otherwise binary searches and sorts of
    // every corner do the same work (both ways give the same lists and indices).
    const uint64_t map_bytes = uint64_t{4} * std::max<size_t>(vertex_count, 1) * tbb::this_task_arena::max_concurrency();
    const bool direct_map = map_bytes <= mesh.positions.size() * sizeof(double) / 2 + (uint64_t{64} << 20);
    tbb::enumerable_thread_specific<std::vector<uint32_t>> vertex_maps;
    const auto threadMap = [&]() -> std::vector<uint32_t>& {
        std::vector<uint32_t>& map = vertex_maps.local();
        if (map.size() < std::max<size_t>(vertex_count, 1)) map.assign(std::max<size_t>(vertex_count, 1), kNoCluster);
        return map;
    };
    // Per cluster: its distinct source vertices, sorted. Pass 1 lists them in place (in a buffer laid
    // out like the triangles) and counts; pass 2 writes VSRC and TRIS. With the map, pass 1 keeps a
    // corner only when the map does not yet hold this cluster for its vertex (a cluster's id is
    // never stale: every cluster has its own), then sorts the distinct ones, about a quarter of the
    // corners of a closed mesh, where sorting all corners and dropping repeats was most of the pass.
    // Never zero-filled: each cluster's part is read only as far as pass 1 wrote it.
    // Pass 1 also keeps every corner's source vertex in TRIS' place (out->indices), where pass 2 turns
    // it into the local index: the source indices are gathered once, in file triangle order (a cache
    // miss per triangle, the larger part of pass 1), prefetched a few triangles ahead.
    UninitBuffer corner_storage;
    corner_storage.reserve(3 * n * sizeof(uint32_t));
    uint32_t* const corners = reinterpret_cast<uint32_t*>(corner_storage.data());
    resizeLarge(&out->indices, 3 * n);
    uint32_t* const tris = out->indices.data();
    std::vector<uint32_t> distinct(cluster_count);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, cluster_count, 16), [&](const tbb::blocked_range<size_t>& r) {
        uint32_t* const seen_in = direct_map ? threadMap().data() : nullptr;
        for (size_t c = r.begin(); c < r.end(); ++c) {
            const uint32_t begin = out->clusters[c].first_triangle;
            const uint32_t end = begin + out->clusters[c].triangle_count;
            uint32_t* const b = corners + 3ull * begin;
            uint32_t* e = b;
            for (uint32_t i = begin; i < end; ++i) {
                if (i + kCornerPrefetch < n) __builtin_prefetch(idx + 3ull * order[i + kCornerPrefetch]);
                for (int k = 0; k < 3; ++k) {
                    uint32_t v = idx[3ull * order[i] + k];
                    // An out-of-range index (hand-built mesh; the triangle is flagged) maps to vertex 0.
                    if (v >= vertex_count) v = 0;
                    tris[3ull * i + k] = v;
                    if (seen_in) {
                        if (seen_in[v] == c) continue;
                        seen_in[v] = static_cast<uint32_t>(c);
                    }
                    *e++ = v;
                }
            }
            std::sort(b, e);
            distinct[c] = static_cast<uint32_t>((seen_in ? e : std::unique(b, e)) - b);
        }
    });
    uint64_t total = 0;
    for (size_t c = 0; c < cluster_count; ++c) {
        ivm_cluster& cl = out->clusters[c];
        cl.first_vertex = static_cast<uint32_t>(total);
        cl.vertex_count = distinct[c];
        total += distinct[c];
        if (total > std::numeric_limits<uint32_t>::max()) {
            *error = "too many vertices for 32-bit indices after giving each cluster its own copies";
            return false;
        }
    }
    resizeLarge(&out->source_vertices, total);
    const bool normals = mesh.normals.size() == 3 * vertex_count && vertex_count;
    const bool texcoords = mesh.texcoords.size() == 2 * vertex_count && vertex_count;
    assignLarge(&out->normals, normals ? 3 * total : 0, 0.f);
    assignLarge(&out->texcoords, texcoords ? 2 * total : 0, 0.f);
    // The map now gives, per thread, the position of each source vertex in the current cluster's
    // sorted list: written for the cluster's vertices just before its corners read it, so stale
    // entries are never read. It replaces a binary search per corner.
    tbb::parallel_for(tbb::blocked_range<size_t>(0, cluster_count, 16), [&](const tbb::blocked_range<size_t>& r) {
        uint32_t* const local_of = direct_map ? threadMap().data() : nullptr;
        for (size_t c = r.begin(); c < r.end(); ++c) {
            const ivm_cluster& cl = out->clusters[c];
            const uint32_t* list = corners + 3ull * cl.first_triangle;
            for (uint32_t v = 0; v < cl.vertex_count; ++v) {
                const uint32_t s = list[v], d = cl.first_vertex + v;
                if (direct_map) local_of[s] = v;
                out->source_vertices[d] = s;
                if (normals)
                    for (int j = 0; j < 3; ++j) out->normals[3ull * d + j] = mesh.normals[3ull * s + j];
                if (texcoords)
                    for (int j = 0; j < 2; ++j) out->texcoords[2ull * d + j] = mesh.texcoords[2ull * s + j];
            }
            for (uint32_t i = 3 * cl.first_triangle; i < 3 * (cl.first_triangle + cl.triangle_count); ++i) {
                const uint32_t v = tris[i];  // the source vertex, from pass 1
                const uint32_t local =
                    direct_map ? local_of[v]
                               : static_cast<uint32_t>(std::lower_bound(list, list + cl.vertex_count, v) - list);
                tris[i] = cl.first_vertex + local;
            }
        }
    });
    // Non-finite normals cannot be stored (the loader refuses them); such a vertex gets none (zero).
    for (float& x : out->normals)
        if (!std::isfinite(x)) x = 0.f;
    for (float& x : out->texcoords)
        if (!std::isfinite(x)) x = 0.f;
    return true;
}

std::vector<uint32_t> medianSplitOrderOf(const float* centroids, uint32_t count, bool by_ranks) {
    MedianLanes lanes;
    lanes.resize(count);
    for (uint32_t i = 0; i < count; ++i)
        for (int j = 0; j < 3; ++j) lanes.key[j][i] = uint64_t{orderedBits(centroids[3ull * i + j])} << 32 | i;
    SmallMedian small;
    std::vector<uint32_t> order(count);
    medianSplitOrder(&lanes, &small, count, by_ranks && count <= kSmallMedian, order.data());
    return order;
}

}  // namespace ivm
