// Spawn rules and the re-intersection count (self_intersection.h).
//
// The IVM rules recompute the variant's own hit point p = o + t d in the cluster frame (its ray move,
// its record, its precision) and offset it by ivmSpawnOffset (tracer/spawn_ray.h, where the bound is
// derived: p's distance from the tested plane, the record's and corners' rounding, the spawned ray's
// move back into the frame and its own N and D, grazing directions). Everything there scales with the
// cluster frame's coordinates and the primary ray's local length, not with R: the IVM's advantage, or
// (for a primary ray that starts far away and is only rounded into the frame) its weakness.
//
// The world32 rule is pbrt-v4's for its triangles: p = b0 v0 + b1 v1 + b2 v2 in float32 from the
// variant's weights and float32 corners, error gamma_7 sum |b_i v_i| per component, offset |n|.err.
#include "self_intersection.h"

#include <cmath>
#include <random>

#include "spawn_ray.h"
#include "watertight_ivm.h"

namespace ivm::accuracy {
namespace {

constexpr double kU32 = 0x1p-24, kU64 = 0x1p-53;

double gamma(int n, double u) { return n * u / (1 - n * u); }
double norm3(const double* a) { return std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]); }

template <typename T>
T dot3(const T* a, const T* b) {
    const T ab0 = a[0] * b[0], ab1 = a[1] * b[1], ab2 = a[2] * b[2];
    return (ab0 + ab1) + ab2;
}

// The IVM point and its bound, in precision T (float or double), for one record and local ray.
template <typename T>
bool ivmPoint(const TriangleInputs& tri, const T* r0, const T* r1, const T* r2, const T q[3], const double q_err[3],
              const T o[3], const T d[3], double u, double u_move, bool reorigin, const VariantHit& hit, double t_hit_local,
              SpawnPoint* sp) {
    const T qd = dot3(q, d);
    if (qd == T(0)) return false;
    const T num = T(1) - dot3(q, o);
    const T t = num / qd;
    if (double(t) != t_hit_local) return false;  // not the variant's own arithmetic
    T p[3];
    for (int k = 0; k < 3; ++k) p[k] = o[k] + t * d[k];
    (void)hit;
    IvmSpawnInputs in;
    in.u = u;
    in.u_move = u_move;
    in.closest_approach = reorigin;
    const T* rows[3] = {r0, r1, r2};
    for (int k = 0; k < 3; ++k) {
        in.q[k] = double(q[k]);
        in.q_err[k] = q_err[k];
        in.o[k] = double(o[k]);
        in.d[k] = double(d[k]);
        in.p[k] = double(p[k]);
        for (int j = 0; j < 3; ++j) in.rows[k][j] = double(rows[k][j]);
        sp->p[k] = double(p[k]);
    }
    in.num = double(num);
    in.t = double(t);
    in.vertex_err = watertightVertexError(tri.T, tri.C, tri.cluster_extent);
    in.diameter = 0;
    for (int j = 0; j < 3; ++j) {
        double e[3];
        for (int k = 0; k < 3; ++k) e[k] = double(tri.local[3 * ((j + 1) % 3) + k]) - double(tri.local[3 * j + k]);
        in.diameter = std::fmax(in.diameter, norm3(e));
    }
    in.frame = norm3(tri.T) + norm3(tri.C);
    sp->offset = ivmSpawnOffset(in);
    if (!std::isfinite(sp->offset)) return false;
    const double qn = norm3(in.q);
    for (int k = 0; k < 3; ++k) sp->n[k] = in.q[k] / qn;
    sp->local = true;
    sp->float32 = sizeof(T) == 4;
    return true;
}

