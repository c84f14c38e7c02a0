// The accuracy study's claims as tests (accuracy/, tracer/watertight_ivm.h): the exact reference, the
// issue's acceptance criteria for the default variant and the watertight mode, and the hard cases.
// Each bound is named where it is used: either the issue's own criterion (2x Moller-Trumbore, zero
// misses), or the derived first-order error bound of watertight_ivm.h (checked against exact
// rationals), or an exact statement (never hit, never NaN).
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include "convert.h"
#include "self_intersection.h"
#include "simd_kernels.h"
#include "study.h"
#include "study_runner.h"
#include "tracer.h"
#include "watertight_ivm.h"
#include "support/run_command.h"
#include "support/temp_dir.h"
#include "writer.h"
#include "watertight_ivm.h"

namespace ivm::accuracy {
namespace {

const Variant& variant(const std::string& name) {
    static const std::vector<Variant> all = allVariants();
    const Variant* v = findVariant(all, name);
    EXPECT_NE(v, nullptr) << name;
    return *v;
}

TriangleSet fromTriangles(const std::vector<std::array<double, 9>>& tris) {
    std::vector<double> p;
    std::vector<uint32_t> idx;
    for (const auto& t : tris)
        for (int j = 0; j < 3; ++j) {
            idx.push_back(static_cast<uint32_t>(p.size() / 3));
            for (int k = 0; k < 3; ++k) p.push_back(t[3 * j + k]);
        }
    TriangleSet set;
    EXPECT_TRUE(buildTriangleSet(p, idx, 64, &set));
    return set;
}

// Checks the derived bound of watertight_ivm.h on every query: |b_k(plain IVM12) - b_k(exact)| <=
// bound_k, where "exact" is the float64 ray against the float64 source triangle in rationals. Returns
// how many (ray, k) were checked; every violation is a test failure.
size_t expectBoundsHold(const TriangleSet& set, const RaySet& rays, bool ivm12 = true) {
    const std::vector<ExactRefs> refs = exactReferences(set, rays);
    size_t checked = 0;
    for (size_t i = 0; i < rays.queries.size(); ++i) {
        const Query& q = rays.queries[i];
        const TriangleInputs& t = set.tris[rays.candidates[q.first]];
        if (!t.local_ok || refs[i].truth.parallel) continue;
        const WatertightRay wr = watertightRay(q.ray.o, q.ray.d, t.T, t.C, t.cluster_extent);
        const float* rec = ivm12 ? t.rec12 : t.rec9;
        const IvmEvaluation e = evaluateIvm(rec, ivm12, wr.o, wr.d);
        double bound[3];
        if (!ivmErrorBounds(rec, ivm12, wr, e, bound)) continue;  // declared unbounded: no claim
        const double exact[3] = {1 - refs[i].truth.u - refs[i].truth.v, refs[i].truth.u, refs[i].truth.v};
        for (int k = 0; k < 3; ++k) {
            ++checked;
            EXPECT_LE(std::fabs(double(e.b[k]) - exact[k]), bound[k])
                << rays.name << " ray " << i << " k " << k << " b " << e.b[k] << " exact " << exact[k];
        }
    }
    return checked;
}

TEST(AccuracyExact, KnownTriangleAndBoundary) {
    const double v0[3] = {0, 0, 0}, v1[3] = {1, 0, 0}, v2[3] = {0, 1, 0};
    const double o[3] = {0.25, 0.25, 1}, d[3] = {0, 0, -1};
    ExactHit h = exactIntersect(exactPoint(v0), exactPoint(v1), exactPoint(v2), exactPoint(o), exactPoint(d));
    EXPECT_TRUE(h.hit);
    EXPECT_FALSE(h.on_boundary);
    EXPECT_EQ(h.t, 1.0);
    EXPECT_EQ(h.u, 0.25);
    EXPECT_EQ(h.v, 0.25);
    EXPECT_EQ(h.cosine, 1.0);
    const double on_edge[3] = {0.5, 0, 3};
    h = exactIntersect(exactPoint(v0), exactPoint(v1), exactPoint(v2), exactPoint(on_edge), exactPoint(d));
    EXPECT_TRUE(h.hit);
    EXPECT_TRUE(h.on_boundary);
    const double along[3] = {1, 1, 0};
    h = exactIntersect(exactPoint(v0), exactPoint(v1), exactPoint(v2), exactPoint(o), exactPoint(along));
    EXPECT_TRUE(h.parallel);
    EXPECT_FALSE(h.hit);
    // A sum of doubles is exact: 1e16 + 1 - 1e16 = 1 here, not 0 as in float64.
    const double big[3] = {1e16, 1e16, 0}, one[3] = {1, 0, 0}, back[3] = {-1e16, -1e16, 0};
    const ExactPoint p = exactPoint(big, one, back);
    h = exactIntersect(exactPoint(v0), exactPoint(v1), exactPoint(v2), exactPoint(o), p);
    EXPECT_TRUE(h.parallel);  // the direction (1, 0, 0) lies in the plane z = 0
}

// The criterion: at every R/s up to 1e7 the default variant's max, p99.9 and median errors of t
// and of the barycentrics are within 2x of Moller-Trumbore's on the same rays (end to end: both against
// the float64 truth). It holds for IVM12 with per-cluster origins when the ray is first moved to its
// closest approach to the cluster origin (`ivm12_ray_reorigin`, the report's recommended default); the
// tracer's current form, which rounds the ray origin where it is, does not (docs/ACCURACY.md: 9x on
// the barycentric maximum at R/s 1e2), which is why the recommendation is that variant. The ray sets are those of `ivm bench accuracy`
// (same sizes, same seeds), so this checks the report's own numbers. The maxima are set by the few
// most grazing rays, whose t is ill-conditioned for every method; they are the fragile part.
TEST(AccuracyStudy, RecommendedDefaultWithinTwiceMollerTrumbore) {
    const StudyOptions bench;
    for (size_t i = 0; i < bench.ratios.size(); ++i) {
        const double ratio = bench.ratios[i];
        const TriangleSet set = terrainAt({ratio, 1.0}, bench.terrain_cells);
        const RaySet rays = genericRays(set, bench.generic, 1000 + i);
        const std::vector<ExactRefs> refs = exactReferences(set, rays);
        const SetResult ivm = evaluate(variant("ivm12_ray_reorigin"), set, rays, &refs);
        const SetResult mt = evaluate(variant("moller_trumbore"), set, rays, &refs);
        const auto within = [&](const char* what, const ErrorStats& a, const ErrorStats& b) {
            EXPECT_LE(a.max, 2 * b.max) << what << " max at R/s " << ratio;
            EXPECT_LE(a.p999, 2 * b.p999) << what << " p99.9 at R/s " << ratio;
            EXPECT_LE(a.median, 2 * b.median) << what << " median at R/s " << ratio;
        };
        within("t", ivm.t_rel, mt.t_rel);
        within("barycentrics", ivm.bary, mt.bary);
        EXPECT_EQ(ivm.non_finite, 0u);
    }
}

// The errors binned by each ray's condition (docs/ACCURACY.md's table) partition the generic rays' errors:
// every ray in exactly one bin, the bins' maxima the overall maximum.
TEST(AccuracyStudy, ConditionBinsPartitionTheErrors) {
    const TriangleSet set = terrainAt({1e3, 1.0}, 8);
    const RaySet rays = genericRays(set, 2000, 17);
    const std::vector<ExactRefs> refs = exactReferences(set, rays);
    for (const char* name : {"moller_trumbore", "ivm12_ray_reorigin"}) {
        const SetResult r = evaluate(variant(name), set, rays, &refs);
        size_t count = 0;
        double t_max = 0, b_max = 0;
        for (int b = 0; b < SetResult::kConditionBins; ++b) {
            count += r.t_rel_by_condition[b].count;
            EXPECT_EQ(r.t_rel_by_condition[b].count, r.bary_by_condition[b].count);
            t_max = std::max(t_max, r.t_rel_by_condition[b].max);
            b_max = std::max(b_max, r.bary_by_condition[b].max);
        }
        EXPECT_EQ(count, r.t_rel.count) << name;
        EXPECT_EQ(t_max, r.t_rel.max) << name;
        EXPECT_EQ(b_max, r.bary.max) << name;
        // Directions uniform on the sphere: |cos| is uniform, so about 90% of rays fall in [1, 10).
        EXPECT_GT(r.t_rel_by_condition[0].count, r.t_rel.count * 8 / 10) << name;
        EXPECT_GT(r.t_rel_by_condition[1].count, 0u) << name;
    }
    EXPECT_EQ(conditionBin(1.0), 0);
    EXPECT_EQ(conditionBin(0.05), 1);
    EXPECT_EQ(conditionBin(0.005), 2);
    EXPECT_EQ(conditionBin(0.0), 3);
}

// The criterion: zero false misses for generic rays on a terrain at 1e5 from the origin.
TEST(AccuracyStudy, NoFalseMissesOnTerrainFarFromTheOrigin) {
    const TriangleSet set = terrainAt({1e5, 1.0}, 16);
    const RaySet rays = genericRays(set, 4000, 5);
    const std::vector<ExactRefs> refs = exactReferences(set, rays);
    for (const char* name : {"ivm12_local", "ivm9_local", "ivm12_watertight"}) {
        const SetResult r = evaluate(variant(name), set, rays, &refs);
        // Every ray is aimed at least 1e-3 s inside its triangle, but the study's rays are float32 (as a
        // tracer gets them), and at 1e5 from the origin rounding the origin moves a ray by up to about
        // |o| * 2^-24 = 6e-3 s, so ~1% of them (40 of 4000 measured) truly miss: the exact reference on
        // the rounded ray decides, and most rays must still be hits for the count below to mean much.
        EXPECT_GE(r.expected_hits, rays.queries.size() * 95 / 100) << name;
        EXPECT_EQ(r.false_misses, 0u) << name;
    }
}

// The criterion for the watertight mode: no miss on rays aimed at shared edges and vertices of
// closed meshes at every R/s, nor on the Embree-style far sphere. (An exact statement, no tolerance.)
TEST(AccuracyWatertight, NoCracksOnEdgesAndVerticesAtEveryScale) {
    const Variant& wt = variant("ivm12_watertight");
    for (const double ratio : {1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7}) {
        const TriangleSet set = sphereAt({ratio, 1.0}, 3);
        const double c[3] = {ratio * 0.48, ratio * 0.6, ratio * -0.64};
        const SetResult e = evaluate(wt, set, edgeRays(set, c, 2, 9), nullptr);
        const SetResult v = evaluate(wt, set, vertexRays(set, c), nullptr);
        EXPECT_EQ(e.cracks, 0u) << "edges at R/s " << ratio;
        EXPECT_EQ(v.cracks, 0u) << "vertices at R/s " << ratio;
        EXPECT_EQ(e.non_finite + v.non_finite, 0u);
    }
}

TEST(AccuracyWatertight, NoCracksOnTheFarSphere) {
    const TriangleSet set = farSphere(5);
    const double c[3] = {148376, 1234, -223423};
    const RaySet edges = edgeRays(set, c, 1, 3), vertices = vertexRays(set, c);
    EXPECT_EQ(edges.queries.size(), 30720u);
    EXPECT_EQ(vertices.queries.size(), 10242u);
    const SetResult e = evaluate(variant("ivm12_watertight"), set, edges, nullptr);
    const SetResult v = evaluate(variant("ivm12_watertight"), set, vertices, nullptr);
    EXPECT_EQ(e.cracks, 0u);
    EXPECT_EQ(v.cracks, 0u);
    // The plain test does crack here (records are rounded per triangle): the mode is needed.
    const SetResult plain = evaluate(variant("ivm12_local"), set, edges, nullptr);
    EXPECT_GT(plain.cracks, 0u);
}

// The derived bound (watertight_ivm.h) on generic, grazing and near-parallel rays at every scale: the
// bound is what makes the watertight mode watertight, so it is checked against exact rationals.
TEST(AccuracyHardCases, ErrorBoundHoldsAtEveryScale) {
    for (const double ratio : {1.0, 1e2, 1e4, 1e6, 1e7}) {
        const TriangleSet set = terrainAt({ratio, 1.0}, 8);
        const uint64_t seed = static_cast<uint64_t>(std::log10(ratio));
        EXPECT_GT(expectBoundsHold(set, genericRays(set, 400, 100 + seed)), 1000u);
        EXPECT_GT(expectBoundsHold(set, grazingRays(set, 200, 200 + seed, 1e-4, 1e-1)), 300u);
        expectBoundsHold(set, grazingRays(set, 200, 300 + seed, 1e-7, 1e-4));
        // The IVM9 form (q' summed from the rows) has a bound of its own.
        EXPECT_GT(expectBoundsHold(set, genericRays(set, 300, 400 + seed), false), 700u);
        expectBoundsHold(set, grazingRays(set, 200, 500 + seed, 1e-4, 1e-1), false);
    }
}

// Slivers, needles and caps; tiny triangles far away; coordinates near 1e8 and near 1e-8; planes
// through the world origin and a hair from it.
std::vector<std::array<double, 9>> badlyShapedAndPlacedTriangles() {
    return {
        {0, 0, 0, 1, 0, 0, 0.5, 1e-6, 0},           // sliver (cap: angle near 180 degrees)
        {0, 0, 0, 1, 1e-6, 0, 1, -1e-6, 0.5e-6},    // needle
        {0, 0, 0, 1e-3, 0, 0, 0.5e-3, 1, 0},        // needle, long and thin the other way
        {3e7, -2e7, 1e7, 3e7 + 1, -2e7, 1e7, 3e7, -2e7 + 1, 1e7 + 0.5},  // R/s 4e7
        {1e8, 1e8, 1e8, 1e8 + 16, 1e8, 1e8, 1e8, 1e8 + 16, 1e8 + 8},     // near 1e8 (float32 ulp there: 8)
        {1e-8, 0, 0, 2e-8, 0, 0, 1e-8, 1e-8, 1e-8},  // near 1e-8
        {1, 0, 0, 0, 1, 0, -1, -1, 0},               // plane exactly through the world origin
        {1, 0, 1e-7, 0, 1, 1e-7, -1, -1, 1e-7},      // a hair from it
    };
}

TEST(AccuracyHardCases, ErrorBoundHoldsOnBadlyShapedAndPlacedTriangles) {
    const std::vector<std::array<double, 9>> tris = badlyShapedAndPlacedTriangles();
    // Each in a mesh of its own (a cluster of its own, as spatially coherent clustering gives them).
    for (size_t i = 0; i < tris.size(); ++i) {
        SCOPED_TRACE("triangle " + std::to_string(i));
        const TriangleSet set = fromTriangles({tris[i]});
        ASSERT_TRUE(set.tris[0].local_ok);
        // The global-origin form cannot represent a plane through its origin (q' = n / 0): never hit.
        if (i == 6) EXPECT_FALSE(set.tris[0].global_ok);
        EXPECT_GT(expectBoundsHold(set, genericRays(set, 300, 42 + i)), 450u);
        expectBoundsHold(set, grazingRays(set, 200, 43 + i, 1e-4, 1e-1));
        // ... and the default variants find every generic hit on them, except on the sliver and the
        // needles: stored in float32, corners 1e-6 apart move by ~6e-8, a few percent of the triangle's
        // height, so the stored triangle itself differs from the truth there (the bound still holds).
        if (i < 3) continue;
        const RaySet rays = genericRays(set, 300, 44 + i);
        const std::vector<ExactRefs> refs = exactReferences(set, rays);
        for (const char* name : {"ivm12_local", "ivm12_ray_reorigin", "ivm12_watertight"})
            EXPECT_EQ(evaluate(variant(name), set, rays, &refs).false_misses, 0u) << name;
    }
}

// Zero-area, collinear, repeated-vertex and subnormal triangles: the converter flags them degenerate
// (zero records) and no IVM variant hits them or produces a NaN; rays exactly parallel to a plane
// (axis-aligned, so parallel in float32 too) hit nothing and give no NaN in any variant.
TEST(AccuracyHardCases, DegenerateTrianglesAndParallelRaysNeverHitNeverNaN) {
    const std::vector<std::array<double, 9>> degenerate = {
        {0, 0, 0, 1, 1, 1, 2, 2, 2},            // collinear
        {1, 2, 3, 1, 2, 3, 4, 5, 6},            // repeated vertex
        {5, 5, 5, 5, 5, 5, 5, 5, 5},            // one point
        {0, 0, 1e-40, 1e-40, 0, 0, 0, 1e-40, 0},  // subnormal in float32
    };
    const TriangleSet set = fromTriangles(degenerate);
    for (const TriangleInputs& t : set.tris) EXPECT_FALSE(t.local_ok);
    RaySet rays{"at degenerates", RayKind::kGeneric, {}, {}};
    std::mt19937_64 rng(3);
    std::normal_distribution<double> g;
    for (uint32_t ti = 0; ti < set.tris.size(); ++ti)
        for (int i = 0; i < 200; ++i) {
            Query q;
            for (int k = 0; k < 3; ++k) {
                q.ray.d[k] = g(rng);
                q.ray.o[k] = set.tris[ti].world[k] - q.ray.d[k];  // through corner 0
            }
            q.first = static_cast<uint32_t>(rays.candidates.size());
            q.count = 1;
            rays.candidates.push_back(ti);
            rays.queries.push_back(q);
        }
    for (const char* name : {"ivm12_local", "ivm9_local", "ivm_double", "ivm12_watertight"}) {
        const SetResult r = evaluate(variant(name), set, rays, nullptr);
        std::vector<VariantHit> hits;
        variant(name).run(set, rays.queries, rays.candidates, &hits);
        for (const VariantHit& h : hits) EXPECT_FALSE(h.hit) << name;
        EXPECT_EQ(r.non_finite, 0u) << name;
    }

    // Axis-aligned planes and rays along them.
    const TriangleSet flat = fromTriangles({{0, 0, 2, 1, 0, 2, 0, 1, 2}, {1e6, 0, 0, 1e6, 1, 0, 1e6, 0, 1}});
    RaySet parallel{"parallel", RayKind::kParallel, {}, {}};
    const double rays_in[][6] = {{0.2, 0.2, 2, 1, 0, 0}, {0.2, 0.2, 2.5, 0, 1, 0}, {-5, 0.3, 2, 1, 1, 0},
                                 {1e6, -1, 0.2, 0, 1, 0}, {1e6 + 1e-3, 0.3, 0.3, 0, 0, 1}};
    for (int i = 0; i < 5; ++i) {
        Query q;
        for (int k = 0; k < 3; ++k) {
            q.ray.o[k] = rays_in[i][k];
            q.ray.d[k] = rays_in[i][3 + k];
        }
        q.first = static_cast<uint32_t>(parallel.candidates.size());
        q.count = 1;
        parallel.candidates.push_back(i < 3 ? 0 : 1);
        parallel.queries.push_back(q);
    }
    const std::vector<ExactRefs> refs = exactReferences(flat, parallel);
    for (const ExactRefs& r : refs) EXPECT_TRUE(r.truth.parallel);
    for (const Variant& v : allVariants()) {
        const SetResult r = evaluate(v, flat, parallel, &refs);
        EXPECT_EQ(r.non_finite, 0u) << v.name;
        if (v.name.rfind("ivm", 0) == 0) EXPECT_EQ(r.false_hits, 0u) << v.name;
    }
}

// The SIMD kernels are the scalar tests evaluated 8 at a time: the same hits, pair by pair in total.
TEST(AccuracyKernels, SimdKernelsAgreeWithScalar) {
    const TriangleSet set = terrainAt({1e3, 1.0}, 16);
    const RaySet gen = genericRays(set, 4096, 8);
    std::vector<StudyRay> rays;
    std::vector<uint32_t> targets;
    for (size_t i = 0; i < gen.queries.size(); ++i) {
        rays.push_back(gen.queries[i].ray);
        const uint32_t t = gen.candidates[gen.queries[i].first];
        targets.push_back(i % 2 ? t : static_cast<uint32_t>((t + 7) % set.tris.size()));
    }
    const PairBatch batch = makePairBatch(set, rays, targets);
    std::map<std::string, uint64_t> scalar_hits;
    for (const Kernel& k : allKernels())
        if (k.width == "scalar") scalar_hits[k.variant] = k.run(batch).hits;
    for (const Kernel& k : allKernels()) {
        if (k.width == "scalar") continue;
        EXPECT_EQ(k.run(batch).hits, scalar_hits[k.variant]) << k.variant << " " << k.width;
    }
    // And the scalar kernels agree with the variants they time.
    const std::vector<std::pair<std::string, VariantHit (*)(const TriangleInputs&, const StudyRay&)>> timed = {
        {"ivm12_local", ivmLocal12},          {"ivm9_local", ivmLocal9},
        {"ivm12_ray_reorigin", ivmLocal12Reorigin}, {"ivm12_watertight", ivmWatertight12},
        {"moller_trumbore", mollerTrumbore},  {"woop_watertight", woopBenthinWald},
        {"baldwin_weber", baldwinWeber},      {"ivm_double", ivmDouble}};
    for (const auto& [name, fn] : timed) {
        uint64_t hits = 0;
        for (size_t i = 0; i < batch.n; ++i) hits += fn(set.tris[targets[i]], rays[i]).hit;
        EXPECT_EQ(scalar_hits[name], hits) << name;
        EXPECT_GT(hits, batch.n / 4) << name;  // half the pairs are a ray and its own triangle
    }
    // Every variant compared for speed has an AVX2 kernel (when the CPU has AVX2), except IVM in float64.
    if (cpuHasAvx2())
        for (const auto& [name, fn] : timed) {
            if (name == "ivm_double") continue;
            bool found = false;
            for (const Kernel& k : allKernels()) found |= k.variant == name && k.width == "avx2x8";
            EXPECT_TRUE(found) << name;
        }
}

// The SIMD kernels lane by lane on the hard pairs: edge- and vertex-aimed rays (zero edge functions for
// Woop-Benthin-Wald, negative weights a hair below zero for the watertight test), grazing and parallel
// rays, at the scales where float32 rounding is coarse. Same hit count as the scalar kernel on each.
TEST(AccuracyKernels, SimdKernelsAgreeWithScalarOnHardPairs) {
    for (const double ratio : {1.0, 1e4, 1e7}) {
        const TriangleSet sphere = sphereAt({ratio, 1.0}, 2);
        const double c[3] = {ratio * 0.48, ratio * 0.6, ratio * -0.64};
        const TriangleSet terrain = terrainAt({ratio, 1.0}, 8);
        for (int which = 0; which < 4; ++which) {
            const TriangleSet& set = which < 2 ? sphere : terrain;
            const RaySet rs = which == 0   ? edgeRays(sphere, c, 2, 5)
                              : which == 1 ? vertexRays(sphere, c)
                              : which == 2 ? grazingRays(terrain, 800, 6, 1e-7, 1e-1)
                                           : parallelRays(terrain, 400, 7);
            std::vector<StudyRay> rays;
            std::vector<uint32_t> targets;
            for (const Query& q : rs.queries)
                for (uint32_t j = q.first; j < q.first + q.count; ++j) {
                    rays.push_back(q.ray);
                    targets.push_back(rs.candidates[j]);
                }
            const PairBatch batch = makePairBatch(set, rays, targets);
            std::map<std::string, KernelResult> scalar;
            for (const Kernel& k : allKernels())
                if (k.width == "scalar") scalar[k.variant] = k.run(batch);
            for (const Kernel& k : allKernels()) {
                if (k.width == "scalar") continue;
                EXPECT_EQ(k.run(batch).hits, scalar[k.variant].hits) << k.variant << " set " << which << " R/s " << ratio;
            }
        }
    }
}

}  // namespace
}  // namespace ivm::accuracy

