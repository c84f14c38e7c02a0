#include "bvh.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <new>

#include <emmintrin.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include "large_buffer.h"

namespace ivm {
namespace {

// Beyond this depth every split halves the primitives by count, so no tree is deeper than
// kSahDepthLimit + 32 = 62 levels (with 32-bit primitive counts): wide trees collapsed from it stay
// within IVM_BVH_MAX_DEPTH (64) levels, which the file format and the traversal stacks rely on.
constexpr uint32_t kSahDepthLimit = 30;

// Sets at least this large have their two halves built in parallel (a top level over tens of
// thousands of clusters); below it a task would cost more than it saves.
constexpr uint32_t kParallelPrimitives = 4096;

// A primitive as the build moves it: its box and its index in the input. The build partitions these
// records themselves, not indices into the boxes, so every pass over a set reads memory in order
// (with an index array, the passes below the first few levels were a cache miss per primitive).
// 32 bytes: hi and index read as one four-lane load.
struct Prim {
    Box box;
    uint32_t index;
    uint32_t weight;  // what it counts for in the SAH and the leaf size (1, or buildBvh's weights)
};
static_assert(sizeof(Prim) == 32, "Prim layout");

// One bin of one axis: the union of its primitives' boxes and of their centroids, as four-lane
// vectors (lane 3 unused), and their count.
typedef float Lanes4 __attribute__((vector_size(16)));
struct Bin {
    Lanes4 lo, hi;    // box
    Lanes4 clo, chi;  // centroids
    uint64_t count;  // the sum of their weights
};

// Scratch of one split decision: bins and the partition's right side. One per thread, kept over
// every build that thread runs (a converter builds one tree per cluster, tens of thousands), so the
// bins are allocated once, not per tree. Safe to share between the builds a thread interleaves
// (TBB runs other tasks while parallel_invoke waits): a node uses it only between its first loop
// and its recursion, never after, and no task switch happens in between.
struct SplitScratch {
    std::vector<Bin> bins;           // valid only where `occupied` says so: never cleared
    std::vector<uint64_t> occupied;  // bit b of axis a's words: bin b of axis a has primitives
    std::vector<uint32_t> filled;    // by axis (a * nb ..): its occupied bins, ascending
    std::vector<uint64_t> right_count;
    std::vector<double> right_area;
    // The partition's right side, never zero-filled (a vector<Prim> of the root's size was a serial
    // fill of fresh pages); grown without the parallel first touch, whose wait could run another
    // build on this thread's scratch.
    UninitBuffer partition;
    // A small build's primitive records (buildBvh): the same reasoning.
    UninitBuffer prims;
};

SplitScratch& threadScratch() {
    thread_local SplitScratch scratch;
    return scratch;
}

typedef int Ints4 __attribute__((vector_size(16)));

// Lane-wise std::min / std::max ((b < a) ? b : a and (a < b) ? b : a): the same choice as the
// scalar grow() below for every input.
inline Lanes4 minLanes(Lanes4 a, Lanes4 b) { return b < a ? b : a; }
inline Lanes4 maxLanes(Lanes4 a, Lanes4 b) { return a < b ? b : a; }
// Builder::binOf lane by lane.
inline Ints4 binsOf(Lanes4 c, Lanes4 lo, Lanes4 scale, Lanes4 last) {
    const Lanes4 f = (c - lo) * scale;
    const Lanes4 zero = {0.0f, 0.0f, 0.0f, 0.0f};
    const Lanes4 low = zero < f ? f : zero;
    return __builtin_convertvector(low < last ? low : last, Ints4);
}

inline Lanes4 load4(const float* p) {
    Lanes4 v;
    std::memcpy(&v, p, sizeof v);
    return v;
}

// The centroid as the build defines it (lane-wise for lanes 0 to 2: the same IEEE operations).
inline float centroid(const Prim& p, int axis) { return 0.5f * p.box.lo[axis] + 0.5f * p.box.hi[axis]; }

struct Builder {
    const BvhSettings& settings;
    Prim* prims;  // the build's primitive order, shared: a builder owns [begin, end) of it
    std::vector<BvhNode> nodes;  // depth-first; inner links index this vector
    // A large set's halves (the node in `nodes` is their parent), and their subtrees' node counts.
    std::unique_ptr<Builder> halves[2];
    size_t left_size = 0, right_size = 0;

    Builder(const BvhSettings& s, Prim* p) : settings(s), prims(p) {}

