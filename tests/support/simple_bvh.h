// A BVHN section (format/SPEC.md 6.9, 6.9.1) built independently of the converter, for the tests of the
// tracers that read one: leaves of up to `leaf_size` consecutive triangles in file order, grouped
// eight at a time per node, level by level, in breadth-first order; boxes from the vertices, cluster
// references rounded outward as the SPEC asks. Simple, not good: the point is a valid structure
// (and, for bench_gpu, a BVHN to time the GPU's BVHN kernel on until the converter writes one).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ivm.h"

namespace ivm::test {

// The bytes of `file` with a BVHN section of format IVM_BVH_FORMAT_WIDE8 added (any BVHN it had is
// replaced), parsed and validated (IVM_CHECK_ALL) before they are returned. An empty vector, with
// `error` set, when that fails. No test framework needed: bench_gpu uses it too.
std::vector<uint8_t> withSimpleBvh(const ivm_file& file, uint32_t leaf_size = 4, std::string* error = nullptr);

// The same with a BVHN of format IVM_BVH_FORMAT_WIDE8_FLAT (format/SPEC.md 6.9.1): one tree in the
// mesh frame. Each cluster's leaves (up to `leaf_size` consecutive triangles in file order) are
// grouped eight per node into the cluster's subtree, a cluster of one leaf being that leaf alone;
// then the clusters' subtrees and lone leaves, in cluster order, are grouped eight per node up to
// one root. So nodes mix leaf and inner slots, leaves sit at several depths, and the depth-first walk
// in slot order meets the leaves in file order. Leaf boxes: origin + vertex in float64, rounded out.
std::vector<uint8_t> withSimpleFlatBvh(const ivm_file& file, uint32_t leaf_size = 4, std::string* error = nullptr);

}  // namespace ivm::test
