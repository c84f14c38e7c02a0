#include "bvh.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ivm {
namespace {

// Beyond this depth every split halves the primitives by count, so no tree is deeper than
// kSahDepthLimit + 32 = 62 levels (with 32-bit primitive counts): wide trees collapsed from it stay
// within IVM_BVH_MAX_DEPTH (64) levels, which the file format and the traversal stacks rely on.
constexpr uint32_t kSahDepthLimit = 30;

struct Builder {
    const std::vector<Box>& boxes;
    const BvhSettings& settings;
    std::vector<float> centroids;  // 3 per primitive
    BvhBuild out;
    std::vector<Box> bin_box;
    std::vector<uint32_t> bin_count, right_count;
    std::vector<double> right_area;

    Builder(const std::vector<Box>& b, const BvhSettings& s) : boxes(b), settings(s) {}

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

    uint32_t emitLeaf(const Box& box, uint32_t begin, uint32_t end) {
        BvhNode node;
        node.box = box;
        node.first_or_second = begin;
        node.count = end - begin;
        out.nodes.push_back(node);
        return static_cast<uint32_t>(out.nodes.size() - 1);
    }

    // Splits [begin, end) of out.order in two halves by count along `axis`, ties broken by index.
    uint32_t medianSplit(uint32_t begin, uint32_t end, int axis) {
        auto first = out.order.begin() + begin, last = out.order.begin() + end;
        std::sort(first, last, [&](uint32_t a, uint32_t b) {
            const float ca = centroids[3 * a + axis], cb = centroids[3 * b + axis];
            return ca < cb || (ca == cb && a < b);
        });
        return begin + (end - begin) / 2;
    }

    void build(uint32_t begin, uint32_t end, uint32_t depth) {
        Box box = empty(), cbox = empty();
        for (uint32_t i = begin; i < end; ++i) {
            const uint32_t p = out.order[i];
            grow(box, boxes[p]);
            Box c;
            for (int k = 0; k < 3; ++k) c.lo[k] = c.hi[k] = centroids[3 * p + k];
            grow(cbox, c);
        }
        const uint32_t n = end - begin;
        if (n == 1) {
            emitLeaf(box, begin, end);
            return;
        }

        int widest = 0;
        for (int k = 1; k < 3; ++k)
            if (cbox.hi[k] - cbox.lo[k] > cbox.hi[widest] - cbox.lo[widest]) widest = k;

        // Binned SAH over every axis with some centroid extent.
        const uint32_t nb = std::max<uint32_t>(2, settings.bins);
        double best_cost = std::numeric_limits<double>::infinity();
        int best_axis = -1;
        uint32_t best_bin = 0;  // the split is between bins best_bin-1 and best_bin
        const double parent_area = halfArea(box);
        // Scratch shared by all levels: it is only used before the recursion.
        bin_box.resize(nb);
        bin_count.resize(nb);
        right_area.resize(nb);
        right_count.resize(nb);
        for (int axis = 0; axis < 3 && depth < kSahDepthLimit; ++axis) {
            const float lo = cbox.lo[axis], extent = cbox.hi[axis] - cbox.lo[axis];
            if (!(extent > 0)) continue;
            std::fill(bin_box.begin(), bin_box.end(), empty());
            std::fill(bin_count.begin(), bin_count.end(), 0u);
            const double scale = double(nb) / extent;
            for (uint32_t i = begin; i < end; ++i) {
                const uint32_t p = out.order[i];
                const uint32_t b = binOf(centroids[3 * p + axis], lo, scale, nb);
                grow(bin_box[b], boxes[p]);
                ++bin_count[b];
            }
            Box acc = empty();
            uint32_t cnt = 0;
            for (uint32_t b = nb - 1; b >= 1; --b) {
                grow(acc, bin_box[b]);
                cnt += bin_count[b];
                right_area[b] = halfArea(acc);
                right_count[b] = cnt;
            }
            acc = empty();
            cnt = 0;
            for (uint32_t b = 1; b < nb; ++b) {
                grow(acc, bin_box[b - 1]);
                cnt += bin_count[b - 1];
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
            const float lo = cbox.lo[best_axis];
            const double scale = double(nb) / (cbox.hi[best_axis] - cbox.lo[best_axis]);
            auto it = std::stable_partition(out.order.begin() + begin, out.order.begin() + end, [&](uint32_t p) {
                return binOf(centroids[3 * p + best_axis], lo, scale, nb) < best_bin;
            });
            mid = static_cast<uint32_t>(it - out.order.begin());
        } else {
            mid = medianSplit(begin, end, widest);
        }

        BvhNode node;
        node.box = box;
        const size_t self = out.nodes.size();
        out.nodes.push_back(node);
        build(begin, mid, depth + 1);
        out.nodes[self].first_or_second = static_cast<uint32_t>(out.nodes.size());
        build(mid, end, depth + 1);
    }

    static uint32_t binOf(float c, float lo, double scale, uint32_t nb) {
        const double f = (double(c) - lo) * scale;
        const uint32_t b = f <= 0 ? 0u : static_cast<uint32_t>(f);
        return std::min(b, nb - 1);
    }
};

}  // namespace

BvhBuild buildBvh(const std::vector<Box>& boxes, const BvhSettings& settings) {
    Builder b(boxes, settings);
    if (boxes.empty()) return {};
    b.centroids.resize(boxes.size() * 3);
    for (size_t i = 0; i < boxes.size(); ++i)
        for (int k = 0; k < 3; ++k) b.centroids[3 * i + k] = 0.5f * boxes[i].lo[k] + 0.5f * boxes[i].hi[k];
    b.out.order.resize(boxes.size());
    for (size_t i = 0; i < boxes.size(); ++i) b.out.order[i] = static_cast<uint32_t>(i);
    b.out.nodes.reserve(2 * boxes.size());
    b.build(0, static_cast<uint32_t>(boxes.size()), 0);
    return std::move(b.out);
}

}  // namespace ivm
