// The reference tracer against a brute-force float64 intersector on hand-built files.
#include "tracer.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>

#include <gtest/gtest.h>
#include <tbb/parallel_for.h>

#include "batch.h"
#include "convert.h"
#include "support/random_rays.h"
#include "support/simple_bvh.h"
#include "support/tracer_meshes.h"
#include "trace_data.h"
#include "writer.h"

namespace ivm {
namespace {

using test::BuildOptions;
using test::LoadedFile;
using test::RefHit;

using test::randomRays;
using test::raysAtTriangles;

struct Agreement {
    size_t rays = 0, agree_hit = 0, both_hit = 0, same_triangle = 0, edge_differences = 0;
    size_t off_edge_differences = 0;
    double max_t_rel = 0, max_uv = 0, min_normal_dot = 1;
    double max_t_rel_cos = 0;  // relative t error times |cos| of the incidence angle
    size_t t_rel_above_1e6 = 0, t_rel_above_1e5 = 0;
    double hitFraction() const { return rays ? double(agree_hit) / rays : 0; }
};

// The smallest altitude of triangle `slot` (its stored cluster-local corners, in double): twice its
// area over its longest edge.
double smallestAltitude(const ivm_file& f, uint32_t slot) {
    double p[3][3];
    for (int k = 0; k < 3; ++k)
        for (int j = 0; j < 3; ++j) p[k][j] = f.positions[3ull * f.indices[3ull * slot + k] + j];
    double e[3][3], longest = 0;
    for (int k = 0; k < 3; ++k) {
        for (int j = 0; j < 3; ++j) e[k][j] = p[(k + 1) % 3][j] - p[k][j];
        longest = std::max(longest, std::sqrt(e[k][0] * e[k][0] + e[k][1] * e[k][1] + e[k][2] * e[k][2]));
    }
    const double n[3] = {e[0][1] * e[2][2] - e[0][2] * e[2][1], e[0][2] * e[2][0] - e[0][0] * e[2][2],
                         e[0][0] * e[2][1] - e[0][1] * e[2][0]};
    return std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) / longest;
}

// Compares tracer and reference on the same rays. A different triangle counts as an edge case when
// the ray passes within `edge` (in barycentric units) of the reference triangle's border.
Agreement compare(const Tracer& tracer, const ivm_file& f, const std::vector<Ray>& rays, double edge = 1e-4) {
    Agreement a;
    for (const Ray& r : rays) {
        ++a.rays;
        const Hit h = tracer.intersect(r);
        const RefHit ref = test::referenceIntersect(f, r.origin, r.dir, r.tnear, r.tfar);
        if (h.valid() == ref.hit) ++a.agree_hit;
        if (!h.valid() || !ref.hit) continue;
        ++a.both_hit;
        if (h.triangle == ref.triangle) {
            ++a.same_triangle;
            const double rel = std::fabs(h.t - ref.t) / ref.t;
            a.max_t_rel = std::max(a.max_t_rel, rel);
            a.t_rel_above_1e6 += rel > 1e-6;
            a.t_rel_above_1e5 += rel > 1e-5;
            double cosine = 0, nd = 0;
            for (int k = 0; k < 3; ++k) {
                cosine += ref.normal[k] * r.dir[k];
                nd += h.normal[k] * ref.normal[k];
            }
            a.max_t_rel_cos = std::max(a.max_t_rel_cos, rel * std::fabs(cosine));
            a.max_uv = std::max({a.max_uv, std::fabs(h.u - ref.u), std::fabs(h.v - ref.v)});
            a.min_normal_dot = std::min(a.min_normal_dot, nd);
            continue;
        }
        // A different triangle is fine where the ray passes near an edge of either triangle (by the
        // reference's barycentrics): there the two may disagree which side of the edge it is on. "Near"
        // is 1e-4, or twice the converter's error bound estimate (TERR) of the triangle when larger.
        auto tolerance = [&](uint32_t slot) {
            return f.error_bounds ? std::max(edge, 2.0 * f.error_bounds[slot]) : edge;
        };
        double tt, tu, tv;
        test::referenceTriangle(f, h.triangle, r.origin, r.dir, &tt, &tu, &tv);
        const double m_ref = std::min({ref.u, ref.v, 1 - ref.u - ref.v});
        const double m_ours = std::min({tu, tv, 1 - tu - tv});
        // The tracer takes its barycentrics at o + t d, so its own error in t moves that point along
        // the ray by |t - tt| |d|, which shifts a barycentric by at most that over the triangle's
        // smallest altitude: at grazing incidence this exceeds the fixed tolerance (one ray of
        // far_origin/v405.off: 1.3e-4 from the edge with t off by 4e-5 relative).
        const double shift = std::fabs(h.t - tt) * std::sqrt(r.dir[0] * r.dir[0] + r.dir[1] * r.dir[1] + r.dir[2] * r.dir[2]) /
                             smallestAltitude(f, h.triangle);
        if (std::fabs(m_ref) < tolerance(ref.triangle) || std::fabs(m_ours) < tolerance(h.triangle) + shift) {
            ++a.edge_differences;
            continue;
        }
        ++a.off_edge_differences;
        if (std::getenv("IVM_TRACER_DEBUG"))
            std::printf("  off-edge: tracer slot %u t %.9g uv %.6g %.6g | ref slot %u t %.9g uv %.6g %.6g | "
                        "reference on the tracer's triangle: t %.9g uv %.6g %.6g\n",
                        h.triangle, h.t, h.u, h.v, ref.triangle, ref.t, ref.u, ref.v, tt, tu, tv);
    }
    return a;
}

void print(const char* name, const Agreement& a) {
    std::printf("[ %s ] rays %zu, hit/miss agree %.5f%%, both hit %zu, same triangle %zu, edge diffs %zu, "
                "off-edge diffs %zu, max t rel err %.3g, max uv err %.3g, min normal dot %.9f, "
                "t rel err > 1e-6: %zu, > 1e-5: %zu, max t rel err x |cos| %.3g\n",
                name, a.rays, 100.0 * a.hitFraction(), a.both_hit, a.same_triangle, a.edge_differences,
                a.off_edge_differences, a.max_t_rel, a.max_uv, a.min_normal_dot,
                a.t_rel_above_1e6, a.t_rel_above_1e5, a.max_t_rel_cos);
}

void expectAgreement(const Agreement& a) {
    EXPECT_GE(a.hitFraction(), 0.9999);
    EXPECT_LE(a.max_t_rel, 1e-5);
    EXPECT_LE(a.max_t_rel_cos, 1e-6);  // the error grows only as the ray grazes the plane
    EXPECT_EQ(a.off_edge_differences, 0u);
    // Barycentrics come from p = o + t d in float32: at grazing angles t's rounding moves p along the
    // ray by more than its own size suggests, so the largest errors are ~1e-4 on these meshes.
    EXPECT_LE(a.max_uv, 1e-3);
    EXPECT_GE(a.min_normal_dot, 1 - 1e-6);
    EXPECT_GT(a.both_hit, a.rays / 5);  // the test means something
}

const double kZero[3] = {0, 0, 0};

TEST(Tracer, SphereMatchesBruteForce) {
    auto tris = test::icosphere(4, kZero, 1.0);  // 5120 triangles
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(tris, BuildOptions{}), &lf));
    const Tracer tracer(lf.file);
    EXPECT_EQ(tracer.traceableTriangles(), 5120u);
    const Agreement a = compare(tracer, lf.file, randomRays(kZero, 1.0, 20000, 1));
    print("sphere ivm12", a);
    expectAgreement(a);
}

TEST(Tracer, CubeWithFlatClustersMatchesBruteForce) {
    const double c[3] = {0.25, -0.5, 2.0};
    auto tris = test::tessellatedCube(12, c, 0.75);  // 1728 triangles
    LoadedFile lf;
    BuildOptions opt;
    opt.cluster_triangles = 50;
    ASSERT_TRUE(test::load(test::buildMesh(tris, opt), &lf));
    const Tracer tracer(lf.file);
    EXPECT_EQ(tracer.traceableTriangles(), tris.size());
    const Agreement a = compare(tracer, lf.file, randomRays(c, 0.75 * std::sqrt(3.0), 20000, 2));
    print("cube ivm12", a);
    expectAgreement(a);
}