bool world32Point(const TriangleInputs& tri, const VariantHit& hit, SpawnPoint* sp) {
    const float u = static_cast<float>(hit.u), v = static_cast<float>(hit.v);
    const float b[3] = {(1.0f - u) - v, u, v};
    const float* w = tri.world32;
    double err[3];
    for (int k = 0; k < 3; ++k) {
        const float x0 = b[0] * w[k], x1 = b[1] * w[3 + k], x2 = b[2] * w[6 + k];
        sp->p[k] = double((x0 + x1) + x2);
        err[k] = gamma(7, kU32) * (std::fabs(double(x0)) + std::fabs(double(x1)) + std::fabs(double(x2)));
    }
    double e1[3], e2[3];
    for (int k = 0; k < 3; ++k) {
        e1[k] = double(w[3 + k]) - double(w[k]);
        e2[k] = double(w[6 + k]) - double(w[k]);
    }
    double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    const double l = norm3(n);
    if (!(l > 0)) return false;
    sp->offset = 0;
    for (int k = 0; k < 3; ++k) {
        sp->n[k] = n[k] / l;
        sp->offset += std::fabs(sp->n[k]) * err[k];
    }
    sp->local = false;
    sp->float32 = true;
    return true;
}

}  // namespace

bool spawnPoint(Spawn rule, const TriangleInputs& tri, const StudyRay& ray, const VariantHit& hit, SpawnPoint* sp) {
    if (!hit.hit) return false;
    switch (rule) {
        case Spawn::kWorld32:
            return world32Point(tri, hit, sp);
        case Spawn::kIvmLocal:
        case Spawn::kIvmLocal9: {
            float o[3], d[3];
            clusterFrameRay(tri, ray, o, d);
            double q_err[3];
            if (rule == Spawn::kIvmLocal) {
                const float* r = tri.rec12;
                const float q[3] = {r[3], r[7], r[11]};
                for (int k = 0; k < 3; ++k) q_err[k] = 2 * kU32 * std::fabs(double(q[k]));
                return ivmPoint<float>(tri, r, r + 4, r + 8, q, q_err, o, d, kU32, kU32, false, hit, hit.t, sp);
            }
            const float* r = tri.rec9;
            float q[3];
            for (int k = 0; k < 3; ++k) {
                q[k] = (r[k] + r[3 + k]) + r[6 + k];
                q_err[k] = (2 * kU32 + gamma(2, kU32)) *
                           (std::fabs(double(r[k])) + std::fabs(double(r[3 + k])) + std::fabs(double(r[6 + k])));
            }
            return ivmPoint<float>(tri, r, r + 3, r + 6, q, q_err, o, d, kU32, kU32, false, hit, hit.t, sp);
        }
        case Spawn::kIvmReorigin: {
            float o[3], d[3];
            double t0;
            closestApproachRay(tri, ray, o, d, &t0);
            const float* r = tri.rec12;
            const float q[3] = {r[3], r[7], r[11]};
            double q_err[3];
            for (int k = 0; k < 3; ++k) q_err[k] = 2 * kU32 * std::fabs(double(q[k]));
            // The variant reports t0 + t'; recompute t' and check that sum.
            const float qd = dot3(q, d);
            if (qd == 0.0f) return false;
            const float tl = (1.0f - dot3(q, o)) / qd;
            if (t0 + double(tl) != hit.t) return false;
            return ivmPoint<float>(tri, r, r + 4, r + 8, q, q_err, o, d, kU32, kU32, true, hit, double(tl), sp);
        }
        case Spawn::kIvmLocal64: {
            double o[3], d[3];
            clusterFrameRay(tri, ray, o, d);
            const double* r = tri.rec64;
            const double q[3] = {r[3], r[7], r[11]};
            double q_err[3];
            for (int k = 0; k < 3; ++k) q_err[k] = 2 * kU64 * std::fabs(q[k]);
            return ivmPoint<double>(tri, r, r + 4, r + 8, q, q_err, o, d, kU64, 0.0, false, hit, hit.t, sp);
        }
    }
    return false;
}

void spawnOrigin(const SpawnPoint& sp, const TriangleInputs& tri, const double w[3], bool offset, double o_world[3]) {
    double x[3];
    offsetPoint(sp.p, sp.n, offset ? sp.offset : 0.0, w, sp.float32, x);
    for (int k = 0; k < 3; ++k) o_world[k] = sp.local ? (x[k] + tri.C[k]) + tri.T[k] : x[k];
}

