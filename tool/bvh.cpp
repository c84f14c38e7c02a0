#include "bvh.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <tbb/parallel_invoke.h>

namespace ivm {
namespace {

// Beyond this depth every split halves the primitives by count, so no tree is deeper than
// kSahDepthLimit + 32 = 62 levels (with 32-bit primitive counts): wide trees collapsed from it stay
// within IVM_BVH_MAX_DEPTH (64) levels, which the file format and the traversal stacks rely on.
constexpr uint32_t kSahDepthLimit = 30;

// Sets at least this large have their two halves built in parallel (a top level over tens of
// thousands of clusters); below it a task would cost more than it saves.
constexpr uint32_t kParallelPrimitives = 4096;

// Scratch of one split decision: bins and the partition's right side. One per thread, kept over
// every build that thread runs (a converter builds one tree per cluster, tens of thousands), so the
// bins are allocated once, not per tree. Safe to share between the builds a thread interleaves
// (TBB runs other tasks while parallel_invoke waits): a node uses it only between its first loop
// and its recursion, never after, and no task switch happens in between.
struct SplitScratch {
    std::vector<Box> bin_box;
    std::vector<uint32_t> bin_count, right_count;
    std::vector<double> right_area;
    std::vector<uint32_t> partition;
};

SplitScratch& threadScratch() {
    thread_local SplitScratch scratch;
    return scratch;
}

struct Builder {
    const std::vector<Box>& boxes;
    const BvhSettings& settings;
    const float* centroids;  // 3 per primitive
    uint32_t* order;         // the build's primitive order, shared: a builder owns [begin, end) of it
    std::vector<BvhNode> nodes;  // depth-first; inner links index this vector

    Builder(const std::vector<Box>& b, const BvhSettings& s, const float* c, uint32_t* o)
        : boxes(b), settings(s), centroids(c), order(o) {}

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
    static bool isLeafSet(uint32_t n, const BvhSettings& settings) {
        return n == 1 || (n <= settings.max_leaf_size && double(settings.traversal_cost) >= double(n));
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
        auto first = order + begin, last = order + end;
        std::sort(first, last, [&](uint32_t a, uint32_t b) {
            const float ca = centroids[3 * a + axis], cb = centroids[3 * b + axis];
            return ca < cb || (ca == cb && a < b);
        });
        return begin + (end - begin) / 2;
    }

