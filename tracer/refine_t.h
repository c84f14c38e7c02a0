// The closest hit's t again, in float64, from the triangle's stored vertices (Tracer::Settings::
// refine_t): what a ray that starts near a surface needs.
//
// Why: the traversal computes t in float32 in the cluster's frame, from the entry point (the ray's
// closest approach to the cluster origin, traverse.h enterCluster) and the record's rounded plane,
// so its error is about 2^-24 times the cluster's size (the distances from the cluster origin to
// the entry point and to the hit), whatever t is. Moller-Trumbore in world float32 errs by about
// 2^-24 times the distance from the ray origin to the triangle instead, so for a ray that starts a
// hair off a surface of a large cluster (CAD meshes: clusters tens of units across) its t is the
// better one in relative terms, by 10x and more (docs/BENCHMARKS.md, "t refined").
//
// The plane through the stored vertices (VPOS, exact in float64) in the cluster frame:
//     n = (v1 - v0) x (v2 - v0),   t = n . (v0 - o) / (n . d),   o = o_mesh - origin_c,
// every difference of two float32 values exact in float64, so t is off by a few float64 units
// relative (more only for rays nearly parallel to the plane, where every method's t is ill-posed).
// The traversal's choice of triangle, u and v are kept; only t is replaced, and only when the new
// t is finite and still inside the ray's (tnear, tfar), so a hit never leaves its interval.
//
// Only near hits are refined (refineBelow): the float32 t's error is at most about 32 u (reach + |o|) /
// |cos| (trace_data.h's pad derivation: reach the cluster's largest |vertex|_1, u = 2^-24), so a hit
// at t >= reach / 16 is within about 3e-5 / |cos| relative already, and 1-2 % of the hits of
// scanned meshes' incoherent rays (16 % on 2CylinderEngine, whose clusters are tens of units
// across) are nearer than that. Measured (bench_embree, incoherent rays, float32 sources): relative
// error p99.99 of t 9e-5 to 4.4e-4 unrefined, 2e-6 to 7e-6 refined this way (Embree 7e-6 to 2.8e-4).
#pragma once

#include <cmath>
#include <cstdint>

#include "ivm.h"
#include "tracer.h"

namespace ivm {

inline constexpr double kRefineNearReach = 1.0 / 16;
// The world t below which a hit on a cluster of that reach (clusterBoxPad's pad[1]) is refined: the
// Tracer keeps it beside each cluster's origin (TraceData::origins).
inline double refineBelow(float reach) { return kRefineNearReach * double(reach); }

// The refined t of a hit on file slot `slot` of file cluster `cluster`, for the mesh-frame ray
// `mr` (tracer.h toMeshFrame); `t` (the traversal's) when the refinement is not inside the interval.
inline double refineHitT(const ivm_file& f, uint32_t slot, uint32_t cluster, const MeshFrameRay& mr, double t) {
    const uint32_t* tri = f.indices + 3ull * slot;
    const float* p0 = f.positions + 3ull * tri[0];
    const float* p1 = f.positions + 3ull * tri[1];
    const float* p2 = f.positions + 3ull * tri[2];
    const double* origin = f.clusters[cluster].origin;
    double e1[3], e2[3], w[3];
    for (int k = 0; k < 3; ++k) {
        e1[k] = double(p1[k]) - double(p0[k]);
        e2[k] = double(p2[k]) - double(p0[k]);
        w[k] = double(p0[k]) - (mr.origin[k] - origin[k]);
    }
    const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    const double nd = n[0] * double(mr.dir[0]) + n[1] * double(mr.dir[1]) + n[2] * double(mr.dir[2]);
    const double tr = (n[0] * w[0] + n[1] * w[1] + n[2] * w[2]) / nd;
    return std::isfinite(tr) && tr > double(mr.tnear) && tr < double(mr.tfar) ? tr : t;
}

// Ahead of refineHitT: the triangle's index triple (its vertices come once the triple is in).
// always_inline: a function of prefetches alone is "looping pure" to GCC 12, which then deletes calls
// to it whose result is unused (traverse.h prefetchPushed had none of its prefetches compiled).
__attribute__((always_inline)) inline void prefetchHitTriangle(const ivm_file& f, uint32_t slot) {
    __builtin_prefetch(f.indices + 3ull * slot);
}
__attribute__((always_inline)) inline void prefetchHitVertices(const ivm_file& f, uint32_t slot) {
    const uint32_t* tri = f.indices + 3ull * slot;
    for (int j = 0; j < 3; ++j) __builtin_prefetch(f.positions + 3ull * tri[j]);
}

}  // namespace ivm