RaySet spawnPrimaries(const TriangleSet& set, size_t count, uint64_t seed) {
    RaySet rs{"spawn_primaries", RayKind::kGeneric, {}, {}};
    std::mt19937_64 rng(seed);
    std::uniform_int_distribution<uint32_t> pick(0, static_cast<uint32_t>(set.tris.size() - 1));
    std::uniform_real_distribution<double> u01(0, 1), logd(std::log(1e-8), std::log(1e8));
    std::normal_distribution<double> g;
    for (size_t i = 0; i < count; ++i) {
        const uint32_t ti = pick(rng);
        const TriangleInputs& t = set.tris[ti];
        double b[3];
        do {
            const double s = std::sqrt(u01(rng)), r = u01(rng);
            b[0] = 1 - s;
            b[1] = s * (1 - r);
            b[2] = s * r;
        } while (std::fmin(b[0], std::fmin(b[1], b[2])) < 1e-3);
        double dir[3], l = 0;
        do {
            l = 0;
            for (int k = 0; k < 3; ++k) {
                dir[k] = g(rng);
                l += dir[k] * dir[k];
            }
        } while (l < 1e-12);
        const double rho = std::exp(logd(rng)) / std::sqrt(l);
        Query q;
        for (int k = 0; k < 3; ++k) {
            const double a = b[0] * t.world[k] + b[1] * t.world[3 + k] + b[2] * t.world[6 + k];
            q.ray.o[k] = a - rho * dir[k];
            q.ray.d[k] = a - q.ray.o[k];
        }
        q.first = static_cast<uint32_t>(rs.candidates.size());
        q.count = 1;
        rs.candidates.push_back(ti);
        rs.queries.push_back(q);
    }
    return rs;
}

SelfIntersectionResult measureSelfIntersection(const Variant& variant, const TriangleSet& set, const RaySet& primaries,
                                               const SelfIntersectionOptions& options) {
    SelfIntersectionResult res;
    res.primaries = primaries.queries.size();
    std::vector<VariantHit> first;
    variant.run(set, primaries.queries, primaries.candidates, &first);
    std::mt19937_64 rng(options.seed);
    std::normal_distribution<double> g;
    std::uniform_real_distribution<double> logl(std::log(1e-8), std::log(1e8));
    // Every spawned ray twice: [offset, raw] in consecutive queries.
    RaySet spawned{"spawned", RayKind::kGeneric, {}, {}};
    std::vector<double> tmax, offsets;
    for (size_t i = 0; i < primaries.queries.size(); ++i) {
        const Query& pq = primaries.queries[i];
        const VariantHit& h = first[pq.first];
        if (!h.hit) continue;
        ++res.hits;
        const uint32_t ti = primaries.candidates[pq.first];
        const TriangleInputs& tri = set.tris[ti];
        SpawnPoint sp;
        if (!spawnPoint(variant.spawn, tri, pq.ray, h, &sp)) {
            ++res.not_reproduced;
            continue;
        }
        offsets.push_back(sp.offset);
        sp.offset *= options.offset_scale;
        for (int j = 0; j < options.rays_per_hit; ++j) {
            double w[3], l = 0;
            do {
                l = 0;
                for (int k = 0; k < 3; ++k) {
                    w[k] = g(rng);
                    l += w[k] * w[k];
                }
            } while (l < 1e-12);
            const bool segment = j % 2 == 1;  // SpawnRayTo: a target lambda away, t < 1 - 1e-4
            const double len = (segment ? std::exp(logl(rng)) : 1.0) / std::sqrt(l);
            for (int k = 0; k < 3; ++k) w[k] *= len;
            for (const bool off : {true, false}) {
                Query q;
                spawnOrigin(sp, tri, w, off, q.ray.o);
                for (int k = 0; k < 3; ++k) q.ray.d[k] = w[k];
                q.first = static_cast<uint32_t>(spawned.candidates.size());
                q.count = 1;
                spawned.candidates.push_back(ti);
                spawned.queries.push_back(q);
                tmax.push_back(segment ? 1 - 1e-4 : INFINITY);
            }
            ++res.spawned;
        }
    }
    std::vector<VariantHit> again;
    variant.run(set, spawned.queries, spawned.candidates, &again);
    for (size_t i = 0; i < spawned.queries.size(); ++i) {
        const VariantHit& h = again[spawned.queries[i].first];
        if (!(h.hit && h.t > 0 && h.t < tmax[i])) continue;
        if (i % 2 == 0)
            ++res.self_hits;
        else
            ++res.self_hits_raw;
    }
    res.offset = summarize(std::move(offsets));
    return res;
}

}  // namespace ivm::accuracy