TEST(Tracer, FarFromOriginStaysAccurate) {
    // World coordinates around 1e5..1e6: float32 world positions would be spaced 0.06 apart there.
    auto tris = test::icosphere(4, kZero, 1.0);
    BuildOptions opt;
    opt.translation[0] = 123456.75;
    opt.translation[1] = -654321.125;
    opt.translation[2] = 987654.5;
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(tris, opt), &lf));
    const Tracer tracer(lf.file);
    const Agreement a = compare(tracer, lf.file, randomRays(opt.translation, 1.0, 20000, 3));
    print("far translation", a);
    expectAgreement(a);
}

TEST(Tracer, FarClusterOriginsStayAccurate) {
    // No translation: the cluster origins themselves carry the 1e6 offset.
    const double c[3] = {-400000.0, 750000.0, 1000000.0};
    auto tris = test::icosphere(4, c, 1.0);
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(tris, BuildOptions{}), &lf));
    const Tracer tracer(lf.file);
    const Agreement a = compare(tracer, lf.file, randomRays(c, 1.0, 20000, 4));
    print("far cluster origins", a);
    expectAgreement(a);
}

// Ray origins 1e6 away from a unit sphere near the world origin (directions float32-exact, so the
// traced ray is the reference's ray): the cluster entry moves the ray to its closest approach to the
// cluster origin before rounding it to float32 (traverse.h enterCluster), so the rounding is of a
// point about 1 from the cluster origin, not 1e6, and the same bounds as for rays from 3 radii hold.
// Rounded where it is, the local origin would be off by up to 2^-24 * 1e6 = 0.06: barycentric errors
// of about 0.3 on triangles 0.1 across (the old tracer; docs/ACCURACY.md "ray rounded where it is").
TEST(Tracer, FarRayOriginsAreAsAccurateAsNearOnes) {
    const double c[3] = {3.25, -1.5, 0.75};
    auto tris = test::icosphere(4, c, 1.0);
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(tris, BuildOptions{}), &lf));
    std::vector<Ray> rays = randomRays(c, 1.0, 5000, 41, 1e6);
    // Through a volatile: GCC 12.2 -O3 vectorises the plain `x = float(x)` loop over these rays
    // wrongly (some components come out unrounded; reproduced outside the project), so the
    // assertion below checks what the rays are.
    for (Ray& r : rays)
        for (double& x : r.dir) {
            volatile float f = static_cast<float>(x);
            x = f;
        }
    for (const Ray& r : rays)
        for (int k = 0; k < 3; ++k) ASSERT_EQ(r.dir[k], double(static_cast<float>(r.dir[k])));
    for (TracePath path : {TracePath::kScalar, TracePath::kAvx512}) {
        if (!tracePathSupported(path)) continue;
        Tracer::Settings s;
        s.path = path;
        const Tracer tracer(lf.file, s);
        const Agreement a = compare(tracer, lf.file, rays);
        print(path == TracePath::kScalar ? "far ray origins, scalar" : "far ray origins, avx512", a);
        expectAgreement(a);
    }
}

// Rays that start a hair off the surface of large clusters (a sphere of radius 40, 256 triangles a
// cluster: clusters about 20 across) and head into it: the float32 t of the cluster frame errs by
// about 2^-24 times the cluster's size, which is far more than 1e-4 of a t of 1e-4 to 1e-2, and
// Tracer::Settings::refine_t recomputes it in float64 from the triangle's vertices (refine_t.h).
// The same triangle, u and v either way; t refined to float64 accuracy by every query path.
TEST(Tracer, RefinedTIsFloat64AccurateForRaysThatStartNearASurface) {
    const double c[3] = {30.5, -20.25, 10.125};
    auto tris = test::icosphere(3, c, 40.0);
    BuildOptions opt;
    opt.cluster_triangles = 256;
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(tris, opt), &lf));
    const ivm_file& f = lf.file;
    std::mt19937_64 rng(77);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    std::vector<RayRecord> records;
    for (uint32_t cl = 0; cl < f.cluster_count; ++cl)
        for (uint32_t s = f.clusters[cl].first_triangle; s < f.clusters[cl].first_triangle + f.clusters[cl].triangle_count; ++s) {
            if (f.triangle_flags[s] & IVM_TRI_DEGENERATE) continue;
            double p[3][3], n[3], e1[3], e2[3];
            for (int j = 0; j < 3; ++j) test::worldVertex(f, cl, f.indices[3ull * s + j], p[j]);
            for (int k = 0; k < 3; ++k) {
                e1[k] = p[1][k] - p[0][k];
                e2[k] = p[2][k] - p[0][k];
            }
            n[0] = e1[1] * e2[2] - e1[2] * e2[1];
            n[1] = e1[2] * e2[0] - e1[0] * e2[2];
            n[2] = e1[0] * e2[1] - e1[1] * e2[0];
            const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
            const double a = 0.1 + 0.4 * unit(rng), b = 0.1 + 0.4 * unit(rng);
            const double h = std::pow(10.0, -4 + 2 * unit(rng));  // 1e-4 .. 1e-2 off the plane
            const double side = unit(rng) < 0.5 ? -1 : 1;          // either side
            RayRecord r;
            double d[3];
            do {  // towards the plane, at least 0.3 of the way along its normal
                for (double& x : d) x = 2 * unit(rng) - 1;
            } while ((d[0] * n[0] + d[1] * n[1] + d[2] * n[2]) * side / len > -0.3 * std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]));
            for (int k = 0; k < 3; ++k) {
                r.origin[k] = static_cast<float>((1 - a - b) * p[0][k] + a * p[1][k] + b * p[2][k] + side * h * n[k] / len);
                r.dir[k] = static_cast<float>(d[k]);
            }
            r.tmin = 0;
            r.tmax = INFINITY;
            records.push_back(r);
        }
    ASSERT_GT(records.size(), 1000u);

    Tracer::Settings refine;
    refine.refine_t = true;
    const Tracer plain(f), refined(f, refine);
    std::vector<HitRecord> batch(records.size());
    intersectBatch(refined, records.data(), records.size(), batch.data());
    size_t same = 0, plain_over_1e5 = 0;
    double plain_max = 0, refined_max = 0;
    for (size_t i = 0; i < records.size(); ++i) {
        const Ray ray = toRay(records[i]);
        const Hit hp = plain.intersect(ray), hr = refined.intersect(ray);
        const RefHit ref = test::referenceIntersect(f, ray.origin, ray.dir, ray.tnear, ray.tfar);
        ASSERT_EQ(hp.valid(), hr.valid()) << "ray " << i;
        if (!hp.valid()) continue;
        // Only t changes: the same triangle, the same weights, and the batch's record says the same.
        ASSERT_EQ(hp.triangle, hr.triangle) << "ray " << i;
        ASSERT_EQ(hp.u, hr.u);
        ASSERT_EQ(hp.v, hr.v);
        EXPECT_EQ(batch[i].t, static_cast<float>(hr.t)) << "ray " << i;
        EXPECT_EQ(batch[i].prim, hr.source_triangle) << "ray " << i;
        if (!ref.hit || ref.triangle != hr.triangle) continue;
        ++same;
        const double ep = std::fabs(hp.t - ref.t) / ref.t, er = std::fabs(hr.t - ref.t) / ref.t;
        plain_max = std::max(plain_max, ep);
        refined_max = std::max(refined_max, er);
        plain_over_1e5 += ep > 1e-5;
    }
    std::printf("[ near-surface rays ] %zu rays, %zu on the reference's triangle: max relative t error plain %.3g "
                "(%zu over 1e-5), refined %.3g\n",
                records.size(), same, plain_max, plain_over_1e5, refined_max);
    EXPECT_GT(same, records.size() * 9 / 10);
    EXPECT_GT(plain_max, 1e-4);  // what the test is about: the float32 t is not enough here
    // float64's own: o - origin rounds at |o| ~ 70, 2^-53 * 70 = 8e-15, which is 8e-11 of a t of 1e-4
    // (the reference rounds likewise in world coordinates).
    EXPECT_LE(refined_max, 1e-9);
}