namespace ivm::accuracy {
namespace {

// `ivm bench accuracy` writes its three outputs (atomically: --force to replace) and the JSON has every
// variant and scale; --quick keeps this a smoke run.
TEST(AccuracyCommand, QuickRunWritesTheReport) {
    test::TempDir tmp("bench_accuracy");
    const std::string dir = tmp.path().string();
    const std::string json_path = dir + "/accuracy.json", md = dir + "/ACCURACY.md";
    const auto r = test::runCommand({test::ivmBinary(), "bench", "accuracy", "--quick", "--no-timing", "--json", json_path,
                                     "--markdown", md, "--plots", dir});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    std::ifstream in(json_path);
    const nlohmann::json doc = nlohmann::json::parse(in);
    EXPECT_EQ(doc["schema"], "ivm-accuracy/1");
    EXPECT_EQ(doc["scales"].size(), 8u);
    EXPECT_EQ(doc["variants"].size(), allVariants().size());
    EXPECT_TRUE(std::filesystem::exists(md));
    EXPECT_TRUE(std::filesystem::exists(dir + "/accuracy_frontier.svg"));
    EXPECT_TRUE(std::filesystem::exists(dir + "/accuracy_scale.svg"));
    // Existing outputs are refused without --force.
    EXPECT_EQ(test::runCommand({test::ivmBinary(), "bench", "accuracy", "--quick", "--no-timing", "--json", json_path})
                  .exit_code,
              4);
}

}  // namespace
}  // namespace ivm::accuracy