    static void grow(Box& box, const Box& other) {
        for (int k = 0; k < 3; ++k) {
            box.lo[k] = std::min(box.lo[k], other.lo[k]);
            box.hi[k] = std::max(box.hi[k], other.hi[k]);
        }
    }
    static Box empty() {
        Box b;
        for (int k = 0; k < 3; ++k) {
            b.lo[k] = std::numeric_limits<float>::infinity();
            b.hi[k] = -std::numeric_limits<float>::infinity();
        }
        return b;
    }
    static double halfArea(const Box& b) {
        const double x = double(b.hi[0]) - b.lo[0], y = double(b.hi[1]) - b.lo[1], z = double(b.hi[2]) - b.lo[2];
        if (!(x >= 0 && y >= 0 && z >= 0)) return 0;
        return x * y + y * z + z * x;
    }

    // Every split costs at least traversal_cost (the SAH term added to it is >= 0), so a set that
    // may be a leaf and costs no more as one is a leaf whatever the bins would say: skipping them
    // gives the same tree. With the bottom level's traversal_cost = max_leaf_size that is every set
    // that fits a leaf, most of a small cluster's nodes.
    static bool isLeafSet(uint32_t n, uint64_t weight, const BvhSettings& settings) {
        return n == 1 || (weight <= settings.max_leaf_size && double(settings.traversal_cost) >= double(weight));
    }

    uint32_t emitLeaf(const Box& box, uint32_t begin, uint32_t end) {
        BvhNode node;
        node.box = box;
        node.first_or_second = begin;
        node.count = end - begin;
        nodes.push_back(node);
        return static_cast<uint32_t>(nodes.size() - 1);
    }

    // Splits [begin, end) of order in two halves by count along `axis`, ties broken by index.
    uint32_t medianSplit(uint32_t begin, uint32_t end, int axis) {
        std::sort(prims + begin, prims + end, [axis](const Prim& a, const Prim& b) {
            const float ca = centroid(a, axis), cb = centroid(b, axis);
            return ca < cb || (ca == cb && a.index < b.index);
        });
        return begin + (end - begin) / 2;
    }

    // The box, centroid box and weight of [begin, end) of prims.
    void bounds(uint32_t begin, uint32_t end, Box* box, Box* cbox, uint64_t* weight) const {
        *box = empty();
        *cbox = empty();
        *weight = 0;
        for (uint32_t i = begin; i < end; ++i) {
            const Prim& p = prims[i];
            *weight += p.weight;
            grow(*box, p.box);
            Box c;
            for (int k = 0; k < 3; ++k) c.lo[k] = c.hi[k] = centroid(p, k);
            grow(*cbox, c);
        }
    }

    // halfArea(boxOf(lo, hi)) of a box that holds at least one primitive's: the same operations in
    // the same order (each extent a float64 difference of the floats), without the test for an empty
    // box (hi >= lo in every lane, so it always passed) or the copy through a Box. The SAH sweeps
    // below call it twice per occupied bin and axis; it was their largest part.
    // Lanes 0 and 1 are converted and subtracted as one pair (cvtps2pd, subpd: exact conversions,
    // the same subtractions), lane 2 alone; lane by lane the extractions were most of its cost.
    static double halfAreaOfLanes(Lanes4 lo, Lanes4 hi) {
        const __m128 lo4 = reinterpret_cast<__m128>(lo), hi4 = reinterpret_cast<__m128>(hi);
        const __m128d xy = _mm_sub_pd(_mm_cvtps_pd(hi4), _mm_cvtps_pd(lo4));
        const double x = _mm_cvtsd_f64(xy), y = _mm_cvtsd_f64(_mm_unpackhi_pd(xy, xy));
        const double z = double(hi[2]) - double(lo[2]);
        return x * y + y * z + z * x;
    }

    static Box boxOf(Lanes4 lo, Lanes4 hi) {
        Box b;
        for (int k = 0; k < 3; ++k) {
            b.lo[k] = lo[k];
            b.hi[k] = hi[k];
        }
        return b;
    }