TEST(Tracer, DegenerateTrianglesAreNeverHit) {
    auto tris = test::icosphere(3, kZero, 1.0);
    test::insertDegenerates(&tris, 7);
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(tris, BuildOptions{}), &lf));
    uint32_t degenerate = 0, repeated = 0, zero_area = 0;
    for (uint32_t i = 0; i < lf.file.triangle_count; ++i) {
        degenerate += (lf.file.triangle_flags[i] & IVM_TRI_DEGENERATE) != 0;
        repeated += (lf.file.triangle_flags[i] & IVM_TRI_REPEATED_INDEX) != 0;
        zero_area += (lf.file.triangle_flags[i] & IVM_TRI_ZERO_AREA) != 0;
    }
    ASSERT_GT(repeated, 50u);
    ASSERT_GT(zero_area, 20u);
    const Tracer tracer(lf.file);
    EXPECT_EQ(tracer.traceableTriangles(), lf.file.triangle_count - degenerate);

    // Random rays agree with the reference and never report a degenerate slot.
    const std::vector<Ray> rays = randomRays(kZero, 1.0, 20000, 5);
    for (const Ray& r : rays) {
        const Hit h = tracer.intersect(r);
        if (h.valid()) EXPECT_FALSE(lf.file.triangle_flags[h.triangle] & IVM_TRI_DEGENERATE) << h.triangle;
    }
    const Agreement a = compare(tracer, lf.file, rays);
    print("with degenerates", a);
    expectAgreement(a);

    // Rays aimed exactly at the corners and centroids of the degenerate triangles (mesh vertices and
    // edge points): still never a degenerate slot. Such rays pass exactly through shared vertices and
    // edges, where separately rounded records can leave cracks; they are counted, not compared.
    size_t aimed = 0, aimed_hits = 0;
    for (uint32_t c = 0; c < lf.file.cluster_count; ++c) {
        const ivm_cluster& cl = lf.file.clusters[c];
        for (uint32_t s = cl.first_triangle; s < cl.first_triangle + cl.triangle_count; ++s) {
            if (!(lf.file.triangle_flags[s] & IVM_TRI_DEGENERATE)) continue;
            double p[3][3];
            for (int j = 0; j < 3; ++j) test::worldVertex(lf.file, c, lf.file.indices[3 * s + j], p[j]);
            for (int aim = 0; aim < 2; ++aim) {
                Ray r;
                for (int k = 0; k < 3; ++k) {
                    const double target = aim == 0 ? p[0][k] : (p[0][k] + p[1][k] + p[2][k]) / 3;
                    r.origin[k] = 3 * target + 0.01 * (k + 1);
                    r.dir[k] = target - r.origin[k];
                }
                const Hit h = tracer.intersect(r);
                ++aimed;
                if (!h.valid()) continue;
                ++aimed_hits;
                EXPECT_FALSE(lf.file.triangle_flags[h.triangle] & IVM_TRI_DEGENERATE) << "hit degenerate slot " << h.triangle;
                EXPECT_FALSE(tracer.occluded(r) == false);
            }
        }
    }
    std::printf("[ degenerates ] %u degenerate of %u; %zu rays aimed at them, %zu hit a real triangle\n", degenerate,
                lf.file.triangle_count, aimed, aimed_hits);
    EXPECT_GT(aimed_hits, aimed / 2);
}

TEST(Tracer, AllDegenerateFileHasNothingToHit) {
    std::vector<test::Triangle> tris;
    for (int i = 0; i < 10; ++i) tris.push_back({0.0 + i, 0, 0, 1.0 + i, 0, 0, 0.0 + i, 0, 0});
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(tris, BuildOptions{}), &lf));
    const Tracer tracer(lf.file);
    EXPECT_EQ(tracer.traceableTriangles(), 0u);
    double lo[3], hi[3];
    EXPECT_FALSE(tracer.worldBounds(lo, hi));
    for (const Ray& r : randomRays(kZero, 5.0, 100, 6)) {
        EXPECT_FALSE(tracer.intersect(r).valid());
        EXPECT_FALSE(tracer.occluded(r));
    }
}

TEST(Tracer, EmptyFileAndBadRaysHitNothing) {
    LoadedFile empty;
    ASSERT_TRUE(test::load(test::buildMesh({}, BuildOptions{}), &empty));
    ASSERT_EQ(empty.file.triangle_count, 0u);
    const Tracer none(empty.file);
    Ray ray;
    EXPECT_FALSE(none.intersect(ray).valid());
    EXPECT_FALSE(none.occluded(ray));

    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(test::icosphere(2, kZero, 1.0), BuildOptions{}), &lf));
    const Tracer tracer(lf.file);
    ray.origin[2] = -5;
    ASSERT_TRUE(tracer.intersect(ray).valid());
    EXPECT_NEAR(tracer.intersect(ray).t, 4.0, 0.05);  // the icosphere's faces lie inside the unit sphere
    Ray nan = ray;
    nan.origin[1] = std::nan("");
    EXPECT_FALSE(tracer.intersect(nan).valid());
    EXPECT_FALSE(tracer.occluded(nan));
    Ray zero = ray;
    zero.dir[2] = 0;
    EXPECT_FALSE(tracer.intersect(zero).valid());
    Ray inf = ray;
    inf.dir[0] = INFINITY;
    EXPECT_FALSE(tracer.intersect(inf).valid());
    Ray empty_interval = ray;
    empty_interval.tnear = 10;
    empty_interval.tfar = 1;
    EXPECT_FALSE(tracer.intersect(empty_interval).valid());
}

TEST(Tracer, OcclusionAgreesWithClosestHit) {
    auto tris = test::icosphere(3, kZero, 1.0);
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(tris, BuildOptions{}), &lf));
    const Tracer tracer(lf.file);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> frac(0.2, 1.5);
    size_t checked = 0, occluded = 0, shortened_checked = 0;
    for (Ray r : randomRays(kZero, 1.0, 20000, 8)) {
        const Hit h = tracer.intersect(r);
        EXPECT_EQ(tracer.occluded(r), h.valid());
        ++checked;
        if (!h.valid()) continue;
        ++occluded;
        // Clip the ray before or after its first hit, away from it: occlusion follows the clip.
        const double f = frac(rng);
        if (std::fabs(f - 1) < 1e-3) continue;
        r.tfar = h.t * f;
        const Hit clipped = tracer.intersect(r);
        EXPECT_EQ(tracer.occluded(r), clipped.valid());
        EXPECT_EQ(clipped.valid(), f > 1);
        ++shortened_checked;
    }
    std::printf("[ occlusion ] %zu rays, %zu occluded, %zu clipped rays checked\n", checked, occluded,
                shortened_checked);
}

TEST(Tracer, TnearSkipsTheFrontToTheBackFace) {
    auto tris = test::icosphere(3, kZero, 1.0);
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(tris, BuildOptions{}), &lf));
    const Tracer tracer(lf.file);
    size_t n = 0;
    for (Ray r : randomRays(kZero, 1.0, 2000, 9)) {
        const Hit front = tracer.intersect(r);
        if (!front.valid()) continue;
        r.tnear = front.t * (1 + 1e-4);
        const Hit back = tracer.intersect(r);
        const RefHit ref = test::referenceIntersect(lf.file, r.origin, r.dir, r.tnear, r.tfar);
        EXPECT_EQ(back.valid(), ref.hit);
        if (!back.valid() || !ref.hit) continue;
        ++n;
        EXPECT_NEAR(back.t, ref.t, 1e-5 * ref.t);
        double nd = 0;
        for (int k = 0; k < 3; ++k) nd += back.normal[k] * r.dir[k];
        EXPECT_GT(nd, 0) << "the back face's outward normal points along the ray";
    }
    EXPECT_GT(n, 100u);
}

