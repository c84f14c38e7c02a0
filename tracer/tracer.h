// The reference CPU tracer: closest-hit and any-hit queries against a parsed .ivm file.
//
// Two levels. The top level is a BVH over clusters in the mesh frame (world minus the frame's
// translation), traversed in float64 against float32 boxes rounded outward. The bottom level is one
// BVH per cluster over its triangles in the cluster's local frame, traversed in float32 like the GPU
// kernels will. A world ray is moved into a cluster's frame once per cluster visited:
//     o_local = float32(o_world - frame.translation - cluster.origin)   (the subtraction in float64)
// and each triangle is intersected from its IVM record alone (see ivm.h):
//     t = (1 - q'.o) / (q'.d),  b_k = r_k . (o + t d),  hit iff every b_k >= 0.
// Translations do not scale, so t means the same in every frame: the ray parameter of the world ray.
//
// The Tracer borrows the ivm_file's views (and so the bytes under them); they must outlive it. The
// file must have passed ivm_parse and ivm_validate(IVM_CHECK_ALL). Queries are const and thread-safe.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "bvh.h"
#include "ivm.h"

namespace ivm {

struct Ray {
    double origin[3] = {0, 0, 0};   // world coordinates
    double dir[3] = {0, 0, 1};      // need not be unit length; t is in units of |dir|
    double tnear = 0;               // hits need tnear < t < tfar
    double tfar = std::numeric_limits<double>::infinity();
};

inline constexpr uint32_t kNoHit = UINT32_MAX;

struct Hit {
    double t = std::numeric_limits<double>::infinity();  // ray parameter: hit point = origin + t dir
    float u = 0, v = 0;           // barycentric weights of vertices 1 and 2 (Embree's convention)
    float normal[3] = {0, 0, 0};  // unit geometric normal, (v1-v0)x(v2-v0) side (from q', see .cpp)
    uint32_t triangle = kNoHit;   // file slot of the triangle (TRIS/IVMR index)
    uint32_t source_triangle = kNoHit;  // TSRC[triangle]
    uint32_t cluster = kNoHit;

    bool valid() const { return triangle != kNoHit; }
};

// A world ray as every backend traces it: origin in the mesh frame (world minus the frame's
// translation) in float64, direction rounded to float32, tnear rounded to nearest and tfar rounded
// down to float32 (so a hit with t < tfar in float32 has t < tfar in float64).
struct MeshFrameRay {
    double origin[3];
    float dir[3];
    float tnear, tfar;
};
// False for a ray that hits nothing by definition: a non-finite origin or direction component, a NaN
// bound, or tnear >= tfar.
bool toMeshFrame(const Ray& ray, const double translation[3], MeshFrameRay* out);

// The unit geometric normal of a non-degenerate triangle from its record: along (v1-v0)x(v2-v0).
void geometricNormal(const ivm_file& file, uint32_t slot, float normal[3]);

// Counters of one query, for statistics; optional.
struct TraceCounters {
    uint64_t cluster_visits = 0;
    uint64_t node_visits = 0;
    uint64_t triangle_tests = 0;
};

class Tracer {
public:
    struct Settings {
        uint32_t bottom_leaf_size = 4;  // triangles per bottom-level leaf, at most
        uint32_t top_leaf_size = 1;     // clusters per top-level leaf, at most
        uint32_t bins = 16;             // SAH bins
        uint32_t threads = 0;           // bottom-level builds in parallel; 0: all cores. Same tree for any.
    };

    explicit Tracer(const ivm_file& file) : Tracer(file, Settings()) {}
    Tracer(const ivm_file& file, const Settings& settings);

    // Closest hit with tnear < t < tfar; an invalid Hit when there is none, or when the ray has a
    // non-finite origin or direction component (a zero direction hits nothing).
    Hit intersect(const Ray& ray, TraceCounters* counters = nullptr) const;
    // Whether any hit with tnear < t < tfar exists (stops at the first one found).
    bool occluded(const Ray& ray, TraceCounters* counters = nullptr) const;

    // The box of every triangle that can be hit, in world coordinates (rounded outward); false when
    // nothing can be hit (no triangles, or all degenerate).
    bool worldBounds(double lo[3], double hi[3]) const;

    const ivm_file& file() const { return file_; }
    uint32_t traceableTriangles() const { return traceable_; }
    size_t topNodeCount() const { return top_nodes_.size(); }
    size_t bottomNodeCount() const { return bottom_nodes_.size(); }

private:
    struct ClusterTree {
        uint32_t root = 0;        // index into bottom_nodes_
        uint32_t node_count = 0;  // 0: nothing to hit in this cluster
    };
    template <bool kAnyHit>
    bool trace(const Ray& ray, Hit* hit, TraceCounters* counters) const;
    template <bool kAnyHit>
    bool traceCluster(uint32_t cluster, const float o[3], const float d[3], float tnear, float* tfar, Hit* hit,
                      TraceCounters* counters) const;

    ivm_file file_;
    bool ivm12_ = true;
    uint32_t traceable_ = 0;
    std::vector<BvhNode> top_nodes_;      // boxes in the mesh frame
    std::vector<uint32_t> top_order_;     // cluster indices in top-level leaf order
    std::vector<ClusterTree> trees_;      // per cluster
    std::vector<BvhNode> bottom_nodes_;   // all clusters' trees, each contiguous; leaf `first` indexes
    std::vector<uint32_t> bottom_order_;  // triangle file slots, in leaf order (all clusters)
};

}  // namespace ivm
