// The float32 world-space peers: Moller-Trumbore (1997, no epsilons), Woop-Benthin-Wald's watertight
// test (JCGT 2013, with its float64 fallback for zero edge functions), and Baldwin-Weber's affine
// transform (JCGT 2016, the general 12-float form). Each gets float32 corners and a float32 ray.
#include <algorithm>
#include <cmath>
#include <utility>

#include "variants.h"
#include "vec3.h"

namespace ivm::accuracy {
namespace {

using vec3::cross;
using vec3::dot;
using vec3::sub;

inline void worldRay(const StudyRay& ray, float o[3], float d[3]) {
    for (int k = 0; k < 3; ++k) {
        o[k] = static_cast<float>(ray.o[k]);
        d[k] = static_cast<float>(ray.d[k]);
    }
}

}  // namespace

VariantHit mollerTrumbore(const TriangleInputs& tri, const StudyRay& ray) {
    VariantHit h;
    float o[3], d[3];
    worldRay(ray, o, d);
    const float* v0 = tri.world32;
    float e1[3], e2[3], P[3], s[3], Q[3];
    sub(tri.world32 + 3, v0, e1);
    sub(tri.world32 + 6, v0, e2);
    cross(d, e2, P);
    const float det = dot(e1, P);
    if (det == 0.0f) return h;
    const float inv = 1.0f / det;
    sub(o, v0, s);
    const float u = dot(s, P) * inv;
    if (!(u >= 0.0f && u <= 1.0f)) return h;
    cross(s, e1, Q);
    const float v = dot(d, Q) * inv;
    if (!(v >= 0.0f && u + v <= 1.0f)) return h;
    const float t = dot(e2, Q) * inv;
    if (!(t > 0.0f)) return h;
    h.hit = true;
    h.t = t;
    h.u = u;
    h.v = v;
    return h;
}

VariantHit woopBenthinWald(const TriangleInputs& tri, const StudyRay& ray) {
    VariantHit h;
    float o[3], d[3];
    worldRay(ray, o, d);
    int kz = 0;
    for (int k = 1; k < 3; ++k)
        if (std::fabs(d[k]) > std::fabs(d[kz])) kz = k;
    int kx = (kz + 1) % 3, ky = (kx + 1) % 3;
    if (d[kz] < 0.0f) std::swap(kx, ky);  // keeps the winding
    if (d[kz] == 0.0f) return h;          // zero direction
    const float Sx = d[kx] / d[kz], Sy = d[ky] / d[kz], Sz = 1.0f / d[kz];
    float A[3], B[3], C[3];
    sub(tri.world32, o, A);
    sub(tri.world32 + 3, o, B);
    sub(tri.world32 + 6, o, C);
    const float Ax = A[kx] - Sx * A[kz], Ay = A[ky] - Sy * A[kz];
    const float Bx = B[kx] - Sx * B[kz], By = B[ky] - Sy * B[kz];
    const float Cx = C[kx] - Sx * C[kz], Cy = C[ky] - Sy * C[kz];
    float U = Cx * By - Cy * Bx, V = Ax * Cy - Ay * Cx, W = Bx * Ay - By * Ax;
    if (U == 0.0f || V == 0.0f || W == 0.0f) {  // products of floats are exact in double: exact signs
        U = static_cast<float>(double(Cx) * double(By) - double(Cy) * double(Bx));
        V = static_cast<float>(double(Ax) * double(Cy) - double(Ay) * double(Cx));
        W = static_cast<float>(double(Bx) * double(Ay) - double(By) * double(Ax));
    }
    if ((U < 0.0f || V < 0.0f || W < 0.0f) && (U > 0.0f || V > 0.0f || W > 0.0f)) return h;
    const float det = U + V + W;
    if (det == 0.0f) return h;
    const float Az = Sz * A[kz], Bz = Sz * B[kz], Cz = Sz * C[kz];
    const float T = (U * Az + V * Bz) + W * Cz;
    const float inv = 1.0f / det;
    const float t = T * inv;
    if (!(t > 0.0f)) return h;
    h.hit = true;
    h.t = t;
    h.u = V * inv;
    h.v = W * inv;
    return h;
}

void baldwinWeberTransform(const float* w, float out[12]) {
    // Columns e1, e2, n of M; the transform is M^-1 (p - v0): rows m_k and offsets c_k = -m_k . v0.
    using LD = long double;
    LD e1[3], e2[3], n[3], v0[3];
    for (int k = 0; k < 3; ++k) {
        v0[k] = w[k];
        e1[k] = LD(w[3 + k]) - w[k];
        e2[k] = LD(w[6 + k]) - w[k];
    }
    n[0] = e1[1] * e2[2] - e1[2] * e2[1];
    n[1] = e1[2] * e2[0] - e1[0] * e2[2];
    n[2] = e1[0] * e2[1] - e1[1] * e2[0];
    const LD* col[3] = {e1, e2, n};
    LD c[3][3];  // rows of the inverse, times det
    for (int k = 0; k < 3; ++k) {
        const LD* a = col[(k + 1) % 3];
        const LD* b = col[(k + 2) % 3];
        c[k][0] = a[1] * b[2] - a[2] * b[1];
        c[k][1] = a[2] * b[0] - a[0] * b[2];
        c[k][2] = a[0] * b[1] - a[1] * b[0];
    }
    const LD det = e1[0] * c[0][0] + e1[1] * c[0][1] + e1[2] * c[0][2];
    std::fill(out, out + 12, 0.0f);
    if (det == 0) return;
    for (int k = 0; k < 3; ++k) {
        LD off = 0;
        for (int j = 0; j < 3; ++j) {
            out[4 * k + j] = static_cast<float>(c[k][j] / det);
            off -= c[k][j] / det * v0[j];
        }
        out[4 * k + 3] = static_cast<float>(off);
    }
}

VariantHit baldwinWeber(const TriangleInputs& tri, const StudyRay& ray) {
    VariantHit h;
    float o[3], d[3], m[12];
    worldRay(ray, o, d);
    baldwinWeberTransform(tri.world32, m);  // precomputed per triangle in a real tracer
    const float oz = dot(m + 8, o) + m[11], dz = dot(m + 8, d);
    if (dz == 0.0f) return h;
    const float t = -oz / dz;
    if (!(t > 0.0f)) return h;
    float p[3];
    for (int k = 0; k < 3; ++k) p[k] = o[k] + t * d[k];
    const float u = dot(m, p) + m[3];
    if (!(u >= 0.0f && u <= 1.0f)) return h;
    const float v = dot(m + 4, p) + m[7];
    if (!(v >= 0.0f && u + v <= 1.0f)) return h;
    h.hit = true;
    h.t = t;
    h.u = u;
    h.v = v;
    return h;
}

}  // namespace ivm::accuracy