TEST(Tracer, Ivm9AndIvm12GiveTheSameHits) {
    auto tris = test::icosphere(4, kZero, 1.0);
    BuildOptions o9, o12;
    o9.record_format = IVM_RECORD_IVM9;
    o12.record_format = IVM_RECORD_IVM12;
    LoadedFile f9, f12;
    ASSERT_TRUE(test::load(test::buildMesh(tris, o9), &f9));
    ASSERT_TRUE(test::load(test::buildMesh(tris, o12), &f12));
    ASSERT_EQ(f9.file.record_format, IVM_RECORD_IVM9);
    const Tracer t9(f9.file), t12(f12.file);
    size_t agree = 0, same = 0, both = 0, n = 0, off_edge = 0;
    double max_t = 0, max_t_cos = 0;
    for (const Ray& r : randomRays(kZero, 1.0, 50000, 10)) {
        ++n;
        const Hit a = t9.intersect(r), b = t12.intersect(r);
        agree += a.valid() == b.valid();
        if (!a.valid() || !b.valid()) continue;
        ++both;
        const double rel = std::fabs(a.t - b.t) / b.t;
        double cosine = 0;
        for (int k = 0; k < 3; ++k) cosine += b.normal[k] * r.dir[k];
        max_t = std::max(max_t, rel);
        max_t_cos = std::max(max_t_cos, rel * std::fabs(cosine));
        if (a.triangle == b.triangle) {
            ++same;
        } else {
            const float m = std::min({b.u, b.v, 1 - b.u - b.v});
            if (m >= 1e-4f) ++off_edge;
        }
    }
    std::printf("[ ivm9 vs ivm12 ] rays %zu, agree %.5f%%, both hit %zu, same triangle %zu, off-edge diffs %zu, "
                "max t rel diff %.3g, max t rel diff x |cos| %.3g\n", n, 100.0 * agree / n, both, same, off_edge, max_t,
                max_t_cos);
    EXPECT_GE(double(agree) / n, 0.9999);
    EXPECT_EQ(off_edge, 0u);
    // Each is within 1e-5 of the exact t (below); against each other twice that.
    EXPECT_LE(max_t, 2e-5);
    EXPECT_LE(max_t_cos, 2e-6);
    // The IVM9 file is the IVM12 file minus q': also check against the reference directly.
    const Agreement a9 = compare(t9, f9.file, randomRays(kZero, 1.0, 10000, 11));
    print("sphere ivm9", a9);
    expectAgreement(a9);
}

TEST(Tracer, ReportsSourceTriangleAndSlot) {
    auto tris = test::icosphere(2, kZero, 1.0);
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(tris, BuildOptions{}), &lf));
    const Tracer tracer(lf.file);
    size_t n = 0;
    for (const Ray& r : randomRays(kZero, 1.0, 500, 12)) {
        const Hit h = tracer.intersect(r);
        if (!h.valid()) continue;
        ++n;
        EXPECT_EQ(h.source_triangle, lf.file.source_triangles[h.triangle]);
        EXPECT_EQ(h.source_triangle, lf.file.triangle_count - 1 - h.triangle);  // buildMesh numbers in reverse
        const ivm_cluster& cl = lf.file.clusters[h.cluster];
        EXPECT_GE(h.triangle, cl.first_triangle);
        EXPECT_LT(h.triangle, cl.first_triangle + cl.triangle_count);
        // The hit point from (u, v) is the hit point from t.
        double p[3][3];
        for (int j = 0; j < 3; ++j) test::worldVertex(lf.file, h.cluster, lf.file.indices[3 * h.triangle + j], p[j]);
        for (int k = 0; k < 3; ++k) {
            const double from_uv = (1 - h.u - h.v) * p[0][k] + h.u * p[1][k] + h.v * p[2][k];
            EXPECT_NEAR(from_uv, r.origin[k] + h.t * r.dir[k], 1e-5);
        }
    }
    EXPECT_GT(n, 100u);
}

TEST(Tracer, BuildAndQueriesAreDeterministicAndThreadSafe) {
    auto tris = test::icosphere(4, kZero, 1.0);
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(tris, BuildOptions{}), &lf));
    Tracer::Settings one, two;
    one.threads = 1;
    two.threads = 2;
    const Tracer a(lf.file, one), b(lf.file, two);
    EXPECT_EQ(a.topNodeCount(), b.topNodeCount());
    EXPECT_EQ(a.bottomNodeCount(), b.bottomNodeCount());
    const std::vector<Ray> rays = randomRays(kZero, 1.0, 20000, 13);
    std::vector<Hit> serial(rays.size()), parallel(rays.size());
    for (size_t i = 0; i < rays.size(); ++i) serial[i] = a.intersect(rays[i]);
    tbb::parallel_for(size_t(0), rays.size(), [&](size_t i) { parallel[i] = b.intersect(rays[i]); });
    for (size_t i = 0; i < rays.size(); ++i) {
        ASSERT_EQ(serial[i].triangle, parallel[i].triangle) << i;
        ASSERT_EQ(serial[i].t, parallel[i].t) << i;
        ASSERT_EQ(serial[i].u, parallel[i].u) << i;
    }
}

// A mesh file through the converter's real stages (importMesh + prepareMesh), loaded.
void convertAndLoad(const std::string& path, uint32_t record_format, LoadedFile* lf) {
    SourceMesh source;
    std::string error;
    ASSERT_TRUE(importMesh(path, &source, &error)) << error;
    ConvertSettings settings;
    settings.record_format = record_format;
    PreparedMesh prepared;
    ConvertStats stats;
    ASSERT_TRUE(prepareMesh(source, settings, &prepared, &stats, &error)) << error;
    ASSERT_TRUE(test::load(prepared, lf));
}

// Every instruction-set path, on the converter's stored BVH (format 2) and on the one built at load
// (format 2, and format 1), gives the same hits bit for bit as the scalar path on the stored BVH
// (traverse.h explains why they must); on format 1 the same as the scalar path on format 1 (its
// triangle may differ from format 2's where two triangles give the same t).
void pathsAgree(uint32_t record_format, bool watertight = false) {
    LoadedFile lf;
    convertAndLoad(std::string(IVM_SOURCE_DIR) + "/samples/knot.obj", record_format, &lf);
    if (::testing::Test::HasFatalFailure()) return;
    ASSERT_NE(lf.file.bvh, nullptr);
    Tracer::Settings ref_settings;
    ref_settings.path = TracePath::kScalar;
    ref_settings.watertight = watertight;
    const Tracer ref(lf.file, ref_settings);
    ASSERT_TRUE(ref.usesFileBvh());
    ASSERT_EQ(ref.path(), TracePath::kScalar);
    double lo[3], hi[3], c[3], radius = 0;
    ASSERT_TRUE(ref.worldBounds(lo, hi));
    test::boxSphere(lo, hi, c, &radius);
    std::vector<Ray> rays = randomRays(c, radius, 20000, 5);
    const std::vector<Ray> aimed = raysAtTriangles(lf.file, c, radius, 20000, 6);
    rays.insert(rays.end(), aimed.begin(), aimed.end());
    std::vector<Hit> expected(rays.size()), expected_two(rays.size());
    size_t hits = 0;
    for (size_t i = 0; i < rays.size(); ++i) hits += (expected[i] = ref.intersect(rays[i])).valid();
    EXPECT_GT(hits, rays.size() / 2);  // random rays miss about half the time, aimed ones nearly never
    Tracer::Settings two_settings = ref_settings;
    two_settings.use_file_bvh = false;
    two_settings.build_one_level = false;
    const Tracer ref_two(lf.file, two_settings);
    for (size_t i = 0; i < rays.size(); ++i) expected_two[i] = ref_two.intersect(rays[i]);
    int compared = 0;
    for (TracePath path : {TracePath::kScalar, TracePath::kAvx2, TracePath::kAvx512}) {
        if (!tracePathSupported(path)) continue;
        for (int variant = 0; variant < 3; ++variant) {  // stored, built one-level, built two-level
            const bool stored = variant == 0, one_level = variant != 2;
            Tracer::Settings s;
            s.path = path;
            s.use_file_bvh = stored;
            s.build_one_level = one_level;
            s.watertight = watertight;
            const Tracer t(lf.file, s);
            ASSERT_EQ(t.path(), path);
            ASSERT_EQ(t.usesFileBvh(), stored);
            ++compared;
            const std::vector<Hit>& expected = one_level ? expected : expected_two;
            for (size_t i = 0; i < rays.size(); ++i) {
                const Hit h = t.intersect(rays[i]);
                const std::string where = std::string(tracePathName(path)) +
                                          (stored ? " stored" : one_level ? " built one-level" : " built two-level") +
                                          ", ray " + std::to_string(i);
                ASSERT_EQ(h.triangle, expected[i].triangle) << where;
                ASSERT_EQ(h.cluster, expected[i].cluster) << where;
                if (!h.valid()) continue;
                ASSERT_EQ(std::memcmp(&h.t, &expected[i].t, sizeof h.t), 0) << where;
                ASSERT_EQ(std::memcmp(&h.u, &expected[i].u, sizeof h.u), 0) << where;
                ASSERT_EQ(std::memcmp(&h.v, &expected[i].v, sizeof h.v), 0) << where;
                ASSERT_EQ(t.occluded(rays[i]), true) << where;
            }
        }
    }
    std::printf("[ paths ] %d tracers compared on %zu rays\n", compared, rays.size());
}

