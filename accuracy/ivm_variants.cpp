// The IVM variants: the tracer's own triangle test (tracer.cpp) on each origin mode and record form,
// the same in float64, and the watertight test (tracer/watertight_ivm.h). All written with every dot
// product in one fixed order (the build has -ffp-contract=off).
#include <cmath>

#include "variants.h"
#include "watertight_ivm.h"

namespace ivm::accuracy {
namespace {

template <typename T>
inline T dot3(const T* a, const T* b) {
    const T ab0 = a[0] * b[0], ab1 = a[1] * b[1], ab2 = a[2] * b[2];
    return (ab0 + ab1) + ab2;
}

// t = (1 - q.o) / (q.d), b_k = r_k . (o + t d): the plain test of tracer.cpp, in T.
template <typename T>
inline VariantHit ivmTest(const T* r0, const T* r1, const T* r2, const T* q, const T* o, const T* d) {
    VariantHit h;
    const T qd = dot3(q, d);
    if (qd == T(0)) return h;
    const T t = (T(1) - dot3(q, o)) / qd;
    if (!(t > T(0))) return h;
    T p[3];
    for (int k = 0; k < 3; ++k) p[k] = o[k] + t * d[k];
    const T b0 = dot3(r0, p), b1 = dot3(r1, p), b2 = dot3(r2, p);
    if (!(b0 >= T(0) && b1 >= T(0) && b2 >= T(0))) return h;
    h.hit = true;
    h.t = t;
    h.u = b1;
    h.v = b2;
    return h;
}

}  // namespace

VariantHit ivmLocal12(const TriangleInputs& tri, const StudyRay& ray) {
    float o[3], d[3];
    clusterFrameRay(tri, ray, o, d);
    const float* r = tri.rec12;
    const float q[3] = {r[3], r[7], r[11]};
    return ivmTest<float>(r, r + 4, r + 8, q, o, d);
}

void closestApproachRay(const TriangleInputs& tri, const StudyRay& ray, float o[3], float d[3], double* t0_out) {
    // Exactly the tracer's cluster entry (tracer/traverse.h enterCluster): the mesh-frame origin o - T
    // (float64, as toMeshFrame), d = float32(dir), the closest approach to the cluster origin
    // t0 = -(rel . d) / (d . d) with rel = (o - T) - C, and the local origin float32(rel + t0 d).
    double o_mesh[3];
    for (int k = 0; k < 3; ++k) {
        o_mesh[k] = ray.o[k] - tri.T[k];
        d[k] = static_cast<float>(ray.d[k]);
    }
    double rel[3], rd = 0, dd = 0;
    for (int k = 0; k < 3; ++k) {
        rel[k] = o_mesh[k] - tri.C[k];
        rd += rel[k] * double(d[k]);
        dd += double(d[k]) * double(d[k]);
    }
    double t0 = dd > 0 ? -rd / dd : 0.0;
    if (!std::isfinite(t0)) t0 = 0.0;
    for (int k = 0; k < 3; ++k) o[k] = static_cast<float>(rel[k] + t0 * double(d[k]));
    *t0_out = t0;
}

VariantHit ivmLocal12Reorigin(const TriangleInputs& tri, const StudyRay& ray) {
    // The tracer's cluster entry (closestApproachRay) and leaf test, with tnear = 0 and tfar = inf:
    // the record test, and t = t0 + t' checked in float64. (The tracer's float32 filter on t' is
    // rounded outward, so it never drops a hit this check keeps.)
    float o[3], d[3];
    double t0;
    closestApproachRay(tri, ray, o, d, &t0);
    const float* r = tri.rec12;
    const float q[3] = {r[3], r[7], r[11]};
    // The plain test with t' allowed to be negative (the hit may lie before the closest approach).
    VariantHit h;
    const float qd = dot3(q, d);
    if (qd == 0.0f) return h;
    const float t = (1.0f - dot3(q, o)) / qd;
    const double tw = t0 + double(t);
    if (!(tw > 0.0)) return h;
    float p[3];
    for (int k = 0; k < 3; ++k) p[k] = o[k] + t * d[k];
    const float b0 = dot3(r, p), b1 = dot3(r + 4, p), b2 = dot3(r + 8, p);
    if (!(b0 >= 0.0f && b1 >= 0.0f && b2 >= 0.0f)) return h;
    h.hit = true;
    h.t = tw;
    h.u = b1;
    h.v = b2;
    return h;
}

VariantHit ivmLocal9(const TriangleInputs& tri, const StudyRay& ray) {
    float o[3], d[3];
    clusterFrameRay(tri, ray, o, d);
    const float* r = tri.rec9;
    float q[3];
    for (int k = 0; k < 3; ++k) q[k] = (r[k] + r[3 + k]) + r[6 + k];
    return ivmTest<float>(r, r + 3, r + 6, q, o, d);
}

VariantHit ivmGlobal12(const TriangleInputs& tri, const StudyRay& ray) {
    float o[3], d[3];
    for (int k = 0; k < 3; ++k) {
        o[k] = static_cast<float>(ray.o[k]);
        d[k] = static_cast<float>(ray.d[k]);
    }
    const float* r = tri.grec12;
    const float q[3] = {r[3], r[7], r[11]};
    return ivmTest<float>(r, r + 4, r + 8, q, o, d);
}

VariantHit ivmDouble(const TriangleInputs& tri, const StudyRay& ray) {
    double o[3], d[3];
    clusterFrameRay(tri, ray, o, d);
    const double* r = tri.rec64;
    const double q[3] = {r[3], r[7], r[11]};
    return ivmTest<double>(r, r + 4, r + 8, q, o, d);
}

VariantHit ivmWatertight12(const TriangleInputs& tri, const StudyRay& ray) {
    // Exactly the tracer's watertight leaf test (tracer/traverse.h, Settings::watertight) with tnear = 0
    // and tfar = inf: the closest-approach cluster entry (closestApproachRay), its error bounds
    // (watertightClusterRay: the exact ray is o + t float32(dir)), the record test on the local interval
    // t' > float32(-t0) rounded down, and t = t0 + t' checked in float64. The tracer runs the plain test
    // first and intersectWatertight on its rejects; intersectWatertight's fast path is that plain test,
    // so calling it alone is the same. vertex_err is what clusterVertexError gives for the cluster.
    float o[3], d[3];
    double t0;
    closestApproachRay(tri, ray, o, d, &t0);
    const WatertightRay wr = watertightMovedRay(tri, ray, o, d, t0);
    WatertightHit wh;
    VariantHit h;
    if (!intersectWatertight(tri.rec12, true, wr, watertightLocalTnear(t0), INFINITY, &wh)) return h;
    const double tw = t0 + double(wh.t);
    if (!(tw > 0.0)) return h;
    h.hit = true;
    h.t = tw;
    h.u = wh.b[1];
    h.v = wh.b[2];
    return h;
}

WatertightRay watertightMovedRay(const TriangleInputs& tri, const StudyRay& ray, const float o[3], const float d[3],
                                 double t0) {
    double o_mesh[3];
    for (int k = 0; k < 3; ++k) o_mesh[k] = ray.o[k] - tri.T[k];  // as closestApproachRay (toMeshFrame)
    return watertightClusterRay(o_mesh, d, tri.C, t0, o, watertightVertexError(tri.T, tri.C, tri.cluster_extent));
}

float watertightLocalTnear(double t0) {
    // The tracer's tnear_l = roundDown(tnear - t0) (trace_data.h) at tnear = 0: -t0 in float32, rounded down.
    const float f = static_cast<float>(-t0);
    return double(f) > -t0 ? std::nextafter(f, -INFINITY) : f;
}

}  // namespace ivm::accuracy
