// Watertight ray-triangle test from an IVM record: no ray may pass between two triangles that share an
// edge or a vertex, within a cluster or across clusters.
//
// How. The plain test (tracer.cpp) computes b_k = r_k . (o + t d) in float32 and accepts iff every
// b_k >= 0. Rounding can push a b_k of a ray through a shared edge below zero in both triangles at
// once: a crack. Here, when some b_k comes out negative, a rigorous first-order bound delta_k on
// |b_k(computed) - b_k(exact)| is evaluated (in double, on the slow path only), and the triangle is
// accepted iff every b_k >= -2 delta_k. "Exact" means: the exact ray (before it was rounded into the
// cluster's frame) against the exact source triangle (before its corners were rounded to the stored
// float32 local values). If that exact ray meets the closed source mesh, it meets some triangle with
// every exact b_k >= 0, and that triangle passes this test: watertight by construction, across cluster
// boundaries too (the two clusters' copies of a shared vertex differ only by their rounding, which the
// bound covers through `vertex_err`). The price: triangles are fattened by their error bound (a few
// ulps of the cluster's coordinates for ordinary rays, more for grazing ones), so a ray through an
// edge may report both triangles (closest hit picks one), and rays that miss by less than the bound
// hit. Both rates are measured by `ivm bench accuracy` (docs/ACCURACY.md).
//
// The bound (u = 2^-24, gamma_n = n u / (1 - n u), |x| componentwise absolute values):
//   record entries: rounded once from the exact inverse, at most 1 ulp off (compute_ivm.cpp): 2u|r|.
//   q'  (IVM12 stored: 2u|q'|; IVM9 summed: (2u + gamma_2)(|r0| + |r1| + |r2|)).
//   N = 1 - q'.o, D = q'.d with rounded inputs o, d (errors o_err, d_err):
//     eN = u|N| + (gamma_3 |q'| + q_err).|o| + (|q'| + q_err).o_err,   eD = (gamma_3 |q'| + q_err).|d| + |q'|.d_err
//   dt <= u|t| + eN/|D| + (|N| + eN) eD / (|D| (|D| - eD))          (|D| <= eD: not bounded, miss)
//   moving the corners by vertex_err moves b_k by <= |r_k|_1 vertex_err S and the plane along the ray
//   by <= |q'|_1 vertex_err S / (|D| - eD) in t, with S = sum |b_j| of the exact weights, itself
//   bounded through a fixed point (see ivmErrorBounds).
//   p = o + t d:  |p - p*| <= gamma_2(|o| + |t||d|) + o_err + |t| d_err + dt (|d| + d_err)
//   delta_k = (gamma_3 + 2u)|r_k|.|p| + (1 + 2u)|r_k|.(gamma_2(|o| + |t||d|) + o_err + |t| d_err)
//             + dt_all (|r_k . d| + (gamma_3 + 2u)|r_k|.|d| + |r_k|.d_err) + |r_k|_1 vertex_err S
// The bound is first order in u; the factor 2 covers the second-order terms and the rounding of the
// bound's own evaluation in double (relative 1e-15).
#pragma once

#include <cmath>
#include <cstdint>