TEST(TracerPaths, AllPathsAndBothBvhsGiveTheSameHitsIvm12) { pathsAgree(IVM_RECORD_IVM12); }
TEST(TracerPaths, AllPathsAndBothBvhsGiveTheSameHitsIvm9) { pathsAgree(IVM_RECORD_IVM9); }
// Watertight mode: the re-test of the plain test's rejects is shared scalar code after each path's leaf.
TEST(TracerPaths, WatertightAllPathsAndBothBvhsGiveTheSameHitsIvm12) { pathsAgree(IVM_RECORD_IVM12, true); }
TEST(TracerPaths, WatertightAllPathsAndBothBvhsGiveTheSameHitsIvm9) { pathsAgree(IVM_RECORD_IVM9, true); }

// The probes of the paths this CPU has (trace_data.h PathProbe), the scalar one first.
std::vector<std::pair<const char*, PathProbe>> pathProbes() {
    std::vector<std::pair<const char*, PathProbe>> probes = {{"scalar", pathProbeScalar()}};
    if (tracePathSupported(TracePath::kAvx2)) probes.push_back({"avx2", pathProbeAvx2()});
    if (tracePathSupported(TracePath::kAvx512)) probes.push_back({"avx512", pathProbeAvx512()});
    return probes;
}

template <class T>
bool sameBits(const T& a, const T& b) {
    return std::memcmp(&a, &b, sizeof(T)) == 0;
}

// Each path builds a ray's TraceRay with its own instructions (the SIMD paths with the three axes in
// one register, AVX-512 with the rounding mode in the conversion): every field the traversal reads
// must be the scalar set-up's, bit for bit, and a ray is refused by all or by none. Rays with every
// kind of component: random magnitudes over 2^-140..2^140 of either sign, zeros of both signs, tiny
// direction components (below safeInverse's 1e-30), infinities and NaNs, tnear >= tfar, a tfar beyond
// float32's range; with and without the watertight growth.
TEST(TracerPaths, TheRaySetUpIsTheSameOnEveryPath) {
    const auto probes = pathProbes();
    std::mt19937_64 rng(11);
    auto value = [&]() -> double {
        switch (rng() % 16) {
        case 0: return 0.0;
        case 1: return -0.0;
        case 2: return (rng() & 1 ? 1 : -1) * 1e-31;
        case 3: return (rng() & 1 ? 1 : -1) * INFINITY;
        case 4: return rng() % 8 ? 1.0 : NAN;
        default: return std::ldexp(std::uniform_real_distribution<double>(-1, 1)(rng), int(rng() % 281) - 140);
        }
    };
    size_t traced = 0, refused = 0;
    for (int i = 0; i < 200000; ++i) {
        double translation[3];
        for (double& t : translation) t = std::ldexp(std::uniform_real_distribution<double>(-1, 1)(rng), int(rng() % 60) - 20);
        TraceData d;
        d.translation = translation;
        d.top_pad[0] = static_cast<float>(std::ldexp(1.0 + double(rng() % 1000), -30));
        d.top_pad[1] = static_cast<float>(std::ldexp(double(rng() % 1000), int(rng() % 40) - 20));
        d.wt_top_pad = rng() % 2 ? 0.0 : std::ldexp(double(rng() % 1000 + 1), -40);
        Ray ray;
        for (int k = 0; k < 3; ++k) {
            ray.origin[k] = rng() % 4 ? std::ldexp(std::uniform_real_distribution<double>(-1, 1)(rng), int(rng() % 60) - 20) : value();
            ray.dir[k] = value();
        }
        ray.tnear = rng() % 4 ? 0.0 : value();
        ray.tfar = rng() % 3 ? INFINITY : rng() % 2 ? 1e300 : value();
        TraceRay ref{};
        const bool ok = probes[0].second.make_trace_ray(d, ray, &ref);
        (ok ? traced : refused)++;
        for (size_t p = 1; p < probes.size(); ++p) {
            TraceRay r{};
            ASSERT_EQ(probes[p].second.make_trace_ray(d, ray, &r), ok) << probes[p].first << ", ray " << i;
            if (!ok) continue;
            for (int k = 0; k < 3; ++k) {
                ASSERT_TRUE(sameBits(r.o_mesh[k], ref.o_mesh[k])) << probes[p].first << ", ray " << i << ", axis " << k;
                ASSERT_TRUE(sameBits(r.d[k], ref.d[k])) << probes[p].first << ", ray " << i;
                ASSERT_TRUE(sameBits(r.top.on[k], ref.top.on[k])) << probes[p].first << ", ray " << i << ", axis " << k;
                ASSERT_TRUE(sameBits(r.top.of[k], ref.top.of[k])) << probes[p].first << ", ray " << i << ", axis " << k;
                ASSERT_TRUE(sameBits(r.top.inv[k], ref.top.inv[k])) << probes[p].first << ", ray " << i;
                ASSERT_TRUE(sameBits(r.top.inv_near[k], ref.top.inv_near[k])) << probes[p].first << ", ray " << i;
                ASSERT_TRUE(sameBits(r.top.inv_far[k], ref.top.inv_far[k])) << probes[p].first << ", ray " << i;
                ASSERT_TRUE(sameBits(r.top.c_near[k], ref.top.c_near[k])) << probes[p].first << ", ray " << i << ", axis " << k;
                ASSERT_TRUE(sameBits(r.top.c_far[k], ref.top.c_far[k])) << probes[p].first << ", ray " << i << ", axis " << k;
                ASSERT_EQ(r.top.near_off[k], ref.top.near_off[k]) << probes[p].first << ", ray " << i;
                ASSERT_EQ(r.top.far_off[k], ref.top.far_off[k]) << probes[p].first << ", ray " << i;
            }
            ASSERT_TRUE(sameBits(r.d[3], ref.d[3])) << probes[p].first << ", ray " << i;
            ASSERT_TRUE(sameBits(r.dd, ref.dd)) << probes[p].first << ", ray " << i;
            ASSERT_TRUE(sameBits(r.tnear, ref.tnear)) << probes[p].first << ", ray " << i;
            ASSERT_TRUE(sameBits(r.tfar, ref.tfar)) << probes[p].first << ", ray " << i;
        }
    }
    // Both outcomes are exercised (about 1 ray in 3 has a non-finite component or an empty interval).
    EXPECT_GT(traced, 50000u);
    EXPECT_GT(refused, 20000u);
}

