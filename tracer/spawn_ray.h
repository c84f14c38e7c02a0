// Rays spawned off a hit (pbrt-v4's SpawnRay): the hit point as the IVM test computes it, p = o + t d
// in the cluster's frame, moved along the plane's normal to the new direction's side by a derived
// bound on its error, and rounded away from it, so that the spawned ray cannot hit the triangle it
// left. accuracy/self_intersection.cpp measures it (zero self-hits at every R/s from 1 to 1e7,
// docs/ACCURACY.md) with the same bound.
//
// The bound (u the evaluation's unit roundoff, |.| componentwise, first order; distances in units of
// the test's plane g(x) = q'.x - 1, whose distance is g / |q'|):
//   p's distance from the tested plane:     2u |N| / |q'| + 5u (|o| + |t| |d|)
//       (N = 1 - q'.o, D = q'.d, t = N / D rounded: |g(o + t d)| <= 2u|N| + gamma_3 |q'|.(|o| + |t||d|);
//        p = o + t d rounded adds gamma_2; |q'|.|x| <= |q'| |x|)
//   the tested plane against the stored corners' plane:  q_err.|p| / |q'|   (the record's rounding)
//   the stored corners against the source corners:  sqrt(3) e_v S, S = sum |b_k| at p (watertightVertexError)
//   a grazing new direction whose q'.w comes out with the wrong sign lands at least offset / (2 gamma_3)
//       away along w: outside the triangle once offset >= 2 gamma_3 diam
// and for the spawned ray, at X = |o'| <= |p| + offset: its move into the frame (float32 rounding plus
// the float64 sums to world and back: (u_move + 2^-51) X + 2^-51 (|T| + |C|)), the sign of its own N
// (gamma_3 X), and with the closest-approach move the moved origin's rounding again, D's relative error
// over the way back (gamma_3 X) and t0 + t' rounded (u (X + |p|)). The offset is twice the sum (second-
// order terms, the bound's own float64 evaluation), solved for X = |p| + offset.
#pragma once

#include <cmath>
#include <cstdint>

#include "ivm.h"
#include "tracer.h"
#include "traverse.h"
#include "watertight_ivm.h"

namespace ivm {

struct IvmSpawnInputs {
    double u = 0x1p-24;       // unit roundoff of the test's evaluation
    double u_move = 0x1p-24;  // of the ray's rounding into the frame (0 for a float64 frame)
    bool closest_approach = true;  // the tracer moves rays to their closest approach to the cluster origin
    double q[3], q_err[3];    // the plane vector the test uses, and a bound on its rounding
    double rows[3][3];        // the record's rows r_k
    double num, t;            // N = 1 - q'.o and t as computed
    double o[3], d[3], p[3];  // the local ray as the test saw it, and p = o + t d as computed
    double vertex_err;        // watertightVertexError of the cluster
    double diameter;          // the triangle's longest edge (cluster frame)
    double frame;             // |T| + |C|
};

// The offset along the unit normal q' / |q'|; not finite when it cannot be bounded.
inline double ivmSpawnOffset(const IvmSpawnInputs& in) {
    const double u = in.u, g3 = 3 * u / (1 - 3 * u);
    const auto norm = [](const double* a) { return std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]); };
    const double qn = norm(in.q);
    if (!(qn > 0) || !std::isfinite(qn)) return INFINITY;
    const double P = norm(in.p), O = norm(in.o), L = std::fabs(in.t) * norm(in.d);
    const double e_hit = 2 * u * std::fabs(in.num) / qn + 5 * u * (O + L);
    double e_rec = 0, S = 0;
    for (int k = 0; k < 3; ++k) {
        e_rec += in.q_err[k] * std::fabs(in.p[k]);
        double b = 0, ra = 0;
        for (int j = 0; j < 3; ++j) {
            b += in.rows[k][j] * in.p[j];
            ra += std::fabs(in.rows[k][j]) * std::fabs(in.p[j]);
        }
        S += std::fabs(b) + (2 * u + 0x1p-50) * ra;  // the weights at p, their evaluation and rows' rounding
    }
    e_rec /= qn;
    const double e_vtx = std::sqrt(3.0) * in.vertex_err * S;
    const double e_graze = 2 * g3 * in.diameter * (1 + 1e-12);
    double c_x = (in.u_move + 0x1p-51) + g3, c_0 = 0x1p-51 * in.frame;
    if (in.closest_approach) {
        c_x += (in.u_move + 0x1p-51) + g3 + u;
        c_0 += 0x1p-51 * in.frame + u * P;
    }
    const double base = e_hit + e_rec + e_vtx + e_graze + c_x * P + c_0;
    if (!(2 * c_x < 0.5) || !std::isfinite(base)) return INFINITY;
    return 2 * base / (1 - 2 * c_x);
}

