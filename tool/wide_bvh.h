// The 8-wide BVH of format/SPEC.md section 6.9 (BVHN, format 1: two levels) or 6.9.1 (format 2: one
// level), built from a file's clusters: the converter stores it (stages/build_bvh.cpp) and the tracer
// builds the same one when a file has none.
//
// Format 1: both levels are binned-SAH binary trees (bvh.h) collapsed to 8 children per node, by
// opening the largest child first, and laid out breadth-first as the format requires. Format 2: the
// same per-cluster trees, built over mesh-frame boxes, hung under the top tree's cluster leaves to
// make one binary tree, collapsed the same way (an opened child's two children take its place, so
// slots keep the binary tree's left-to-right order) and laid out breadth-first. The build also decides the order the
// format wants the triangles and clusters in: each cluster's triangles in leaf order (degenerate ones,
// which no leaf holds, last) and the clusters in the order the top level references them (clusters
// with nothing to hit last). Node links refer to that new numbering.
//
// Deterministic: per-cluster trees are built in parallel into their own slots, everything else in a
// fixed order, so any thread count gives the same bytes.
#pragma once

#include <cstdint>
#include <vector>

#include "bvh.h"
#include "ivm.h"

namespace ivm {

// The parts of a file (or of a PreparedMesh) that the build reads.
struct BvhInput {
    uint32_t cluster_count = 0;
    uint32_t triangle_count = 0;
    const ivm_cluster* clusters = nullptr;
    const uint32_t* indices = nullptr;   // 3 per triangle
    const float* positions = nullptr;    // 3 per vertex, cluster-local
    const uint8_t* triangle_flags = nullptr;
};

// Which BVHN format: two levels (format 1, SPEC 6.9: a top tree over clusters, a tree per cluster in
// its frame) or one level (format 2, SPEC 6.9.1: one tree in the mesh frame, each cluster one subtree
// of it, leaves naming their cluster).
enum class BvhLayout { kTwoLevel, kOneLevel };

struct WideBvhSettings {
    BvhLayout layout = BvhLayout::kTwoLevel;
    uint32_t max_leaf_triangles = 8;  // 1 .. IVM_BVH_MAX_LEAF_TRIANGLES
    uint32_t bins = 16;               // SAH bins per axis
    uint32_t threads = 0;             // threads of the build; 0: the caller's arena's. Same result for any.
};

struct WideBvh {
    // elements[0] is the header (read it with header()), elements[1 ..] the nodes: exactly the BVHN
    // payload, element by element.
    std::vector<ivm_bvh_node> elements;
    // New cluster j is input cluster cluster_order[j]; new triangle slot i is input triangle
    // triangle_order[i] (slots stay within their cluster's range in the new cluster order).
    std::vector<uint32_t> cluster_order;
    std::vector<uint32_t> triangle_order;

    ivm_bvh_header header() const;
};

WideBvh buildWideBvh(const BvhInput& input, const WideBvhSettings& settings = {});

// Clusters a format 2 leaf can name (its meta has 27 bits for the index); a mesh with more gets format 1.
bool oneLevelFits(uint32_t cluster_count);

// A BvhInput over a parsed file.
BvhInput bvhInputOf(const ivm_file& file);

// Format 2's collapse of a binary tree as buildWideBvh plans it (by cost, wide_bvh.cpp planNode):
// each wide node's binary node and its slots' binary nodes, left to right, in breadth-first order.
// For its test; buildWideBvh runs the same plan level by level in parallel.
struct WideNodeSlots {
    uint32_t node = 0;
    std::vector<uint32_t> slots;
};
std::vector<WideNodeSlots> collapseByCost(const BvhBuild& bin);

}  // namespace ivm