// The order in which each path pushes a node's hit slots (K::push: the scalar pushHits' insertion
// sort, the SIMD paths' branch-free ranks) and takes them (takeHits: push, then the nearest as the
// next node) against a sort written here from the rule: the nearest on
// top, so from the deepest up by decreasing entry, the later slot of two equal entries deeper, -0
// and +0 equal. Every mask of eight slots, with entries drawn from a few values so that ties of two
// to eight slots are common, both zeros, the infinities (a hit's entry is a max ending in tnear, so
// it may be -inf but is never NaN), and anything, NaN included, in the missed slots.
// The ahead node test (trace_data.h NodeRay) has no widening: its directed factors alone must keep
// every box that the ray interval meets in exact arithmetic. The hardest are boxes touched exactly:
// the ray leaves one slab through its far plane at the very t at which it enters another slab
// through its near plane (it passes through an edge of the box), so the exact interval is the one
// point t. Each of a node's eight slots gets such a box, touched at t = n / 3 (n = 1 .. 192: a t
// between floats, so that the rounding of either factor can move an entry past an exit) through a
// random pair of axes, on rays whose points there are exact floats: origins multiples of 2^-8,
// direction components 3 (2 r + 1) 2^-e (1/d inexact). Every path must keep all eight, with the same
// entries. Rays with tnear < 0 take K::node (its Ize widening), touched at t = -63 .. 64 thirds.
// The same fma test with its inverses and c rounded to nearest (the form without the directed
// roundings) culls a share of the same boxes; so do the ahead test with either one of its directed
// roundings turned to nearest (checked by hand when this was written): the test fails without them.
TEST(TracerPaths, TheAheadNodeTestKeepsBoxesTheRayTouches) {
    const auto probes = pathProbes();
    std::mt19937_64 rng(17);
    const double zero[3] = {0, 0, 0};
    TraceData data;  // no translation and no pads: the node ray's on and of are the ray's origin
    data.translation = zero;
    size_t ahead_boxes = 0, nearest_culls = 0, behind_boxes = 0;
    for (int i = 0; i < 20000; ++i) {
        const bool ahead = i % 4 != 0;
        float o[3], d[3];
        for (int k = 0; k < 3; ++k) {
            o[k] = std::ldexp(float(int(rng() % 65536) - 32768), -8);
            d[k] = std::ldexp(float(3 * (2 * int(rng() % 32) + 1)) * (rng() % 2 ? 1 : -1), -int(rng() % 8));
        }
        if (rng() % 4 == 0) d[rng() % 3] = 0;  // a ray parallel to one slab: it is then only a wide axis
        Ray ray;
        for (int k = 0; k < 3; ++k) {
            ray.origin[k] = o[k];
            ray.dir[k] = d[k];
        }
        ray.tnear = ahead ? (rng() % 2 ? 0.0 : -0.0) : -64.0;
        ray.tfar = rng() % 4 ? INFINITY : 64.0;
        ivm_bvh_node n{};
        const float big = 4096;
        for (uint32_t s = 0; s < IVM_BVH_WIDTH; ++s) {
            const int thirds = ahead ? 1 + int(rng() % 192) : int(rng() % 128) - 63;  // t = thirds / 3
            uint32_t in_axis, out_axis;
            do {
                in_axis = rng() % 3;
                out_axis = rng() % 3;
            } while (in_axis == out_axis || d[in_axis] == 0 || d[out_axis] == 0);
            for (uint32_t k = 0; k < 3; ++k) {
                const float p = o[k] + float(thirds) * (d[k] / 3);  // exact: at most 23 significant bits
                float lo = p - big, hi = p + big;       // wide: entered well before t, left well after
                if (k == in_axis) (d[k] > 0 ? lo : hi) = p;    // the near plane at p: entered at t
                if (k == out_axis) (d[k] > 0 ? hi : lo) = p;   // the far plane at p: left at t
                n.bounds_lo[k][s] = lo;
                n.bounds_hi[k][s] = hi;
            }
            n.child[s] = s;
        }
        TraceRay ref{};
        ASSERT_TRUE(probes[0].second.make_trace_ray(data, ray, &ref));
        float ref_entry[IVM_BVH_WIDTH];
        for (size_t p = 0; p < probes.size(); ++p) {
            TraceRay r{};
            ASSERT_TRUE(probes[p].second.make_trace_ray(data, ray, &r));
            for (int k = 0; k < 3; ++k) ASSERT_EQ(r.top.on[k], o[k]) << "an unpadded node ray";
            float entry[IVM_BVH_WIDTH];
            const uint32_t mask = probes[p].second.node(&n, r.top, r.tnear, r.tfar, ahead, entry);
            ASSERT_EQ(mask, 0xFFu) << probes[p].first << (ahead ? " ahead" : " behind") << ", ray " << i;
            if (p == 0) std::memcpy(ref_entry, entry, sizeof entry);
            for (uint32_t s = 0; s < IVM_BVH_WIDTH; ++s)
                ASSERT_TRUE(sameBits(entry[s], ref_entry[s])) << probes[p].first << ", ray " << i << ", slot " << s;
        }
        (ahead ? ahead_boxes : behind_boxes) += IVM_BVH_WIDTH;
        if (!ahead) continue;
        // The nearest-rounded form: inv = 1 / d and c = on * inv in float32, one fma a plane.
        for (uint32_t s = 0; s < IVM_BVH_WIDTH; ++s) {
            float en = ref.tnear, ex = ref.tfar;
            for (int k = 0; k < 3; ++k) {
                const float inv = ref.top.inv[k], c = ref.top.on[k] * inv;
                const float* f = reinterpret_cast<const float*>(&n);
                en = std::max(en, std::fma(f[ref.top.near_off[k] + s], inv, -c));
                ex = std::min(ex, std::fma(f[ref.top.far_off[k] + s], inv, -c));
            }
            nearest_culls += !(en <= ex);
        }
    }
    std::printf("[ node ] %zu touched boxes ahead, %zu behind; the nearest-rounded form culls %zu of those ahead\n",
                ahead_boxes, behind_boxes, nearest_culls);
    // Measured: 33,398 of 120,000 (seed 17); the bound is under a twentieth of that share.
    EXPECT_GT(nearest_culls, ahead_boxes / 100);
}

TEST(TracerPaths, EveryPathPushesTheHitSlotsInTheSameOrder) {
    const auto probes = pathProbes();
    std::mt19937_64 rng(5);
    const float pool[] = {0.0f, -0.0f, 1.0f, 1.0f, 2.0f, -1.0f, 0x1p-149f, FLT_MAX, INFINITY, -INFINITY};
    size_t compared = 0;
    for (int round = 0; round < 400; ++round) {
        for (uint32_t mask = 0; mask < 256; ++mask) {
            float entry[8];
            for (uint32_t s = 0; s < 8; ++s) {
                if (mask >> s & 1u) entry[s] = round % 2 ? pool[rng() % 10] : pool[rng() % 3];
                else entry[s] = rng() % 2 ? NAN : pool[rng() % 10];
            }
            std::vector<uint32_t> expected;
            for (uint32_t s = 0; s < 8; ++s)
                if (mask >> s & 1u) expected.push_back(s);
            std::sort(expected.begin(), expected.end(), [&](uint32_t a, uint32_t b) {
                return entry[a] > entry[b] || (entry[a] == entry[b] && a > b);  // a deeper than b
            });
            for (const auto& [name, probe] : probes) {
                uint32_t slots[8];
                std::fill(slots, slots + 8, 99u);
                probe.push_order(entry, mask, slots);
                ASSERT_EQ(std::vector<uint32_t>(slots, slots + expected.size()), expected)
                    << name << ", mask " << mask << ", round " << round;
                // takeHits (one and two hit slots by its own code, more through K::push):
                // what it pushes, then the slot it goes on with, is the same order.
                std::fill(slots, slots + 8, 99u);
                probe.take_order(entry, mask, slots);
                ASSERT_EQ(std::vector<uint32_t>(slots, slots + expected.size()), expected)
                    << name << " takeHits, mask " << mask << ", round " << round;
                ++compared;
            }
        }
    }
    std::printf("[ paths ] %zu pushes compared\n", compared);
}