    // Builds the subtree over [begin, end) of prims. `known` (optional) holds the set's box and
    // centroid box, as the parent's bins had them: exact minima and maxima over the same primitives,
    // so the same values a pass over them would give, without the pass (and `known_weight` the sum
    // of their weights).
    void build(uint32_t begin, uint32_t end, uint32_t depth, const Box* known = nullptr, uint64_t known_weight = 0) {
        Box box, cbox;
        uint64_t weight = known_weight;
        if (known) {
            box = known[0];
            cbox = known[1];
        } else {
            bounds(begin, end, &box, &cbox, &weight);
        }
        const uint32_t n = end - begin;
        if (isLeafSet(n, weight, settings)) {
            emitLeaf(box, begin, end);
            return;
        }

        int widest = 0;
        for (int k = 1; k < 3; ++k)
            if (cbox.hi[k] - cbox.lo[k] > cbox.hi[widest] - cbox.lo[widest]) widest = k;

        // Binned SAH over every axis with some centroid extent, the three axes binned in one pass
        // over the primitives (bins of axis a at a * nb), four lanes at a time.
        const uint32_t nb = std::max<uint32_t>(2, settings.bins);
        double best_cost = std::numeric_limits<double>::infinity();
        int best_axis = -1;
        uint32_t best_bin = 0;  // the split is between bins best_bin-1 and best_bin
        uint32_t best_last_left = 0;  // its left side is the best axis' filled[0 .. best_last_left]
        const double parent_area = halfArea(box);
        SplitScratch& sc = threadScratch();
        std::vector<Bin>& bins = sc.bins;
        std::vector<uint64_t>& right_count = sc.right_count;
        std::vector<double>& right_area = sc.right_area;
        UninitBuffer& partition_scratch = sc.partition;
        // The sweeps and child bounds run over the occupied bins alone (merging an empty bin
        // changes nothing). A small set (`lazy`) fills few of the 3 * nb bins, and clearing and
        // sweeping all of them was most of the cost of such a node (the top tree over clusters has
        // one per cluster): only the bins its primitives fall in are cleared, in a first pass that
        // raises their bits, and only those are read. A larger set clears all its bins. Both then
        // merge every primitive into its bins. (Setting a lazy set's bin from its first primitive,
        // the same values as merging it into an empty bin, took a branch per primitive and axis on
        // whether the bin was seen before: as good as random, a quarter of the builder's
        // mispredicted branches.)
        const bool lazy = n <= 2 * nb;
        const uint32_t words = (nb + 63) / 64;
        bins.resize(3 * nb);
        sc.filled.resize(3 * nb);
        const uint32_t* const filled_bins = sc.filled.data();
        if (lazy) sc.occupied.assign(3 * words, 0);
        right_area.resize(nb);
        right_count.resize(nb);
        const float inf = std::numeric_limits<float>::infinity();
        const Lanes4 plus_inf = {inf, inf, inf, inf}, minus_inf = -plus_inf;
        bool binned[3] = {false, false, false};
        float scale[3] = {0, 0, 0};
        for (int axis = 0; axis < 3 && depth < kSahDepthLimit; ++axis) {
            const float extent = cbox.hi[axis] - cbox.lo[axis];
            if (!(extent > 0)) continue;
            binned[axis] = true;
            scale[axis] = float(nb) / extent;
            if (!lazy)
                for (uint32_t b = 0; b < nb; ++b) bins[axis * nb + b] = Bin{plus_inf, minus_inf, plus_inf, minus_inf, 0};
        }
        if (binned[0] || binned[1] || binned[2]) {
            const Lanes4 half = {0.5f, 0.5f, 0.5f, 0.5f};
            const Lanes4 origin4 = {cbox.lo[0], cbox.lo[1], cbox.lo[2], 0.0f};
            const Lanes4 scale4 = {scale[0], scale[1], scale[2], 0.0f};
            const Lanes4 last4 = {float(nb - 1), float(nb - 1), float(nb - 1), float(nb - 1)};
            if (lazy) {
                const Bin empty_bin{plus_inf, minus_inf, plus_inf, minus_inf, 0};
                for (uint32_t i = begin; i < end; ++i) {
                    const Prim& p = prims[i];
                    const Lanes4 lo = load4(p.box.lo);
                    const Lanes4 hi_index = load4(p.box.hi);
                    const Lanes4 hi = {hi_index[0], hi_index[1], hi_index[2], 0.0f};
                    const Ints4 slot = binsOf(half * lo + half * hi, origin4, scale4, last4);
                    for (int axis = 0; axis < 3; ++axis) {
                        if (!binned[axis]) continue;
                        const uint32_t b = static_cast<uint32_t>(slot[axis]);
                        bins[axis * nb + b] = empty_bin;
                        sc.occupied[axis * words + b / 64] |= uint64_t{1} << (b % 64);
                    }
                }
            }
            for (uint32_t i = begin; i < end; ++i) {
                const Prim& p = prims[i];
                // Lane 3 is never read: hi[0] in lo, 0 in hi (there the index's bits would be a
                // denormal float, and arithmetic on denormals is slow).
                const Lanes4 lo = load4(p.box.lo);
                const Lanes4 hi_index = load4(p.box.hi);
                const Lanes4 hi = {hi_index[0], hi_index[1], hi_index[2], 0.0f};
                const Lanes4 c = half * lo + half * hi;  // lanes 0..2: centroid(p, k)
                const Ints4 slot = binsOf(c, origin4, scale4, last4);  // lane k: binOf(axis k)
                for (int axis = 0; axis < 3; ++axis) {
                    if (!binned[axis]) continue;
                    const uint32_t b = static_cast<uint32_t>(slot[axis]);
                    Bin& bin = bins[axis * nb + b];
                    bin.lo = minLanes(bin.lo, lo);
                    bin.hi = maxLanes(bin.hi, hi);
                    bin.clo = minLanes(bin.clo, c);
                    bin.chi = maxLanes(bin.chi, c);
                    bin.count += p.weight;
                }
            }
        }
        uint32_t filled_count[3] = {0, 0, 0};
        for (int axis = 0; axis < 3; ++axis) {
            if (!binned[axis]) continue;
            const Bin* ab = bins.data() + axis * nb;
            uint32_t* const filled = sc.filled.data() + axis * nb;
            uint32_t k = 0;
            if (lazy) {
                for (uint32_t w = 0; w < words; ++w)
                    for (uint64_t m = sc.occupied[axis * words + w]; m; m &= m - 1)
                        filled[k++] = 64 * w + static_cast<uint32_t>(__builtin_ctzll(m));
            } else {
                for (uint32_t b = 0; b < nb; ++b)
                    if (ab[b].count) filled[k++] = b;
            }
            filled_count[axis] = k;
            // The split after occupied bin filled[i] (at filled[i] + 1): its left side is bins
            // filled[0 .. i], its right side filled[i + 1 .. k). Splits between two empty bins are
            // the same split as the one after the occupied bin before them (same boxes, counts and
            // cost, bit for bit), which comes first and wins the tie (strict <); a split with an
            // empty side is no split. So these are all the binned splits, in the order of bins.
            Lanes4 lo = plus_inf, hi = minus_inf;
            uint64_t cnt = 0;
            for (uint32_t i = k; i-- > 1;) {  // right sides, from the last bin down
                const Bin& bin = ab[filled[i]];
                lo = minLanes(lo, bin.lo);
                hi = maxLanes(hi, bin.hi);
                cnt += bin.count;
                right_area[i] = halfAreaOfLanes(lo, hi);
                right_count[i] = cnt;
            }
            lo = plus_inf;
            hi = minus_inf;
            cnt = 0;
            for (uint32_t i = 0; i + 1 < k; ++i) {
                const Bin& bin = ab[filled[i]];
                lo = minLanes(lo, bin.lo);
                hi = maxLanes(hi, bin.hi);
                cnt += bin.count;
                const double cost = settings.traversal_cost +
                                    (parent_area > 0 ? (halfAreaOfLanes(lo, hi) * double(cnt) + right_area[i + 1] * double(right_count[i + 1])) / parent_area
                                                     : double(weight));
                if (cost < best_cost) {
                    best_cost = cost;
                    best_axis = axis;
                    best_bin = filled[i] + 1;
                    best_last_left = i;
                }
            }
        }

        if (weight <= settings.max_leaf_size && !(best_cost < double(weight))) {
            emitLeaf(box, begin, end);
            return;
        }

        uint32_t mid;
        Box child_bounds[2][2];  // [left, right][box, centroid box], from the bins of the split
        const Box* left_known = nullptr;
        const Box* right_known = nullptr;
        uint64_t child_weight[2] = {0, 0};
        if (best_axis >= 0) {
            // A stable partition (left side first, each side in its old order) through the kept
            // scratch array, where std::stable_partition allocates on every call.
            const float lo = cbox.lo[best_axis];
            const float sc = scale[best_axis];
            partition_scratch.reserve(size_t{n} * sizeof(Prim), false);
            Prim* const right_side = reinterpret_cast<Prim*>(partition_scratch.data());
            uint32_t left = begin, right = 0;
            for (uint32_t i = begin; i < end; ++i) {
                const Prim p = prims[i];
                if (binOf(centroid(p, best_axis), lo, sc, nb) < best_bin)
                    prims[left++] = p;
                else
                    new (&right_side[right++]) Prim(p);
            }
            std::copy(right_side, right_side + right, prims + left);
            mid = left;
            const Bin* ab = bins.data() + best_axis * nb;
            const uint32_t* const filled = filled_bins + best_axis * nb;
            // Each side's occupied bins, ascending: filled is ascending, so the left side is its
            // first best_last_left + 1 entries (those below best_bin) and the right side the rest;
            // two plain ranges where a test per entry took a mispredicted branch each.
            for (int side = 0; side < 2; ++side) {
                Lanes4 blo = plus_inf, bhi = minus_inf, clo = plus_inf, chi = minus_inf;
                const uint32_t from = side == 0 ? 0 : best_last_left + 1;
                const uint32_t to = side == 0 ? best_last_left + 1 : filled_count[best_axis];
                for (uint32_t i = from; i < to; ++i) {
                    const Bin& bin = ab[filled[i]];
                    blo = minLanes(blo, bin.lo);
                    bhi = maxLanes(bhi, bin.hi);
                    clo = minLanes(clo, bin.clo);
                    chi = maxLanes(chi, bin.chi);
                    child_weight[side] += bin.count;
                }
                child_bounds[side][0] = boxOf(blo, bhi);
                child_bounds[side][1] = boxOf(clo, chi);
            }
            left_known = child_bounds[0];
            right_known = child_bounds[1];
        } else {
            mid = medianSplit(begin, end, widest);
        }

        BvhNode node;
        node.box = box;
        const size_t self = nodes.size();
        nodes.push_back(node);
        if (n < kParallelPrimitives) {
            build(begin, mid, depth + 1, left_known, child_weight[0]);
            nodes[self].first_or_second = static_cast<uint32_t>(nodes.size());
            build(mid, end, depth + 1, right_known, child_weight[1]);
            return;
        }
        // A large set: the two halves are built at once, each by its own builder over its own part
        // of `prims`, and kept there; place() later copies every builder's nodes once into the final
        // array, in the sequential order (this node, the left subtree, the right subtree). Appending
        // the halves here instead copied the top nodes once per level above them, into fresh
        // vectors: a third of the time of the top tree over the dragon's 90k clusters, most of it
        // page faults. Only a builder's first call gets here (the sequential branch above recurses
        // into sets under kParallelPrimitives alone, which never split this way), so this builder
        // holds just this node: its root.
        halves[0] = std::make_unique<Builder>(settings, prims);
        halves[1] = std::make_unique<Builder>(settings, prims);
        Builder& left = *halves[0];
        Builder& right = *halves[1];
        left.reserveFor(mid - begin);
        right.reserveFor(end - mid);
        tbb::parallel_invoke([&] { left.build(begin, mid, depth + 1, left_known, child_weight[0]); },
                             [&] { right.build(mid, end, depth + 1, right_known, child_weight[1]); });
        left_size = left.size();
        right_size = right.size();
    }