    void build(uint32_t begin, uint32_t end, uint32_t depth) {
        Box box = empty(), cbox = empty();
        for (uint32_t i = begin; i < end; ++i) {
            const uint32_t p = order[i];
            grow(box, boxes[p]);
            Box c;
            for (int k = 0; k < 3; ++k) c.lo[k] = c.hi[k] = centroids[3 * p + k];
            grow(cbox, c);
        }
        const uint32_t n = end - begin;
        if (isLeafSet(n, settings)) {
            emitLeaf(box, begin, end);
            return;
        }

        int widest = 0;
        for (int k = 1; k < 3; ++k)
            if (cbox.hi[k] - cbox.lo[k] > cbox.hi[widest] - cbox.lo[widest]) widest = k;

        // Binned SAH over every axis with some centroid extent, the three axes binned in one pass
        // over the primitives (bins of axis a at a * nb).
        const uint32_t nb = std::max<uint32_t>(2, settings.bins);
        double best_cost = std::numeric_limits<double>::infinity();
        int best_axis = -1;
        uint32_t best_bin = 0;  // the split is between bins best_bin-1 and best_bin
        const double parent_area = halfArea(box);
        SplitScratch& sc = threadScratch();
        std::vector<Box>& bin_box = sc.bin_box;
        std::vector<uint32_t>& bin_count = sc.bin_count;
        std::vector<uint32_t>& right_count = sc.right_count;
        std::vector<double>& right_area = sc.right_area;
        std::vector<uint32_t>& partition_scratch = sc.partition;
        bin_box.resize(3 * nb);
        bin_count.resize(3 * nb);
        right_area.resize(nb);
        right_count.resize(nb);
        bool binned[3] = {false, false, false};
        double scale[3] = {0, 0, 0};
        for (int axis = 0; axis < 3 && depth < kSahDepthLimit; ++axis) {
            const float extent = cbox.hi[axis] - cbox.lo[axis];
            if (!(extent > 0)) continue;
            binned[axis] = true;
            scale[axis] = double(nb) / extent;
            std::fill(bin_box.begin() + axis * nb, bin_box.begin() + (axis + 1) * nb, empty());
            std::fill(bin_count.begin() + axis * nb, bin_count.begin() + (axis + 1) * nb, 0u);
        }
        if (binned[0] || binned[1] || binned[2]) {
            for (uint32_t i = begin; i < end; ++i) {
                const uint32_t p = order[i];
                for (int axis = 0; axis < 3; ++axis) {
                    if (!binned[axis]) continue;
                    const uint32_t b = axis * nb + binOf(centroids[3 * p + axis], cbox.lo[axis], scale[axis], nb);
                    grow(bin_box[b], boxes[p]);
                    ++bin_count[b];
                }
            }
        }
        for (int axis = 0; axis < 3; ++axis) {
            if (!binned[axis]) continue;
            const Box* bins = bin_box.data() + axis * nb;
            const uint32_t* counts = bin_count.data() + axis * nb;
            Box acc = empty();
            uint32_t cnt = 0;
            for (uint32_t b = nb - 1; b >= 1; --b) {
                grow(acc, bins[b]);
                cnt += counts[b];
                right_area[b] = halfArea(acc);
                right_count[b] = cnt;
            }
            acc = empty();
            cnt = 0;
            for (uint32_t b = 1; b < nb; ++b) {
                grow(acc, bins[b - 1]);
                cnt += counts[b - 1];
                if (cnt == 0 || right_count[b] == 0) continue;
                const double cost = settings.traversal_cost +
                                    (parent_area > 0 ? (halfArea(acc) * cnt + right_area[b] * right_count[b]) / parent_area
                                                     : double(n));
                if (cost < best_cost) {
                    best_cost = cost;
                    best_axis = axis;
                    best_bin = b;
                }
            }
        }

        if (n <= settings.max_leaf_size && !(best_cost < double(n))) {
            emitLeaf(box, begin, end);
            return;
        }

        uint32_t mid;
        if (best_axis >= 0) {
            // A stable partition (left side first, each side in its old order) through the kept
            // scratch array, where std::stable_partition allocates on every call.
            const float lo = cbox.lo[best_axis];
            const double sc = scale[best_axis];
            partition_scratch.resize(n);
            uint32_t left = begin, right = 0;
            for (uint32_t i = begin; i < end; ++i) {
                const uint32_t p = order[i];
                if (binOf(centroids[3 * p + best_axis], lo, sc, nb) < best_bin)
                    order[left++] = p;
                else
                    partition_scratch[right++] = p;
            }
            std::copy(partition_scratch.begin(), partition_scratch.begin() + right, order + left);
            mid = left;
        } else {
            mid = medianSplit(begin, end, widest);
        }

        BvhNode node;
        node.box = box;
        const size_t self = nodes.size();
        nodes.push_back(node);
        if (n < kParallelPrimitives) {
            build(begin, mid, depth + 1);
            nodes[self].first_or_second = static_cast<uint32_t>(nodes.size());
            build(mid, end, depth + 1);
            return;
        }
        // A large set: the two halves are built at once, each by its own builder over its own part
        // of `order`, and their nodes appended in the sequential order (left subtree, then right),
        // links shifted by where they land: the same nodes as the sequential build, node for node.
        Builder left(boxes, settings, centroids, order), right(boxes, settings, centroids, order);
        left.nodes.reserve(2 * size_t{mid - begin});
        right.nodes.reserve(2 * size_t{end - mid});
        tbb::parallel_invoke([&] { left.build(begin, mid, depth + 1); }, [&] { right.build(mid, end, depth + 1); });
        append(left.nodes);
        nodes[self].first_or_second = static_cast<uint32_t>(nodes.size());
        append(right.nodes);
    }

    void append(const std::vector<BvhNode>& sub) {
        const uint32_t base = static_cast<uint32_t>(nodes.size());
        for (BvhNode node : sub) {
            if (!node.isLeaf()) node.first_or_second += base;
            nodes.push_back(node);
        }
    }

    static uint32_t binOf(float c, float lo, double scale, uint32_t nb) {
        const double f = (double(c) - lo) * scale;
        const uint32_t b = f <= 0 ? 0u : static_cast<uint32_t>(f);
        return std::min(b, nb - 1);
    }
};

}  // namespace

BvhBuild buildBvh(const std::vector<Box>& boxes, const BvhSettings& settings) {
    if (boxes.empty()) return {};
    BvhBuild out;
    if (Builder::isLeafSet(static_cast<uint32_t>(boxes.size()), settings)) {
        // The root is the one leaf (Builder::build's first test): no centroids, bins or scratch. Most
        // of a mesh's clusters are this small.
        BvhNode leaf;
        leaf.box = Builder::empty();
        for (const Box& b : boxes) Builder::grow(leaf.box, b);
        leaf.first_or_second = 0;
        leaf.count = static_cast<uint32_t>(boxes.size());
        out.nodes.push_back(leaf);
        out.order.resize(boxes.size());
        for (size_t i = 0; i < boxes.size(); ++i) out.order[i] = static_cast<uint32_t>(i);
        return out;
    }
    std::vector<float> centroids(boxes.size() * 3);
    for (size_t i = 0; i < boxes.size(); ++i)
        for (int k = 0; k < 3; ++k) centroids[3 * i + k] = 0.5f * boxes[i].lo[k] + 0.5f * boxes[i].hi[k];
    out.order.resize(boxes.size());
    for (size_t i = 0; i < boxes.size(); ++i) out.order[i] = static_cast<uint32_t>(i);
    Builder b(boxes, settings, centroids.data(), out.order.data());
    b.nodes.reserve(2 * boxes.size());
    b.build(0, static_cast<uint32_t>(boxes.size()), 0);
    out.nodes = std::move(b.nodes);
    return out;
}

}  // namespace ivm