// The same for a cluster entry (traverse.h enterClusterRay: each path's K::enter, the float64 move
// to the closest approach, and K::boxRay, the padded bottom-level node ray): t0, the cluster-frame
// ray, the node ray and the t_local interval bit for bit, plain and watertight, for rays set up as
// above (finite ones) entering clusters with origins near and far from the ray and random pads.
TEST(TracerPaths, TheClusterEntryIsTheSameOnEveryPath) {
    const auto probes = pathProbes();
    std::mt19937_64 rng(12);
    auto coordinate = [&](int lo, int hi) {
        return std::ldexp(std::uniform_real_distribution<double>(-1, 1)(rng), lo + int(rng() % uint64_t(hi - lo)));
    };
    constexpr uint32_t kClusters = 64;
    std::vector<double> origins(kOriginStride * kClusters), vertex_err(kClusters);
    std::vector<float> pads(2 * kClusters);
    size_t entered = 0;
    for (int i = 0; i < 100000; ++i) {
        if (i % 1000 == 0) {
            for (double& o : origins) o = rng() % 8 ? coordinate(-20, 20) : 0.0;
            for (uint32_t c = 0; c < kClusters; ++c) {
                pads[2 * c] = static_cast<float>(std::ldexp(1.0 + double(rng() % 1000), -30));
                pads[2 * c + 1] = static_cast<float>(std::ldexp(double(rng() % 1000), int(rng() % 40) - 20));
                vertex_err[c] = std::ldexp(double(rng() % 1000 + 1), -40);
            }
        }
        double translation[3] = {coordinate(-10, 10), coordinate(-10, 10), coordinate(-10, 10)};
        TraceData d;
        d.translation = translation;
        d.top_pad[0] = 0x1p-20f;
        d.top_pad[1] = 1.0f;
        d.origins = origins.data();
        d.pads = pads.data();
        d.vertex_err = rng() % 2 ? vertex_err.data() : nullptr;
        Ray ray;
        for (int k = 0; k < 3; ++k) {
            ray.origin[k] = coordinate(-20, 20);
            ray.dir[k] = rng() % 8 ? coordinate(-30, 30) : rng() % 2 ? 0.0 : -0.0;
        }
        ray.tnear = rng() % 2 ? 0.0 : coordinate(-10, 10);
        ray.tfar = INFINITY;
        TraceRay r;
        if (!probes[0].second.make_trace_ray(d, ray, &r)) continue;
        const uint32_t cluster = static_cast<uint32_t>(rng() % kClusters);
        const double tfar_w = rng() % 2 ? double(r.tfar) : coordinate(-10, 20);
        ClusterRay ref;
        probes[0].second.enter_cluster(d, r, cluster, tfar_w, &ref);
        ++entered;
        for (size_t p = 1; p < probes.size(); ++p) {
            ClusterRay c;
            probes[p].second.enter_cluster(d, r, cluster, tfar_w, &c);
            const std::string where = std::string(probes[p].first) + ", ray " + std::to_string(i);
            ASSERT_TRUE(sameBits(c.t0, ref.t0)) << where;
            ASSERT_TRUE(sameBits(c.tnear_l, ref.tnear_l)) << where;
            ASSERT_TRUE(sameBits(c.tfar_l, ref.tfar_l)) << where;
            for (int k = 0; k < 3; ++k) {
                ASSERT_TRUE(sameBits(c.lr.o[k], ref.lr.o[k])) << where << ", axis " << k;
                ASSERT_TRUE(sameBits(c.lr.d[k], ref.lr.d[k])) << where << ", axis " << k;
                ASSERT_TRUE(sameBits(c.br.on[k], ref.br.on[k])) << where << ", axis " << k;
                ASSERT_TRUE(sameBits(c.br.of[k], ref.br.of[k])) << where << ", axis " << k;
                ASSERT_TRUE(sameBits(c.br.inv[k], ref.br.inv[k])) << where << ", axis " << k;
                ASSERT_EQ(c.br.near_off[k], ref.br.near_off[k]) << where;
                ASSERT_EQ(c.br.far_off[k], ref.br.far_off[k]) << where;
            }
        }
    }
    EXPECT_GT(entered, 99000u);  // every ray here is finite with tnear < tfar = inf
}

// A ray that grazes a cube face (|d_z| = 0.007) next to the edge between two of its triangles: the
// IVM9 record test finds t = 5.45697 where the exact plane is crossed at 5.45691, so its hit point
// lies 4e-5 along y outside the exact box of the triangle it hits (slot 1628), and the neighbour
// (slot 1600) that the exact ray crosses correctly says "outside" (its b0 is 1628's b1, negated).
// Culled by the exact flat box, that leaf left a hole: the tracer reported the far face at t = 5.706.
// (Ray 10596 of tests/gpu_test.cpp GpuTracer.Ivm9CubeWithDegeneratesAgreesWithCpu, where the GPU's
// per-cluster loop, testing every record, found it.) Every path, on the BVH built at load and on a
// stored one, must hit the near face: within 1e-4 of the float64 reference's t, a bound of 2x the
// record test's measured t error here (6e-5, the grazing plane shift).
// The grazing ray of GrazingRayIsNotCulledNextToAnEdge with clusters of `cluster_triangles`: 50 puts
// the near face's hit in a flat bottom-level leaf (the bottom-level pad), 2 makes each cluster a flat
// patch of a face, so its top-level box is flat as well and the top-level pad (topBoxPad) is on the
// path. Unlike 50, 2 passes without that pad too: the builder's one-ulp outward rounding of top-level
// boxes happens to cover this ray; the top-level pad is what guarantees it for any ray.
void expectGrazingRayHitsTheNearFace(uint32_t cluster_triangles) {
    const double c[3] = {0.2, -0.3, 0.4};
    auto tris = test::tessellatedCube(12, c, 1.0);
    test::insertDegenerates(&tris, 7);
    BuildOptions opt;
    opt.record_format = IVM_RECORD_IVM9;
    opt.cluster_triangles = cluster_triangles;
    LoadedFile lf, stored;
    ASSERT_TRUE(test::load(test::buildMesh(tris, opt), &lf));
    std::string error;
    stored.bytes = test::withSimpleBvh(lf.file, 4, &error);
    ASSERT_TRUE(error.empty()) << error;
    ASSERT_EQ(ivm_parse(stored.bytes.data(), stored.bytes.size(), &stored.file, nullptr), IVM_OK);
    ASSERT_NE(stored.file.bvh, nullptr);
    Ray r;
    for (int k = 0; k < 3; ++k) {
        r.origin[k] = test::kGrazingCubeRayOrigin[k];
        r.dir[k] = test::kGrazingCubeRayDir[k];
    }
    const RefHit ref = test::referenceIntersect(lf.file, r.origin, r.dir, r.tnear, r.tfar);
    ASSERT_TRUE(ref.hit);
    ASSERT_NEAR(ref.t, 5.4569, 1e-4);  // the case as recorded: the near face, not the far one at 5.706
    int traced = 0;
    for (TracePath path : {TracePath::kScalar, TracePath::kAvx2, TracePath::kAvx512}) {
        if (!tracePathSupported(path)) continue;
        for (const LoadedFile* f : {&lf, &stored}) {
            Tracer::Settings s;
            s.path = path;
            const Tracer t(f->file, s);
            ASSERT_EQ(t.usesFileBvh(), f == &stored);
            const Hit h = t.intersect(r);
            const std::string where = std::string(tracePathName(path)) + (f == &stored ? " stored" : " built");
            ASSERT_TRUE(h.valid()) << where;
            EXPECT_NEAR(h.t, ref.t, 1e-4) << where << ": slot " << h.triangle << " (reference " << ref.triangle << ")";
            EXPECT_TRUE(t.occluded(r)) << where;
            ++traced;
        }
    }
    EXPECT_GE(traced, 2);
}

// nextUp / nextDown (trace_data.h), which replaced std::nextafter in the directed roundings: the same bits
// for the special values and for 200,000 random bit patterns (every exponent, both signs).
TEST(Tracer, NextUpAndDownAreNextafter) {
    std::vector<float> values = {0.0f, -0.0f, 0x1p-149f, -0x1p-149f, FLT_MIN, -FLT_MIN, FLT_MAX, -FLT_MAX,
                                 INFINITY, -INFINITY, 1.0f, -1.0f};
    std::mt19937 rng(5);
    for (int i = 0; i < 200000; ++i) {
        const uint32_t bits = static_cast<uint32_t>(rng());
        float f;
        std::memcpy(&f, &bits, 4);
        if (!std::isnan(f)) values.push_back(f);
    }
    for (const float f : values) {
        const float up = nextUp(f), down = nextDown(f), up_ref = std::nextafter(f, INFINITY),
                    down_ref = std::nextafter(f, -INFINITY);
        ASSERT_EQ(0, std::memcmp(&up, &up_ref, 4)) << f;
        ASSERT_EQ(0, std::memcmp(&down, &down_ref, 4)) << f;
    }
    EXPECT_TRUE(std::isnan(nextUp(NAN)) && std::isnan(nextDown(NAN)));
}

