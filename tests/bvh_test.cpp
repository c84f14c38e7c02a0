// tool/bvh.cpp: the binned-SAH builder's weights (a primitive standing for several triangles, as the
// cluster stage's cells do).
#include <gtest/gtest.h>

#include <vector>

#include "bvh.h"

namespace ivm {
namespace {

std::vector<Box> unitBoxesAlongX(int n) {
    std::vector<Box> boxes(n);
    for (int i = 0; i < n; ++i) {
        boxes[i].lo[0] = 2.0f * i;
        boxes[i].hi[0] = 2.0f * i + 1;
        boxes[i].hi[1] = boxes[i].hi[2] = 1;
    }
    return boxes;
}

// Each leaf's weight: the sum of its primitives' weights.
std::vector<uint64_t> leafWeights(const BvhBuild& b, const std::vector<uint32_t>& weights) {
    std::vector<uint64_t> out;
    for (const BvhNode& node : b.nodes)
        if (node.isLeaf()) {
            uint64_t w = 0;
            for (uint32_t i = node.first_or_second; i < node.first_or_second + node.count; ++i) w += weights[b.order[i]];
            out.push_back(w);
        }
    return out;
}

TEST(Bvh, WeightsCountInTheLeafSize) {
    const std::vector<Box> boxes = unitBoxesAlongX(4);
    BvhSettings s;
    s.max_leaf_size = 8;
    s.traversal_cost = 8;  // a set that fits a leaf is one (bvh.cpp isLeafSet)
    // Unweighted, four primitives fit one leaf.
    const BvhBuild plain = buildBvh(boxes, s);
    ASSERT_EQ(plain.nodes.size(), 1u);
    EXPECT_EQ(plain.nodes[0].count, 4u);
    // Weighing 3 each (12 > 8), they must be split, and no leaf weighs more than 8.
    const std::vector<uint32_t> threes(4, 3);
    const BvhBuild heavy = buildBvh(boxes, s, &threes);
    EXPECT_GT(heavy.nodes.size(), 1u);
    for (const uint64_t w : leafWeights(heavy, threes)) EXPECT_LE(w, 8u);
    // A primitive heavier than a leaf is a leaf of its own; the light ones share one.
    const std::vector<uint32_t> one_heavy = {9, 1, 1, 1};
    const BvhBuild mixed = buildBvh(boxes, s, &one_heavy);
    const std::vector<uint64_t> w = leafWeights(mixed, one_heavy);
    ASSERT_EQ(w.size(), 2u);
    EXPECT_EQ(w[0] + w[1], 12u);
    EXPECT_TRUE((w[0] == 9 && w[1] == 3) || (w[0] == 3 && w[1] == 9));
    // Every leaf's box holds its primitives.
    for (const BvhNode& node : mixed.nodes)
        if (node.isLeaf())
            for (uint32_t i = node.first_or_second; i < node.first_or_second + node.count; ++i)
                for (int k = 0; k < 3; ++k) {
                    EXPECT_LE(node.box.lo[k], boxes[mixed.order[i]].lo[k]);
                    EXPECT_GE(node.box.hi[k], boxes[mixed.order[i]].hi[k]);
                }
}

}  // namespace
}  // namespace ivm