    // Room for the nodes of a build over n primitives: at most 2n - 1, or the one node of a split.
    void reserveFor(uint32_t n) { nodes.reserve(n < kParallelPrimitives ? 2 * size_t{n} : 1); }

    // Nodes of the subtree this builder built, its halves' included.
    size_t size() const { return halves[0] ? 1 + left_size + right_size : nodes.size(); }

    // Writes the subtree at out[at ..] with links as the sequential build has them: inner links
    // shifted by `at`, a split node's second child after its whole left half. The halves are
    // placed in parallel (disjoint ranges of out).
    void place(BvhNode* out, size_t at) const {
        if (!halves[0]) {
            for (size_t i = 0; i < nodes.size(); ++i) {
                BvhNode node = nodes[i];
                if (!node.isLeaf()) node.first_or_second += static_cast<uint32_t>(at);
                out[at + i] = node;
            }
            return;
        }
        BvhNode node = nodes[0];
        node.first_or_second = static_cast<uint32_t>(at + 1 + left_size);
        out[at] = node;
        tbb::parallel_invoke([&] { halves[0]->place(out, at + 1); },
                             [&] { halves[1]->place(out, at + 1 + left_size); });
    }

    // The bin of centroid coordinate c: (c - lo) * scale clamped to [0, nb - 1] in float (NaN to 0),
    // then truncated. binsOf() does the same operations lane by lane, so the partition's bins are
    // the binning's.
    // The two selects as maxss / minss (MAXSS(f, 0) is f > 0 ? f : 0, NaN included; MINSS(low,
    // last) is low < last ? low : last), which GCC had compiled to two data-dependent branches.
    static uint32_t binOf(float c, float lo, float scale, uint32_t nb) {
        const float f = (c - lo) * scale;
        const float last = float(nb - 1);
        const __m128 low = _mm_max_ss(_mm_set_ss(f), _mm_setzero_ps());
        return static_cast<uint32_t>(_mm_cvtss_f32(_mm_min_ss(low, _mm_set_ss(last))));
    }
};

}  // namespace

void buildBvh(const std::vector<Box>& boxes, const BvhSettings& settings, BvhBuild* out,
              const std::vector<uint32_t>* weights) {
    out->nodes.clear();
    out->order.clear();
    if (boxes.empty()) return;
    uint64_t total = boxes.size();
    if (weights) {
        total = 0;
        for (const uint32_t w : *weights) total += w;
    }
    if (Builder::isLeafSet(static_cast<uint32_t>(boxes.size()), total, settings)) {
        // The root is the one leaf (Builder::build's first test): no centroids, bins or scratch. Most
        // of a mesh's clusters are this small.
        BvhNode leaf;
        leaf.box = Builder::empty();
        for (const Box& b : boxes) Builder::grow(leaf.box, b);
        leaf.first_or_second = 0;
        leaf.count = static_cast<uint32_t>(boxes.size());
        out->nodes.push_back(leaf);
        out->order.resize(boxes.size());
        for (size_t i = 0; i < boxes.size(); ++i) out->order[i] = static_cast<uint32_t>(i);
        return;
    }
    // The records written once each, by all threads, into storage that is not zero-filled first (a
    // vector<Prim> was a serial fill of fresh pages the size of the input, before the serial copy).
    // A set under one grain (a cluster's tree: tens of thousands of them) is one loop on this
    // thread: two parallel_for calls per tree were 4 % of the BVH stage's instructions. A set that
    // no split builds in parallel (under kParallelPrimitives) makes no TBB call at all, so no other
    // build can run on this thread meanwhile: its records go in the thread's kept scratch (as
    // SplitScratch's), not in an allocation of their own.
    constexpr size_t kGrain = 16384;
    static_assert(kParallelPrimitives <= kGrain, "a set of the kept scratch is filled on this thread");
    UninitBuffer own_storage;
    const bool small = boxes.size() < kParallelPrimitives;
    UninitBuffer& prim_storage = small ? threadScratch().prims : own_storage;
    prim_storage.reserve(boxes.size() * sizeof(Prim), !small);
    Prim* const prims = reinterpret_cast<Prim*>(prim_storage.data());
    const auto fill = [&](size_t begin, size_t end) {
        for (size_t i = begin; i < end; ++i)
            new (&prims[i]) Prim{boxes[i], static_cast<uint32_t>(i), weights ? (*weights)[i] : 1u};
    };
    if (boxes.size() <= kGrain)
        fill(0, boxes.size());
    else
        tbb::parallel_for(tbb::blocked_range<size_t>(0, boxes.size(), kGrain),
                          [&](const tbb::blocked_range<size_t>& r) { fill(r.begin(), r.end()); });
    Builder b(settings, prims);
    b.nodes.swap(out->nodes);  // out's storage, kept from an earlier build (empty: cleared above)
    b.reserveFor(static_cast<uint32_t>(boxes.size()));
    b.build(0, static_cast<uint32_t>(boxes.size()), 0);
    resizeLarge(&out->order, boxes.size());
    const auto gather = [&](size_t begin, size_t end) {
        for (size_t i = begin; i < end; ++i) out->order[i] = prims[i].index;
    };
    if (boxes.size() <= kGrain)
        gather(0, boxes.size());
    else
        tbb::parallel_for(tbb::blocked_range<size_t>(0, boxes.size(), kGrain),
                          [&](const tbb::blocked_range<size_t>& r) { gather(r.begin(), r.end()); });
    if (b.halves[0]) {
        resizeLarge(&out->nodes, b.size());
        b.place(out->nodes.data(), 0);
    } else {
        out->nodes.swap(b.nodes);
    }
}

BvhBuild buildBvh(const std::vector<Box>& boxes, const BvhSettings& settings, const std::vector<uint32_t>* weights) {
    BvhBuild out;
    buildBvh(boxes, settings, &out, weights);
    return out;
}

}  // namespace ivm