// roundUp / roundDown (trace_data.h, branch-free) are the directed roundings they replace: the
// nearest float, then std::nextafter towards +-inf when it lies on the wrong side of x. Special
// values (zeros, subnormal and overflow boundaries, infinities) and 200,000 random doubles: random
// bit patterns (every exponent, most of which overflow or underflow float32) and values near
// float32's range, where the rounding has a fraction to drop.
TEST(Tracer, RoundUpAndDownAreDirectedRoundings) {
    std::vector<double> values = {0.0, -0.0, 0x1p-149, -0x1p-149, 0x1p-150, -0x1p-150, 0x1p-160, -0x1p-160,
                                  double(FLT_MAX), -double(FLT_MAX), 0x1.fffffffp+127, -0x1.fffffffp+127, 1e39,
                                  -1e39, INFINITY, -INFINITY, 1.0, -1.0, 1.0 + 0x1p-30, -1.0 - 0x1p-30, DBL_MAX};
    std::mt19937_64 rng(6);
    for (int i = 0; i < 100000; ++i) {
        const uint64_t bits = rng();
        double x;
        std::memcpy(&x, &bits, 8);
        if (!std::isnan(x)) values.push_back(x);
        values.push_back(std::ldexp(std::uniform_real_distribution<double>(-1, 1)(rng), int(rng() % 300) - 150));
    }
    // Each path's compiled copies too: its roundUp / roundDown (AVX-512: one instruction), its
    // kernel's four-lane form (the SIMD set-up's) over the whole array, and its roundOut (the
    // interval of a cluster entry: AVX2 rounds both ends in one two-lane step), each value once as
    // the low end and once as the high end, the next value at the other end.
    const auto probes = pathProbes();
    const size_t kinds = 3;
    std::vector<std::vector<float>> path_up(kinds * probes.size(), std::vector<float>(values.size()));
    std::vector<std::vector<float>> path_down = path_up;
    for (size_t p = 0; p < probes.size(); ++p) {
        probes[p].second.round(values.data(), values.size(), path_up[kinds * p].data(), path_down[kinds * p].data());
        probes[p].second.round_lanes(values.data(), values.size(), path_up[kinds * p + 1].data(),
                                     path_down[kinds * p + 1].data());
        for (size_t i = 0; i < values.size(); ++i) {
            const size_t next = (i + 1) % values.size();
            float ignored;
            probes[p].second.round_out(values[i], values[next], &path_down[kinds * p + 2][i], &ignored);
            probes[p].second.round_out(values[next], values[i], &ignored, &path_up[kinds * p + 2][i]);
        }
    }
    const char* kind_name[kinds] = {" ", " lanes ", " roundOut "};
    for (size_t i = 0; i < values.size(); ++i) {
        const double x = values[i];
        const float f = static_cast<float>(x);
        const float up_ref = double(f) < x ? std::nextafter(f, INFINITY) : f;
        const float down_ref = double(f) > x ? std::nextafter(f, -INFINITY) : f;
        const float up = roundUp(x), down = roundDown(x);
        ASSERT_EQ(0, std::memcmp(&up, &up_ref, 4)) << x;
        ASSERT_EQ(0, std::memcmp(&down, &down_ref, 4)) << x;
        for (size_t p = 0; p < kinds * probes.size(); ++p) {
            ASSERT_EQ(0, std::memcmp(&path_up[p][i], &up_ref, 4)) << probes[p / kinds].first << kind_name[p % kinds] << x;
            ASSERT_EQ(0, std::memcmp(&path_down[p][i], &down_ref, 4)) << probes[p / kinds].first << kind_name[p % kinds] << x;
        }
    }
    EXPECT_TRUE(std::isnan(roundUp(NAN)) && std::isnan(roundDown(NAN)));
}

TEST(Tracer, GrazingRayIsNotCulledNextToAnEdge) { expectGrazingRayHitsTheNearFace(50); }

TEST(Tracer, GrazingRayIsNotCulledAtAClusterBorder) { expectGrazingRayHitsTheNearFace(2); }

TEST(Tracer, TIsTheParameterOfAnUnnormalisedDirection) {
    auto tris = test::icosphere(3, kZero, 1.0);
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(tris, BuildOptions{}), &lf));
    const Tracer tracer(lf.file);
    size_t n = 0;
    for (Ray r : randomRays(kZero, 1.0, 2000, 14)) {
        const Hit unit = tracer.intersect(r);
        for (double& x : r.dir) x *= 4.0;
        const Hit scaled = tracer.intersect(r);
        ASSERT_EQ(unit.valid(), scaled.valid());
        if (!unit.valid()) continue;
        ++n;
        EXPECT_EQ(unit.triangle, scaled.triangle);
        EXPECT_NEAR(scaled.t * 4.0, unit.t, 1e-5 * unit.t);
        // A negative tnear admits nothing behind the origin that is not there: same first hit.
        r.tnear = -1e3;
        const Hit behind = tracer.intersect(r);
        ASSERT_TRUE(behind.valid());
        EXPECT_LE(behind.t, scaled.t);
    }
    EXPECT_GT(n, 500u);
}

TEST(Tracer, RayInsideGeometryAndParallelRays) {
    // Rays from the centre of a cube hit the inside of its faces; axis-aligned rays (zero direction
    // components) work too.
    const double c[3] = {0, 0, 0};
    auto tris = test::tessellatedCube(4, c, 1.0);
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(tris, BuildOptions{}), &lf));
    const Tracer tracer(lf.file);
    for (int axis = 0; axis < 3; ++axis)
        for (int sign = -1; sign <= 1; sign += 2) {
            Ray r;
            r.origin[0] = 0.1;
            r.origin[1] = 0.2;
            r.origin[2] = 0.3;
            for (int k = 0; k < 3; ++k) r.dir[k] = k == axis ? sign : 0.0;
            const Hit h = tracer.intersect(r);
            ASSERT_TRUE(h.valid());
            EXPECT_NEAR(h.t, 1.0 - sign * r.origin[axis], 1e-6);
            EXPECT_NEAR(h.normal[axis], sign, 1e-6);  // outward normal, seen from inside
        }
}

// Real meshes through the converter (importMesh + prepareMesh), then the same comparison with the
// float64 brute force over the converted file. Skipped when the shared meshes are not there.
void convertedMatchesBruteForce(const std::string& relative, uint32_t record_format, size_t ray_count) {
    const std::string path = std::string(IVM_SHARED_MESHES_DIR) + "/" + relative;
    std::ifstream probe(path);
    if (!probe) GTEST_SKIP() << "no " << path;
    LoadedFile lf;
    convertAndLoad(path, record_format, &lf);
    if (::testing::Test::HasFatalFailure()) return;
    const Tracer tracer(lf.file);
    EXPECT_TRUE(tracer.usesFileBvh());  // the converter stored one: nothing is built on load
    double lo[3], hi[3], c[3], radius = 0;
    ASSERT_TRUE(tracer.worldBounds(lo, hi));
    test::boxSphere(lo, hi, c, &radius);
    const Agreement a = compare(tracer, lf.file, raysAtTriangles(lf.file, c, radius, ray_count, 31));
    const std::string name = relative + (record_format == IVM_RECORD_IVM9 ? " ivm9" : " ivm12") + " (" +
                             std::to_string(lf.file.triangle_count) + " tris)";
    print(name.c_str(), a);
    EXPECT_GE(a.hitFraction(), 0.9999);
    // Rays aimed at triangles graze many of them: t is within 1e-5 for all but a few; the error
    // times |cos| of the incidence angle stays at float32 level for all.
    EXPECT_LE(a.max_t_rel_cos, 1e-6);
    EXPECT_LE(double(a.t_rel_above_1e5), 2 + 1e-3 * a.same_triangle);
    EXPECT_EQ(a.off_edge_differences, 0u);
    EXPECT_GT(a.both_hit, ray_count * 9 / 10);
}

TEST(TracerOnConvertedMeshes, Bunny) { convertedMatchesBruteForce("scan/bun_zipper.ply", IVM_RECORD_IVM12, 600); }
TEST(TracerOnConvertedMeshes, FarOriginDragon) {
    convertedMatchesBruteForce("far_origin/ChineseDragon-10kv.off", IVM_RECORD_IVM12, 2000);
}
TEST(TracerOnConvertedMeshes, FarOriginBuilding) { convertedMatchesBruteForce("far_origin/v405.off", IVM_RECORD_IVM12, 50000); }
TEST(TracerOnConvertedMeshes, SliversIvm9) { convertedMatchesBruteForce("sliver/turbine.off", IVM_RECORD_IVM9, 2000); }
TEST(TracerOnConvertedMeshes, SliversIvm12) { convertedMatchesBruteForce("sliver/turbine.off", IVM_RECORD_IVM12, 2000); }
TEST(TracerOnConvertedMeshes, Degenerates) {
    convertedMatchesBruteForce("degenerate/Spider_binary.stl", IVM_RECORD_IVM12, 20000);
}

}  // namespace
}  // namespace ivm