namespace ivm {

// A ray in one cluster's local frame, with bounds on how far its rounded values are from the exact ray.
struct WatertightRay {
    float o[3], d[3];        // as the plain test uses them
    double o_err[3], d_err[3];  // |o - o_exact|, |d - d_exact| componentwise
    double vertex_err;       // |stored corner - exact corner| for every corner of the cluster, any axis
};

// Bound on |stored corner - exact corner| for a cluster with frame translation T, origin C and local
// coordinates no larger than `cluster_extent`: corners are stored as float32((world - T) - C), so
// half an ulp of the local value plus the two float64 subtractions.
inline double watertightVertexError(const double T[3], const double C[3], double cluster_extent) {
    double big = cluster_extent;
    for (int k = 0; k < 3; ++k) big = std::fmax(big, std::fabs(T[k]) + std::fabs(C[k]));
    return 0x1p-24 * cluster_extent + 0x1p-52 * (big + cluster_extent);
}

// The local ray for a world ray (float64) and a cluster with frame translation T, origin C and local
// coordinates no larger than `cluster_extent` in magnitude: o = float32((o_world - T) - C), d = float32(dir),
// and their error bounds (float32 rounding of each, plus the float64 subtractions).
inline WatertightRay watertightRay(const double o_world[3], const double dir[3], const double T[3], const double C[3],
                                   double cluster_extent) {
    WatertightRay r;
    for (int k = 0; k < 3; ++k) {
        const double m = o_world[k] - T[k];
        const double l = m - C[k];
        r.o[k] = static_cast<float>(l);
        r.d[k] = static_cast<float>(dir[k]);
        // float32 rounding (half an ulp <= 2^-24 |x|) of l, and the two float64 subtractions.
        r.o_err[k] = 0x1p-24 * std::fabs(static_cast<double>(r.o[k])) + 0x1p-53 * (std::fabs(m) + std::fabs(l)) +
                     0x1p-60 * std::fabs(o_world[k]);
        r.d_err[k] = 0x1p-24 * std::fabs(static_cast<double>(r.d[k]));
    }
    r.vertex_err = watertightVertexError(T, C, cluster_extent);
    return r;
}

// The tracer's cluster-frame ray (tracer/traverse.h enterCluster) with its error bounds. The exact ray
// of the watertight guarantee is o_world + t float32(dir): float32(dir) is the one direction every
// cluster sees, so d_err = 0 and no crack can open between clusters through it. o = float32(rel + t0 d)
// with rel = o_mesh - C, o_mesh = o_world - T (float64): half an ulp of o, and the four float64
// roundings (o_mesh, rel, t0 d, the sum), each at most 2^-53 of its magnitude; t0 is any number (the
// exact point o_world + t0 d is on the exact ray), so its own rounding costs nothing.
inline WatertightRay watertightClusterRay(const double o_mesh[3], const float d[3], const double C[3], double t0,
                                          const float o[3], double vertex_err) {
    WatertightRay r;
    for (int k = 0; k < 3; ++k) {
        const double rel = o_mesh[k] - C[k], step = t0 * double(d[k]);
        r.o[k] = o[k];
        r.d[k] = d[k];
        r.o_err[k] = 0x1p-24 * std::fabs(double(o[k])) +
                     0x1p-53 * (1 + 0x1p-40) *
                         (std::fabs(o_mesh[k]) + std::fabs(rel) + std::fabs(step) + std::fabs(rel + step));
        r.d_err[k] = 0;
    }
    r.vertex_err = vertex_err;
    return r;
}

struct WatertightHit {
    float t;
    float b[3];  // barycentric weights, clamped to >= 0 (they may be computed a hair below)
};

namespace watertight_detail {
inline float dot3(const float* a, const float* b) {
    const float ab0 = a[0] * b[0], ab1 = a[1] * b[1], ab2 = a[2] * b[2];
    return (ab0 + ab1) + ab2;
}
inline double absDot(const float* a, const double* b) {
    return std::fabs(double(a[0])) * b[0] + std::fabs(double(a[1])) * b[1] + std::fabs(double(a[2])) * b[2];
}
}  // namespace watertight_detail

// The plain test's quantities for one record and ray: t = num / qd, p = o + t d, b_k = r_k . p.
struct IvmEvaluation {
    float qd, num, t;
    float p[3], b[3];
};

inline IvmEvaluation evaluateIvm(const float* record, bool ivm12, const float o[3], const float d[3]) {
    using watertight_detail::dot3;
    const int stride = ivm12 ? 4 : 3;
    float q[3];
    for (int k = 0; k < 3; ++k) q[k] = ivm12 ? record[4 * k + 3] : (record[k] + record[3 + k]) + record[6 + k];
    IvmEvaluation e;
    e.qd = dot3(q, d);
    e.num = 1.0f - dot3(q, o);
    e.t = e.num / e.qd;
    for (int k = 0; k < 3; ++k) e.p[k] = o[k] + e.t * d[k];
    for (int k = 0; k < 3; ++k) e.b[k] = dot3(record + k * stride, e.p);
    return e;
}

// bound[k] >= |e.b[k] - b_k(exact ray, exact source triangle)| (the first-order bound above, doubled).
// False when it cannot be bounded: the ray is within its error of parallel to the plane, or NaN.
inline bool ivmErrorBounds(const float* record, bool ivm12, const WatertightRay& ray, const IvmEvaluation& e,
                           double bound[3]) {
    using watertight_detail::absDot;
    using watertight_detail::dot3;
    const int stride = ivm12 ? 4 : 3;
    const float* r[3] = {record, record + stride, record + 2 * stride};
    constexpr double u = 0x1p-24;
    constexpr double g2 = 2 * u / (1 - 2 * u), g3 = 3 * u / (1 - 3 * u);
    double aq[3], qerr[3], ao[3], ad[3];
    for (int k = 0; k < 3; ++k) {
        const float qk = ivm12 ? record[4 * k + 3] : (r[0][k] + r[1][k]) + r[2][k];
        aq[k] = std::fabs(double(qk));
        qerr[k] = ivm12 ? 2 * u * aq[k]
                        : (2 * u + g2) * (std::fabs(double(r[0][k])) + std::fabs(double(r[1][k])) + std::fabs(double(r[2][k])));
        ao[k] = std::fabs(double(ray.o[k]));
        ad[k] = std::fabs(double(ray.d[k]));
    }
    double qo_abs = 0, qd_abs = 0, q_oerr = 0, q_derr = 0, qerr_o = 0, qerr_d = 0, q1 = 0;
    for (int k = 0; k < 3; ++k) {
        qo_abs += aq[k] * ao[k];
        qd_abs += aq[k] * ad[k];
        q_oerr += (aq[k] + qerr[k]) * ray.o_err[k];
        q_derr += aq[k] * ray.d_err[k];
        qerr_o += qerr[k] * ao[k];
        qerr_d += qerr[k] * ad[k];
        q1 += aq[k] + qerr[k];
    }
    const double N = std::fabs(double(e.num)), D = std::fabs(double(e.qd)), T = std::fabs(double(e.t));
    const double eN = u * N + g3 * qo_abs + qerr_o + q_oerr;
    const double eD = g3 * qd_abs + qerr_d + q_derr;
    if (!(D > eD)) return false;  // within its error of parallel to the plane (or NaN): t is not bounded
    const double dt = u * T + eN / D + (N + eN) * eD / (D * (D - eD));
    const double sum_b = std::fabs(double(e.b[0])) + std::fabs(double(e.b[1])) + std::fabs(double(e.b[2]));
    if (!(sum_b == sum_b)) return false;
    double pe[3], ap[3];
    for (int k = 0; k < 3; ++k) {
        ap[k] = std::fabs(double(e.p[k]));
        pe[k] = g2 * (ao[k] + T * ad[k]) + ray.o_err[k] + T * ray.d_err[k];
    }
    double delta[3], rd[3], r1[3];
    for (int k = 0; k < 3; ++k) {
        rd[k] = std::fabs(double(dot3(r[k], ray.d))) + (g3 + 2 * u) * absDot(r[k], ad) + absDot(r[k], ray.d_err);
        r1[k] = std::fabs(double(r[k][0])) + std::fabs(double(r[k][1])) + std::fabs(double(r[k][2]));
        delta[k] = (g3 + 2 * u) * absDot(r[k], ap) + (1 + 2 * u) * absDot(r[k], pe) + dt * rd[k];
    }
    // Corner rounding. At a fixed point, b_src - b_stored = M^-1 (M - M_src) b_src exactly, so
    // |db_k| <= |r_k|_1 vertex_err S with S = sum |b_src_j|; the plane moves too, by <= |q'|_1
    // vertex_err S / (|D| - eD) in t. S itself is bounded by the fixed point S <= sum|b| + sum delta +
    // S sum A_k (A_k: the coefficient of S in k's term); no bound when sum A_k >= 1.
    double A[3], sum_a = 0;
    for (int k = 0; k < 3; ++k) {
        A[k] = r1[k] * ray.vertex_err + q1 * ray.vertex_err * rd[k] / (D - eD);
        sum_a += A[k];
    }
    if (!(sum_a < 0.5)) return false;
    const double S = (sum_b + delta[0] + delta[1] + delta[2]) / (1 - sum_a);
    for (int k = 0; k < 3; ++k) bound[k] = 2 * (delta[k] + A[k] * S);
    return true;
}

// The test. `record` is an IVM9 (9 floats) or IVM12 (12 floats) record; hits need tnear < t < tfar.
inline bool intersectWatertight(const float* record, bool ivm12, const WatertightRay& ray, float tnear, float tfar,
                                WatertightHit* hit) {
    const IvmEvaluation e = evaluateIvm(record, ivm12, ray.o, ray.d);
    if (e.qd == 0.0f) return false;
    if (!(e.t > tnear && e.t < tfar)) return false;
    if (e.b[0] >= 0.0f && e.b[1] >= 0.0f && e.b[2] >= 0.0f) {  // the fast path: plainly inside
        hit->t = e.t;
        for (int k = 0; k < 3; ++k) hit->b[k] = e.b[k];
        return true;
    }
    double bound[3];
    if (!ivmErrorBounds(record, ivm12, ray, e, bound)) return false;
    for (int k = 0; k < 3; ++k)
        if (!(double(e.b[k]) >= -bound[k])) return false;
    hit->t = e.t;
    // Clamped as b < 0 ? 0 : b (not fmax, whose choice between -0 and +0 is unspecified), so the GLSL
    // twin (gpu/shaders/watertight.glsl) gives the same bits.
    for (int k = 0; k < 3; ++k) hit->b[k] = e.b[k] < 0.0f ? 0.0f : e.b[k];
    return true;
}

}  // namespace ivm
