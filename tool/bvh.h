// Binned-SAH binary bounding volume hierarchy over axis-aligned boxes: the one builder behind both
// levels of the 8-wide BVH (wide_bvh.h collapses its trees), clusters in the mesh frame and triangles
// in a cluster's local frame, and the converter's clusters themselves (stages/cluster.cpp).
//
// The build uses no randomness or addresses, so the same boxes always give the same tree, on any
// machine and with any number of threads: large sets have their two halves built in parallel (TBB),
// each into its own nodes, joined in the sequential build's order.
#pragma once

#include <cstdint>
#include <vector>

namespace ivm {

struct Box {
    float lo[3] = {0, 0, 0};
    float hi[3] = {0, 0, 0};
};

// Flattened in depth-first order: an inner node's first child is the next node, its second child is
// at `first_or_second`. A leaf holds `count` (> 0) primitives from `first_or_second` in
// BvhBuild::order. 32 bytes: two nodes per cache line.
struct BvhNode {
    Box box;
    uint32_t first_or_second = 0;  // leaf: first primitive; inner: index of the second child
    uint32_t count = 0;            // 0 for an inner node

    bool isLeaf() const { return count != 0; }
};

static_assert(sizeof(BvhNode) == 32, "BvhNode layout");

struct BvhSettings {
    uint32_t max_leaf_size = 4;   // leaves never weigh more (but one primitive is always a leaf)
    uint32_t bins = 16;           // SAH bins per axis
    float traversal_cost = 1.0f;  // relative to one primitive test
};

struct BvhBuild {
    std::vector<BvhNode> nodes;    // empty when there are no primitives; nodes[0] is the root
    std::vector<uint32_t> order;   // primitive indices (into the input boxes) in leaf order
};

// Builds over `boxes`; primitive i is boxes[i]. Boxes must be finite with lo <= hi.
// `weights` (optional, one per box, each >= 1): what each primitive counts for in the SAH and in
// max_leaf_size (a box standing for several triangles); without it every primitive counts 1.
BvhBuild buildBvh(const std::vector<Box>& boxes, const BvhSettings& settings = {},
                  const std::vector<uint32_t>* weights = nullptr);

// The same build into *out, reusing its arrays' storage: for many small builds in a row (one tree
// per cluster), which then allocate only when a tree is larger than any before.
void buildBvh(const std::vector<Box>& boxes, const BvhSettings& settings, BvhBuild* out,
              const std::vector<uint32_t>* weights = nullptr);

}  // namespace ivm
