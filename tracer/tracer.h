// The reference CPU tracer: closest-hit and any-hit queries against a parsed .ivm file.
//
// It traverses the 8-wide two-level BVH of format/SPEC.md 6.9: the file's BVHN when it has one
// (nothing is built or copied on load), else the same structure built at construction (with the
// records copied into leaf order). The top level is over clusters in the mesh frame (world minus the
// frame's translation); the bottom level is one tree per cluster over its triangles in the cluster's
// local frame. Both are traversed in float32, eight boxes per node at once. A world ray is moved into
// a cluster's frame once per cluster visited:
//     o_local = float32(o_world - frame.translation - cluster.origin)   (the subtraction in float64)
// and each triangle is intersected from its IVM record alone (see ivm.h):
//     t = (1 - q'.o) / (q'.d),  b_k = r_k . (o + t d),  hit iff every b_k >= 0.
// Translations do not scale, so t means the same in every frame: the ray parameter of the world ray.
//
// Paths: scalar, AVX2 and AVX-512 (run-time choice, Settings::path or IVM_TRACER_PATH=scalar|avx2|
// avx512 to force one). Every path gives the same hits, bit for bit (see traverse.h).
//
// The Tracer borrows the ivm_file's views (and so the bytes under them); they must outlive it. The
// file must have passed ivm_parse and ivm_validate(IVM_CHECK_ALL) (which includes IVM_CHECK_BVH, so a
// stored BVH is safe to follow). Queries are const and thread-safe.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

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

struct TraceData;
struct RawHit;
struct TracerState;
struct RayRecord;  // batch.h
struct HitRecord;

// The instruction-set paths of the traversal.
enum class TracePath { kAuto, kScalar, kAvx2, kAvx512 };
const char* tracePathName(TracePath path);  // "scalar", "avx2", "avx512" ("auto" for kAuto)
bool tracePathSupported(TracePath path);    // by this CPU (kAuto and kScalar always)

class Tracer {
public:
    struct Settings {
        uint32_t bottom_leaf_size = 8;  // triangles per leaf, at most, when building (1..16)
        uint32_t top_leaf_size = 1;     // unused: a top-level leaf is one cluster reference (kept for API)
        uint32_t bins = 16;             // SAH bins
        uint32_t threads = 0;           // per-cluster builds in parallel; 0: all cores. Same tree for any.
        bool use_file_bvh = true;       // trace the file's BVHN when it has one (else build)
        // What to build for a file without a BVHN (or with use_file_bvh false): BVHN format 2, one
        // tree in the mesh frame whose leaves name their cluster (SPEC 6.9.1), or format 1, two levels.
        bool build_one_level = true;
        TracePath path = TracePath::kAuto;  // kAuto: IVM_TRACER_PATH if set, else the widest supported
        // No ray passes between triangles that share an edge or a vertex (tracer/watertight_ivm.h): a
        // record whose weights are not all >= 0 is accepted when each is >= minus its derived error
        // bound, and the boxes grow by the rounding of the corners and of the ray. Triangles are
        // fattened by that bound (a ray through an edge may hit both; closest hit picks one).
        bool watertight = false;
        // Closest hits get their t recomputed in float64 from the triangle's stored vertices
        // (tracer/refine_t.h): t then has the float64 accuracy of the plane through those vertices
        // instead of float32's at the cluster's scale, which matters for rays that start near a
        // surface. Costs a read of the triangle's indices and vertices per hit; any-hit queries
        // report no t and are not touched.
        bool refine_t = false;
    };

    explicit Tracer(const ivm_file& file) : Tracer(file, Settings()) {}
    Tracer(const ivm_file& file, const Settings& settings);

    // Closest hit with tnear < t < tfar; an invalid Hit when there is none, or when the ray has a
    // non-finite origin or direction component (a zero direction hits nothing).
    Hit intersect(const Ray& ray, TraceCounters* counters = nullptr) const;
    // The same hit without its normal (Hit::normal stays zero), for callers that need only t, u, v
    // and the triangle (intersectBatch's HitRecord): the normal is a float64 determinant and square
    // root per hit, ~3 % of a batch of bunny primary rays (perf record).
    Hit intersectWithoutNormal(const Ray& ray, TraceCounters* counters = nullptr) const;
    // intersectBatch's work on the calling thread: hits[i] = toHitRecord(intersectWithoutNormal(
    // toRay(rays[i]))) for i < n (batch.h); returns the number of hits. The path traces a run of
    // records in one call, each set up straight from its float32 record.
    uint64_t intersectRecords(const RayRecord* rays, size_t n, HitRecord* hits) const;
    // occludedBatch's work likewise: hits[i] = toOcclusionRecord(occluded(toRay(rays[i]))); returns
    // the number occluded.
    uint64_t occludedRecords(const RayRecord* rays, size_t n, HitRecord* hits) const;
    // Whether any hit with tnear < t < tfar exists (stops at the first one found).
    bool occluded(const Ray& ray, TraceCounters* counters = nullptr) const;

    // The box of every triangle that can be hit, in world coordinates (rounded outward); false when
    // nothing can be hit (no triangles, or all degenerate).
    bool worldBounds(double lo[3], double hi[3]) const;

    const ivm_file& file() const { return file_; }
    uint32_t traceableTriangles() const { return traceable_; }
    size_t topNodeCount() const { return top_node_count_; }
    size_t bottomNodeCount() const { return node_count_ - top_node_count_; }
    bool usesFileBvh() const { return uses_file_bvh_; }
    TracePath path() const { return path_; }
    bool watertight() const { return watertight_; }
    bool refinesT() const { return refine_t_; }
    // Bytes of everything a query reads: records, BVH nodes, cluster origins (and the slot map of a
    // structure built at load).
    uint64_t tracedBytes() const;

private:
    template <bool kAnyHit>
    bool trace(const Ray& ray, Hit* hit, TraceCounters* counters) const;

    ivm_file file_;
    bool uses_file_bvh_ = false;
    bool watertight_ = false;
    bool refine_t_ = false;
    uint32_t traceable_ = 0;
    TracePath path_ = TracePath::kScalar;
    uint32_t top_node_count_ = 0, node_count_ = 0;
    float bounds_lo_[3] = {0, 0, 0}, bounds_hi_[3] = {0, 0, 0};  // mesh frame, all traceable triangles
    // What a query reads (TraceData, built once) and the arrays the Tracer owns that it points into.
    // Immutable after construction and shared by copies, so the pointers stay valid whichever Tracer
    // is copied, moved or destroyed.
    std::shared_ptr<const TracerState> state_;
    bool (*closest_)(const TraceData&, const Ray&, RawHit*, TraceCounters*) = nullptr;
    bool (*any_)(const TraceData&, const Ray&, RawHit*, TraceCounters*) = nullptr;
    void (*closest_records_)(const TraceData&, const float*, size_t, RawHit*) = nullptr;  // TraceRecordsFn
    void (*any_records_)(const TraceData&, const float*, size_t, RawHit*) = nullptr;
};

}  // namespace ivm