// Moves the local point p by `offset` along the unit normal n to w's side, each component rounded
// away from p (float32 when `float32`, else float64).
inline void offsetPoint(const double p[3], const double n[3], double offset, const double w[3], bool float32,
                        double out[3]) {
    const double side = (n[0] * w[0] + n[1] * w[1] + n[2] * w[2]) < 0 ? -1.0 : 1.0;
    for (int k = 0; k < 3; ++k) {
        const double step = side * offset * n[k];
        const double target = p[k] + step;
        if (float32) {
            float f = static_cast<float>(target);
            if (step > 0 && double(f) <= target) f = std::nextafter(f, INFINITY);
            if (step < 0 && double(f) >= target) f = std::nextafter(f, -INFINITY);
            out[k] = step == 0 ? p[k] : f;
        } else {
            out[k] = step > 0 ? std::nextafter(target, INFINITY) : step < 0 ? std::nextafter(target, -INFINITY) : target;
        }
    }
}

// A ray from `hit` (of `incoming`, traced by Tracer on `file`) towards `dir`, which the tracer will not
// report hitting the triangle it left. Recomputes the hit point with the tracer's own cluster entry
// (closest approach along the float32 direction, tracer/traverse.h) and record test. False for an
// invalid hit or one whose bound cannot be evaluated (a ray parallel to the plane).
inline bool spawnRay(const ivm_file& file, const Ray& incoming, const Hit& hit, const double dir[3], Ray* out) {
    if (!hit.valid() || hit.cluster >= file.cluster_count || hit.triangle >= file.triangle_count) return false;
    const ivm_cluster& cl = file.clusters[hit.cluster];
    const double* T = file.frame->translation;
    const double* C = cl.origin;
    const bool ivm12 = file.record_floats == 12;
    const float* r = file.records + static_cast<uint64_t>(file.record_floats) * hit.triangle;
    const int stride = ivm12 ? 4 : 3;
    // The tracer's own mesh-frame ray (toMeshFrame) and cluster entry (traverse.h), so the point is
    // the one the tracer computed. toMeshFrame, not an inline copy of its loop: inlined here, GCC 12.2
    // -O3 dropped the float32 rounding of d (d = float(dir) then double(d) in enterCluster came out as
    // dir itself), which moved the point by |d| * 1e-8 for the test's long rays (SpawnRay.
    // SpawnedRaysNeverHitTheTriangleTheyLeft, after an unrelated change to traverse.h's inlining).
    MeshFrameRay mr;
    if (!toMeshFrame(incoming, T, &mr)) return false;
    const float* d = mr.dir;
    const ClusterEntry ce = enterCluster(mr.origin, d, C);
    const float* o = ce.lr.o;
    const IvmEvaluation e = evaluateIvm(r, ivm12, o, d);
    if (e.qd == 0.0f || !std::isfinite(e.t)) return false;
    IvmSpawnInputs in;
    for (int k = 0; k < 3; ++k) {
        const float qk = ivm12 ? r[4 * k + 3] : (r[k] + r[3 + k]) + r[6 + k];
        in.q[k] = qk;
        in.q_err[k] = ivm12 ? 2 * in.u * std::fabs(double(qk))
                            : (2 * in.u + 2 * in.u / (1 - 2 * in.u)) *
                                  (std::fabs(double(r[k])) + std::fabs(double(r[3 + k])) + std::fabs(double(r[6 + k])));
        for (int j = 0; j < 3; ++j) in.rows[k][j] = r[stride * k + j];
        in.o[k] = o[k];
        in.d[k] = d[k];
        in.p[k] = e.p[k];
    }
    in.num = e.num;
    in.t = e.t;
    double extent = 0;
    for (int k = 0; k < 3; ++k) extent = std::fmax(extent, std::fmax(std::fabs(cl.bounds_min[k]), std::fabs(cl.bounds_max[k])));
    in.vertex_err = watertightVertexError(T, C, extent);
    in.diameter = 0;
    const uint32_t* tri = file.indices + 3ull * hit.triangle;
    for (int j = 0; j < 3; ++j) {
        const float* a = file.positions + 3ull * tri[j];
        const float* b = file.positions + 3ull * tri[(j + 1) % 3];
        double e2 = 0;
        for (int k = 0; k < 3; ++k) e2 += (double(b[k]) - double(a[k])) * (double(b[k]) - double(a[k]));
        in.diameter = std::fmax(in.diameter, std::sqrt(e2));
    }
    in.frame = std::sqrt(T[0] * T[0] + T[1] * T[1] + T[2] * T[2]) + std::sqrt(C[0] * C[0] + C[1] * C[1] + C[2] * C[2]);
    const double offset = ivmSpawnOffset(in);
    if (!std::isfinite(offset)) return false;
    const double qn = std::sqrt(in.q[0] * in.q[0] + in.q[1] * in.q[1] + in.q[2] * in.q[2]);
    const double n[3] = {in.q[0] / qn, in.q[1] / qn, in.q[2] / qn};
    double local[3];
    offsetPoint(in.p, n, offset, dir, true, local);
    for (int k = 0; k < 3; ++k) {
        out->origin[k] = (local[k] + C[k]) + T[k];
        out->dir[k] = dir[k];
    }
    out->tnear = 0;
    out->tfar = INFINITY;
    return true;
}

}  // namespace ivm
