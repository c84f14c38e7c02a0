#include "study.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "vec3.h"

namespace ivm::accuracy {
namespace {

// Direction from the world origin to every generated case: no coordinate axis is special.
constexpr double kAway[3] = {0.48, 0.6, -0.64};

using vec3::cross;
using vec3::dot;
using vec3::sub;

void normalize(double* a) {
    const double l = std::sqrt(dot(a, a));
    for (int k = 0; k < 3; ++k) a[k] /= l;
}
void unitNormal(const TriangleInputs& t, double n[3]) {
    double e1[3], e2[3];
    sub(t.world + 3, t.world, e1);
    sub(t.world + 6, t.world, e2);
    cross(e1, e2, n);
    normalize(n);
}
double longestEdge(const TriangleInputs& t) {
    double m = 0;
    for (int j = 0; j < 3; ++j) {
        double e[3];
        sub(t.world + 3 * ((j + 1) % 3), t.world + 3 * j, e);
        m = std::max(m, std::sqrt(dot(e, e)));
    }
    return m;
}
void randomUnit(std::mt19937_64& rng, double out[3]) {
    std::normal_distribution<double> g;
    do {
        for (int k = 0; k < 3; ++k) out[k] = g(rng);
    } while (dot(out, out) < 1e-12);
    normalize(out);
}
double logUniform(std::mt19937_64& rng, double lo, double hi) {
    std::uniform_real_distribution<double> u(std::log(lo), std::log(hi));
    return std::exp(u(rng));
}
void addQuery(RaySet* set, const double o[3], const double d[3], std::initializer_list<uint32_t> cands) {
    // A ray reaches a tracer as float32 values (`ivm trace`'s RAYS, Embree's RTCRay), so the study's
    // rays are float32 too, and the exact reference is computed on those same float inputs: an error
    // is then the method's own, not the rounding of a float64 ray that no tracer is ever given. The
    // rounded values go through float storage first (GCC 12's vectorizer was seen dropping an in-place
    // double -> float -> double rounding).
    float o32[3], d32[3];
    for (int k = 0; k < 3; ++k) {
        o32[k] = static_cast<float>(o[k]);
        d32[k] = static_cast<float>(d[k]);
    }
    Query q;
    for (int k = 0; k < 3; ++k) {
        q.ray.o[k] = o32[k];
        q.ray.d[k] = d32[k];
    }
    q.first = static_cast<uint32_t>(set->candidates.size());
    q.count = static_cast<uint32_t>(cands.size());
    set->candidates.insert(set->candidates.end(), cands);
    set->queries.push_back(q);
}

ExactPoint floatPoint(const float* f) {
    const double d[3] = {f[0], f[1], f[2]};
    return exactPoint(d);
}

}  // namespace

TriangleSet terrainAt(const Scale& scale, int cells) {
    const double R = scale.ratio * scale.size;
    const double c[3] = {R * kAway[0], R * kAway[1], R * kAway[2]};
    std::vector<double> p;
    std::vector<uint32_t> i;
    terrain(c, scale.size, cells, &p, &i);
    TriangleSet set;
    buildTriangleSet(p, i, 64, &set);
    return set;
}

TriangleSet sphereAt(const Scale& scale, int subdivisions) {
    const double R = scale.ratio * scale.size;
    const double c[3] = {R * kAway[0], R * kAway[1], R * kAway[2]};
    // An icosphere's edges are about 1.1 r / 2^subdivisions long.
    const double r = scale.size * std::ldexp(1.0, subdivisions) / 1.1;
    std::vector<double> p;
    std::vector<uint32_t> i;
    icosphere(c, r, subdivisions, &p, &i);
    TriangleSet set;
    buildTriangleSet(p, i, 64, &set);
    return set;
}

TriangleSet farSphere(int subdivisions) {
    const double c[3] = {148376, 1234, -223423};
    std::vector<double> p;
    std::vector<uint32_t> i;
    icosphere(c, 1000, subdivisions, &p, &i);
    TriangleSet set;
    buildTriangleSet(p, i, 64, &set);
    return set;
}

RaySet genericRays(const TriangleSet& set, size_t count, uint64_t seed) {
    RaySet rs{"generic", RayKind::kGeneric, {}, {}};
    std::mt19937_64 rng(seed);
    std::uniform_int_distribution<uint32_t> pick(0, static_cast<uint32_t>(set.tris.size() - 1));
    std::uniform_real_distribution<double> u01(0, 1);
    for (size_t i = 0; i < count; ++i) {
        const uint32_t ti = pick(rng);
        const TriangleInputs& t = set.tris[ti];
        double b[3];
        do {  // uniform over the triangle, kept 1e-3 away from its edges (edges have sets of their own)
            const double s = std::sqrt(u01(rng)), r = u01(rng);
            b[0] = 1 - s;
            b[1] = s * (1 - r);
            b[2] = s * r;
        } while (std::min({b[0], b[1], b[2]}) < 1e-3);
        double a[3], dir[3], o[3];
        for (int k = 0; k < 3; ++k) a[k] = b[0] * t.world[k] + b[1] * t.world[3 + k] + b[2] * t.world[6 + k];
        randomUnit(rng, dir);
        const double dist = logUniform(rng, 1.0, 100.0) * longestEdge(t);
        for (int k = 0; k < 3; ++k) o[k] = a[k] - dist * dir[k];
        addQuery(&rs, o, dir, {ti});
    }
    return rs;
}

RaySet grazingRays(const TriangleSet& set, size_t count, uint64_t seed, double tilt_lo, double tilt_hi) {
    RaySet rs{"grazing", RayKind::kGrazing, {}, {}};
    std::mt19937_64 rng(seed);
    std::uniform_int_distribution<uint32_t> pick(0, static_cast<uint32_t>(set.tris.size() - 1));
    std::uniform_real_distribution<double> u01(0, 1);
    for (size_t i = 0; i < count; ++i) {
        const uint32_t ti = pick(rng);
        const TriangleInputs& t = set.tris[ti];
        const int e = static_cast<int>(u01(rng) * 3) % 3;
        const double* a = t.world + 3 * e;
        const double* b = t.world + 3 * ((e + 1) % 3);
        const double* c = t.world + 3 * ((e + 2) % 3);
        double n[3], ab[3], out[3], ac[3];
        unitNormal(t, n);
        sub(b, a, ab);
        sub(c, a, ac);
        cross(ab, n, out);  // in the plane, perpendicular to the edge
        normalize(out);
        if (dot(out, ac) > 0)
            for (double& x : out) x = -x;  // away from the third corner
        const double lambda = 0.1 + 0.8 * u01(rng);
        const double gap = logUniform(rng, 1e-4, 1e-1) * longestEdge(t);
        double p[3];
        for (int k = 0; k < 3; ++k) p[k] = a[k] + lambda * ab[k] + gap * out[k];
        // Along the plane (a random in-plane direction), tilted out of it; the ray
        // crosses the plane only at p, which lies outside the triangle.
        double w[3], dir[3], o[3];
        randomUnit(rng, w);
        const double wn = dot(w, n);
        for (int k = 0; k < 3; ++k) w[k] -= wn * n[k];
        normalize(w);
        const double tilt = logUniform(rng, tilt_lo, tilt_hi) * (u01(rng) < 0.5 ? -1 : 1);
        for (int k = 0; k < 3; ++k) dir[k] = std::cos(tilt) * w[k] + std::sin(tilt) * n[k];
        const double dist = logUniform(rng, 1.0, 100.0) * longestEdge(t);
        for (int k = 0; k < 3; ++k) o[k] = p[k] - dist * dir[k];
        addQuery(&rs, o, dir, {ti});
    }
    return rs;
}

RaySet parallelRays(const TriangleSet& set, size_t count, uint64_t seed) {
    RaySet rs{"parallel", RayKind::kParallel, {}, {}};
    std::mt19937_64 rng(seed);
    std::uniform_int_distribution<uint32_t> pick(0, static_cast<uint32_t>(set.tris.size() - 1));
    std::uniform_real_distribution<double> u01(0, 1);
    for (size_t i = 0; i < count; ++i) {
        const uint32_t ti = pick(rng);
        const TriangleInputs& t = set.tris[ti];
        double n[3], dir[3], o[3];
        unitNormal(t, n);
        sub(t.world + 3, t.world, dir);  // an edge: parallel to the plane up to its float64 rounding
        const double h = logUniform(rng, 1e-6, 1.0) * longestEdge(t) * (u01(rng) < 0.5 ? -1 : 1);
        for (int k = 0; k < 3; ++k) o[k] = (t.world[k] + t.world[3 + k] + t.world[6 + k]) / 3 + h * n[k] - dir[k];
        addQuery(&rs, o, dir, {ti});
    }
    return rs;
}

RaySet edgeRays(const TriangleSet& set, const double inside[3], int per_edge, uint64_t seed) {
    RaySet rs{"edges", RayKind::kEdge, {}, {}};
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> lam(0.01, 0.99);
    for (const SharedEdge& e : sharedEdges(set.indices))
        for (int i = 0; i < per_edge; ++i) {
            const double l = lam(rng);
            double d[3];
            for (int k = 0; k < 3; ++k) {
                const double a = set.positions[3ull * e.a + k], b = set.positions[3ull * e.b + k];
                d[k] = (a + l * (b - a)) - inside[k];
            }
            addQuery(&rs, inside, d, {e.t0, e.t1});
        }
    return rs;
}

RaySet vertexRays(const TriangleSet& set, const double inside[3]) {
    RaySet rs{"vertices", RayKind::kVertex, {}, {}};
    const auto fans = vertexFans(set.indices, set.positions.size() / 3);
    for (size_t v = 0; v < fans.size(); ++v) {
        if (fans[v].empty()) continue;
        Query q;
        for (int k = 0; k < 3; ++k) {
            q.ray.o[k] = inside[k];
            q.ray.d[k] = set.positions[3 * v + k] - inside[k];
        }
        q.first = static_cast<uint32_t>(rs.candidates.size());
        q.count = static_cast<uint32_t>(fans[v].size());
        rs.candidates.insert(rs.candidates.end(), fans[v].begin(), fans[v].end());
        rs.queries.push_back(q);
    }
    return rs;
}

ErrorStats summarize(std::vector<double> v) {
    ErrorStats s;
    s.count = v.size();
    if (v.empty()) return s;
    std::sort(v.begin(), v.end());
    s.max = v.back();
    s.median = v[(v.size() - 1) / 2];
    // p99.9 by nearest rank: the ceil(0.999 n)-th smallest.
    const size_t rank = (999 * v.size() + 999) / 1000;
    s.p999 = v[std::min(v.size(), std::max<size_t>(rank, 1)) - 1];
    return s;
}

std::vector<ExactRefs> exactReferences(const TriangleSet& set, const RaySet& rays) {
    std::vector<ExactRefs> out(rays.queries.size());
    for (size_t i = 0; i < rays.queries.size(); ++i) {
        const Query& q = rays.queries[i];
        const TriangleInputs& t = set.tris[rays.candidates[q.first]];
        ExactRefs& r = out[i];
        r.truth = exactIntersect(exactPoint(t.world), exactPoint(t.world + 3), exactPoint(t.world + 6),
                                 exactPoint(q.ray.o), exactPoint(q.ray.d));
        float o32[3], d32[3], ol[3];
        double ol64[3], local[9];
        for (int k = 0; k < 3; ++k) {
            o32[k] = static_cast<float>(q.ray.o[k]);
            d32[k] = static_cast<float>(q.ray.d[k]);
            ol64[k] = (q.ray.o[k] - t.T[k]) - t.C[k];
            ol[k] = static_cast<float>(ol64[k]);
        }
        for (int k = 0; k < 9; ++k) local[k] = t.local[k];
        r.world32 = exactIntersect(floatPoint(t.world32), floatPoint(t.world32 + 3), floatPoint(t.world32 + 6),
                                   floatPoint(o32), floatPoint(d32));
        const double ol32[3] = {ol[0], ol[1], ol[2]}, dd32[3] = {d32[0], d32[1], d32[2]};
        const ExactPoint v0 = exactPoint(t.T, t.C, local), v1 = exactPoint(t.T, t.C, local + 3),
                         v2 = exactPoint(t.T, t.C, local + 6);
        r.local = exactIntersect(v0, v1, v2, exactPoint(t.T, t.C, ol32), exactPoint(dd32));
        r.local64 = exactIntersect(v0, v1, v2, exactPoint(t.T, t.C, ol64), exactPoint(q.ray.d));
    }
    return out;
}

int conditionBin(double cosine) {
    const double condition = cosine > 0 ? 1 / cosine : INFINITY;
    return condition < 10 ? 0 : condition < 100 ? 1 : condition < 1e3 ? 2 : 3;
}

SetResult evaluate(const Variant& variant, const TriangleSet& set, const RaySet& rays,
                   const std::vector<ExactRefs>* refs) {
    SetResult r;
    r.rays = rays.queries.size();
    std::vector<VariantHit> hits;
    variant.run(set, rays.queries, rays.candidates, &hits);
    std::vector<double> t_rel, bary, t_cos, t_own, bary_own;
    std::vector<double> t_bin[SetResult::kConditionBins], bary_bin[SetResult::kConditionBins];
    for (size_t i = 0; i < rays.queries.size(); ++i) {
        const Query& q = rays.queries[i];
        size_t n_hit = 0;
        for (uint32_t j = q.first; j < q.first + q.count; ++j) {
            if (!hits[j].hit) continue;
            ++n_hit;
            if (!std::isfinite(hits[j].t) || !std::isfinite(hits[j].u) || !std::isfinite(hits[j].v)) ++r.non_finite;
        }
        if (rays.kind == RayKind::kEdge || rays.kind == RayKind::kVertex) {
            r.expected_hits += 1;
            if (n_hit == 0) ++r.cracks;
            if (rays.kind == RayKind::kEdge && n_hit > 1) ++r.multiple_hits;
            continue;
        }
        if (!refs) continue;
        const ExactRefs& ref = (*refs)[i];
        const VariantHit& h = hits[q.first];
        if (rays.kind != RayKind::kGeneric) {
            if (h.hit && !ref.truth.hit) ++r.false_hits;
            continue;
        }
        if (ref.truth.hit) ++r.expected_hits;
        if (ref.truth.hit && !h.hit) ++r.false_misses;
        if (!ref.truth.hit && h.hit) ++r.false_hits;
        if (!(ref.truth.hit && h.hit)) continue;
        const auto baryErr = [&](const ExactHit& e) {
            return std::max({std::fabs(h.u - e.u), std::fabs(h.v - e.v), std::fabs((1 - h.u - h.v) - (1 - e.u - e.v))});
        };
        const double tr = std::fabs(h.t - ref.truth.t) / std::fabs(ref.truth.t);
        t_rel.push_back(tr);
        t_cos.push_back(tr * ref.truth.cosine);
        bary.push_back(baryErr(ref.truth));
        const int bin = conditionBin(ref.truth.cosine);
        t_bin[bin].push_back(tr);
        bary_bin[bin].push_back(bary.back());
        const ExactHit& own = variant.stored == Stored::kWorld32 ? ref.world32
                              : variant.stored == Stored::kLocal ? ref.local
                                                                 : ref.local64;
        if (own.hit) {
            t_own.push_back(std::fabs(h.t - own.t) / std::fabs(own.t));
            bary_own.push_back(baryErr(own));
        }
    }
    r.t_rel = summarize(std::move(t_rel));
    r.bary = summarize(std::move(bary));
    r.t_rel_cos = summarize(std::move(t_cos));
    r.t_rel_own = summarize(std::move(t_own));
    r.bary_own = summarize(std::move(bary_own));
    for (int b = 0; b < SetResult::kConditionBins; ++b) {
        r.t_rel_by_condition[b] = summarize(std::move(t_bin[b]));
        r.bary_by_condition[b] = summarize(std::move(bary_bin[b]));
    }
    return r;
}

}  // namespace ivm::accuracy