namespace ivm::accuracy {
namespace {

// The IVM variants' spawn rules (self_intersection.cpp: the offset is twice a first-order bound on the
// hit point's distance from the plane the test evaluates, plus the spawned ray's move back into the
// cluster frame and the evaluation of its own N and D). The claim is exact: a spawned ray never hits
// the triangle it left (pbrt-v4's re-intersection protocol). World-space peers use pbrt-v4's own rule,
// derived for its triangle test, not theirs; they are measured by `ivm bench accuracy`, not asserted.
std::vector<const Variant*> ivmFamily() {
    static const std::vector<Variant> all = allVariants();
    std::vector<const Variant*> out;
    for (const Variant& v : all)
        if (v.spawn != Spawn::kWorld32) out.push_back(&v);
    return out;
}

void expectNoSelfHits(const TriangleSet& set, const RaySet& primaries, const std::string& where) {
    SelfIntersectionOptions o;
    o.rays_per_hit = 32;
    for (const Variant* v : ivmFamily()) {
        const SelfIntersectionResult r = measureSelfIntersection(*v, set, primaries, o);
        // Spawning from something (IVM9 on the needle hits only a few: its q' is summed from rounded rows).
        EXPECT_GT(r.hits, 0u) << v->name << " " << where;
        EXPECT_EQ(r.not_reproduced, 0u) << v->name << " " << where;  // the rule redoes the variant's arithmetic
        EXPECT_EQ(r.self_hits, 0u) << v->name << " " << where;
    }
}

TEST(AccuracySelfIntersection, DerivedOffsetLeavesNoSelfHitsAtEveryScale) {
    for (const double ratio : {1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7}) {
        const TriangleSet set = terrainAt({ratio, 1.0}, 8);
        const RaySet primaries = spawnPrimaries(set, 150, 61 + static_cast<uint64_t>(std::log10(ratio)));
        expectNoSelfHits(set, primaries, "at R/s " + std::to_string(ratio));
        // The metric has teeth: from the computed hit point itself, and with a hundredth of the derived
        // offset, the float32 IVM forms do hit their own triangle (thousands of times at these sizes in
        // `ivm bench accuracy`'s exploration; at 1/10 the plain IVM12 still had none: the bound is within
        // 10x to 100x of what these rays need).
        SelfIntersectionOptions small;
        small.rays_per_hit = 32;
        small.offset_scale = 0.01;
        const SelfIntersectionResult r = measureSelfIntersection(variant("ivm12_local"), set, primaries, small);
        EXPECT_GT(r.self_hits_raw, 0u) << ratio;
        EXPECT_GT(r.self_hits, 0u) << ratio;
    }
}

TEST(AccuracySelfIntersection, DerivedOffsetOnBadlyShapedAndPlacedTriangles) {
    const std::vector<std::array<double, 9>> tris = badlyShapedAndPlacedTriangles();
    for (size_t i = 0; i < tris.size(); ++i) {
        const TriangleSet set = fromTriangles({tris[i]});
        expectNoSelfHits(set, spawnPrimaries(set, 150, 71 + i), "triangle " + std::to_string(i));
    }
}

// What the offset costs: the IVM's bound scales with the cluster frame, pbrt-v4's world-space bound with
// the coordinates (gamma_7 |p|), so far from the origin a ray spawned with the closest-approach IVM rule
// starts orders of magnitude nearer its surface. (At R/s = 1 it is the other way round: the cluster
// frame's extent exceeds the world coordinates there.)
TEST(AccuracySelfIntersection, IvmOffsetStaysSmallFarFromTheOrigin) {
    for (const double ratio : {1e3, 1e5, 1e7}) {
        const TriangleSet set = terrainAt({ratio, 1.0}, 8);
        const RaySet primaries = spawnPrimaries(set, 100, 81);
        SelfIntersectionOptions o;
        o.rays_per_hit = 2;
        const SelfIntersectionResult ivm = measureSelfIntersection(variant("ivm12_ray_reorigin"), set, primaries, o);
        const SelfIntersectionResult mt = measureSelfIntersection(variant("moller_trumbore"), set, primaries, o);
        // gamma_7 R is 4.2e-7 R: at R = 1e3, 4.2e-4 s; the IVM offset is ~2e-5 s at every scale.
        EXPECT_LT(ivm.offset.max, mt.offset.median) << ratio;
        EXPECT_LT(ivm.offset.max, 1e-4) << ratio;
    }
}

}  // namespace
}  // namespace ivm::accuracy
