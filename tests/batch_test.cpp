// Batches of ray queries (tracer/batch.h): the same answers as the Tracer one ray at a time and as the
// float64 brute force, the same bytes for any thread count, bad rays counted as misses.
#include "batch.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <thread>

#include <gtest/gtest.h>

#include "support/random_rays.h"
#include "support/tracer_meshes.h"

namespace ivm {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

// A sphere of 5120 triangles far from the origin (the frame's translation), loaded once.
class Batch : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        const double center[3] = {0.3, -0.2, 0.1};
        test::BuildOptions options;
        const double translation[3] = {1.2e5, -6.5e5, 9.9e5};
        for (int k = 0; k < 3; ++k) {
            options.translation[k] = translation[k];
            world_center_[k] = translation[k] + center[k];
        }
        file_ = new test::LoadedFile;
        ASSERT_TRUE(test::load(test::buildMesh(test::icosphere(4, center, 1.0), options), file_));
        tracer_ = new Tracer(file_->file);
    }
    static void TearDownTestSuite() {
        delete tracer_;
        delete file_;
    }
    static std::vector<RayRecord> rays(size_t n, uint32_t seed) {
        return test::randomRayRecords(world_center_, 1.0, n, seed);
    }
    static test::LoadedFile* file_;
    static Tracer* tracer_;
    static double world_center_[3];
};
test::LoadedFile* Batch::file_ = nullptr;
Tracer* Batch::tracer_ = nullptr;
double Batch::world_center_[3];

TEST_F(Batch, ClosestHitsAreTheTracersAndTheReferences) {
    const std::vector<RayRecord> in = rays(20000, 41);
    std::vector<HitRecord> out(in.size());
    BatchStats stats;
    intersectBatch(*tracer_, in.data(), in.size(), out.data(), {}, &stats);
    uint64_t hits = 0, agree = 0, same_prim = 0, both = 0;
    double max_t_rel = 0;
    for (size_t i = 0; i < in.size(); ++i) {
        const Hit h = tracer_->intersect(toRay(in[i]));
        const HitRecord& r = out[i];
        // Exactly the single-ray answer, rounded to float32 once.
        if (h.valid()) {
            ++hits;
            EXPECT_EQ(r.t, static_cast<float>(h.t));
            EXPECT_EQ(r.u, h.u);
            EXPECT_EQ(r.v, h.v);
            EXPECT_EQ(r.prim, h.source_triangle);
        } else {
            EXPECT_EQ(r.t, kInf);
            EXPECT_EQ(r.prim, kNoHit);
            EXPECT_EQ(r.u, 0.0f);
            EXPECT_EQ(r.v, 0.0f);
        }
        const Ray ray = toRay(in[i]);
        const test::RefHit ref = test::referenceIntersect(file_->file, ray.origin, ray.dir, ray.tnear, ray.tfar);
        agree += ref.hit == (r.prim != kNoHit);
        if (ref.hit && r.prim != kNoHit) {
            ++both;
            same_prim += file_->file.source_triangles[ref.triangle] == r.prim;
            max_t_rel = std::max(max_t_rel, std::fabs(r.t - ref.t) / ref.t);
        }
    }
    EXPECT_EQ(stats.rays, in.size());
    EXPECT_EQ(stats.hits, hits);
    EXPECT_EQ(stats.invalid_rays, 0u);
    EXPECT_GT(hits, in.size() / 4);  // the rays are aimed so that roughly half hit
    // docs/tracer.md: 100 % hit/miss and triangle agreement on random rays of this sphere; one
    // disagreement in 10^4 is allowed for a ray through an edge. t: the tracer's 4e-6 bound plus the
    // float32 rounding of the record (6e-8).
    EXPECT_GE(double(agree) / in.size(), 0.9999);
    EXPECT_GE(double(same_prim) / both, 0.9999);
    EXPECT_LE(max_t_rel, 4.1e-6);
}

// What intersectBatch calls: intersect's hit, field for field, but for the normal, which stays zero.
TEST_F(Batch, IntersectWithoutNormalIsIntersectLessTheNormal) {
    const std::vector<RayRecord> in = rays(5000, 43);
    uint64_t hits = 0;
    for (const RayRecord& rec : in) {
        TraceCounters with, without;
        const Hit h = tracer_->intersect(toRay(rec), &with);
        const Hit w = tracer_->intersectWithoutNormal(toRay(rec), &without);
        hits += h.valid();
        EXPECT_EQ(std::memcmp(&h.t, &w.t, sizeof h.t), 0);
        EXPECT_EQ(h.u, w.u);
        EXPECT_EQ(h.v, w.v);
        EXPECT_EQ(h.triangle, w.triangle);
        EXPECT_EQ(h.source_triangle, w.source_triangle);
        EXPECT_EQ(h.cluster, w.cluster);
        for (int k = 0; k < 3; ++k) EXPECT_EQ(w.normal[k], 0.0f);
        EXPECT_EQ(with.node_visits, without.node_visits);
        EXPECT_EQ(with.triangle_tests, without.triangle_tests);
    }
    EXPECT_GT(hits, in.size() / 4);  // the rays are aimed so that roughly half hit
}

// The batches' path (Tracer::intersectRecords, occludedRecords: a run of records set up from their
// floats) gives the per-ray answer's record, byte for byte, on every path this CPU has, bad rays
// included, for a count that is not a multiple of the run.
TEST_F(Batch, RecordRunsGiveTheRayByRayRecordsOnEveryPath) {
    std::vector<RayRecord> in = rays(3001, 47);
    in[5].origin[1] = std::numeric_limits<float>::quiet_NaN();
    in[70].dir[2] = kInf;
    in[71].tmin = in[71].tmax = 0.5f;
    in[72].tmax = std::numeric_limits<float>::quiet_NaN();
    for (TracePath path : {TracePath::kScalar, TracePath::kAvx2, TracePath::kAvx512}) {
        if (!tracePathSupported(path)) continue;
        Tracer::Settings s;
        s.path = path;
        const Tracer tracer(file_->file, s);
        std::vector<HitRecord> out(in.size());
        const uint64_t hits = tracer.intersectRecords(in.data(), in.size(), out.data());
        uint64_t expected_hits = 0, same = 0;
        for (size_t i = 0; i < in.size(); ++i) {
            const Hit h = tracer.intersectWithoutNormal(toRay(in[i]));
            expected_hits += h.valid();
            const HitRecord r = toHitRecord(h);
            same += std::memcmp(&r, &out[i], sizeof r) == 0;
        }
        EXPECT_EQ(same, in.size()) << tracePathName(path);
        EXPECT_EQ(hits, expected_hits) << tracePathName(path);
        EXPECT_GT(hits, in.size() / 4);  // the rays are aimed so that roughly half hit
        for (size_t i : {5, 70, 71, 72}) EXPECT_EQ(out[i].prim, kNoHit) << i;
        // The same for occlusion: occludedRecords against occluded ray by ray.
        const uint64_t occluded = tracer.occludedRecords(in.data(), in.size(), out.data());
        uint64_t expected_occluded = 0;
        same = 0;
        for (size_t i = 0; i < in.size(); ++i) {
            const bool o = tracer.occluded(toRay(in[i]));
            expected_occluded += o;
            const HitRecord r = toOcclusionRecord(o);
            same += std::memcmp(&r, &out[i], sizeof r) == 0;
        }
        EXPECT_EQ(same, in.size()) << tracePathName(path);
        EXPECT_EQ(occluded, expected_occluded) << tracePathName(path);
        EXPECT_EQ(occluded, hits);  // the closest hit exists iff some hit does
        for (size_t i : {5, 70, 71, 72}) EXPECT_EQ(out[i].t, kInf) << i;
    }
}

TEST_F(Batch, SameBytesForAnyThreadCount) {
    const std::vector<RayRecord> in = rays(30000, 42);
    std::vector<HitRecord> one(in.size()), two(in.size()), all(in.size());
    BatchStats s1, s2, sa;
    intersectBatch(*tracer_, in.data(), in.size(), one.data(), {1}, &s1);
    intersectBatch(*tracer_, in.data(), in.size(), two.data(), {2}, &s2);
    intersectBatch(*tracer_, in.data(), in.size(), all.data(), {0}, &sa);
    EXPECT_EQ(0, std::memcmp(one.data(), two.data(), one.size() * sizeof(HitRecord)));
    EXPECT_EQ(0, std::memcmp(one.data(), all.data(), one.size() * sizeof(HitRecord)));
    EXPECT_EQ(s1.hits, s2.hits);
    EXPECT_EQ(s1.hits, sa.hits);
    occludedBatch(*tracer_, in.data(), in.size(), one.data(), {1}, &s1);
    occludedBatch(*tracer_, in.data(), in.size(), two.data(), {2}, &s2);
    EXPECT_EQ(0, std::memcmp(one.data(), two.data(), one.size() * sizeof(HitRecord)));
    EXPECT_EQ(s1.hits, s2.hits);
}

TEST_F(Batch, ConcurrentBatchesOnOneTracerAgree) {
    // Two callers share one Tracer, each running its own multithreaded batch at the same time.
    const std::vector<RayRecord> in = rays(20000, 46);
    std::vector<HitRecord> alone(in.size()), a(in.size()), b(in.size());
    intersectBatch(*tracer_, in.data(), in.size(), alone.data(), {1});
    std::thread first([&] { intersectBatch(*tracer_, in.data(), in.size(), a.data(), {2}); });
    std::thread second([&] { intersectBatch(*tracer_, in.data(), in.size(), b.data(), {2}); });
    first.join();
    second.join();
    EXPECT_EQ(0, std::memcmp(alone.data(), a.data(), a.size() * sizeof(HitRecord)));
    EXPECT_EQ(0, std::memcmp(alone.data(), b.data(), b.size() * sizeof(HitRecord)));
}

TEST_F(Batch, OcclusionRecordsFollowTheAnyHitQuery) {
    std::vector<RayRecord> in = rays(20000, 43);
    // Shadow rays that stop short: tmax cuts some of them before the sphere.
    for (size_t i = 0; i < in.size(); i += 2) in[i].tmax = 2.5f;
    std::vector<HitRecord> out(in.size());
    BatchStats stats;
    occludedBatch(*tracer_, in.data(), in.size(), out.data(), {}, &stats);
    uint64_t occluded = 0;
    for (size_t i = 0; i < in.size(); ++i) {
        const Ray ray = toRay(in[i]);
        const bool expected = tracer_->occluded(ray);
        // Occluded exactly when a closest hit exists in the same interval.
        EXPECT_EQ(expected, tracer_->intersect(ray).valid()) << i;
        EXPECT_EQ(out[i].t, expected ? -kInf : kInf) << i;
        EXPECT_EQ(out[i].u, 0.0f);
        EXPECT_EQ(out[i].v, 0.0f);
        EXPECT_EQ(out[i].prim, kNoHit);
        occluded += expected;
    }
    EXPECT_EQ(stats.hits, occluded);
    EXPECT_GT(occluded, 0u);
    EXPECT_LT(occluded, in.size());
}

TEST_F(Batch, BadRaysAreCountedMisses) {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    std::vector<RayRecord> in = rays(8, 44);
    in[0].origin[1] = nan;
    in[1].dir[2] = kInf;
    in[2].tmin = nan;
    in[3].tmax = nan;
    in[4].origin[0] = -kInf;
    in[5].dir[0] = in[5].dir[1] = in[5].dir[2] = 0;  // valid, hits nothing
    in[6].tmin = 10, in[6].tmax = 1;                  // valid, empty interval
    // in[7] stays a normal ray.
    std::vector<HitRecord> out(in.size());
    BatchStats stats;
    intersectBatch(*tracer_, in.data(), in.size(), out.data(), {}, &stats);
    EXPECT_EQ(stats.invalid_rays, 5u);
    for (size_t i = 0; i < 7; ++i) {
        EXPECT_EQ(out[i].t, kInf) << i;
        EXPECT_EQ(out[i].prim, kNoHit) << i;
        if (i < 5) EXPECT_FALSE(isValidRay(in[i])) << i;
    }
    EXPECT_TRUE(isValidRay(in[5]) && isValidRay(in[6]) && isValidRay(in[7]));
    BatchStats occlusion_stats;
    occludedBatch(*tracer_, in.data(), in.size(), out.data(), {}, &occlusion_stats);
    EXPECT_EQ(occlusion_stats.invalid_rays, 5u);
    for (size_t i = 0; i < 7; ++i) EXPECT_EQ(out[i].t, kInf) << i;
}

TEST_F(Batch, EmptyBatchAndTheCpuBackend) {
    BatchStats stats;
    intersectBatch(*tracer_, nullptr, 0, nullptr, {}, &stats);
    EXPECT_EQ(stats.rays, 0u);
    const std::vector<RayRecord> in = rays(5000, 45);
    std::vector<HitRecord> direct(in.size()), via(in.size());
    intersectBatch(*tracer_, in.data(), in.size(), direct.data());
    BackendOptions options;
    options.threads = 2;
    const auto backend = makeCpuBackend(file_->file, options);
    EXPECT_STREQ(backend->name(), "cpu");
    backend->intersect(in.data(), in.size(), via.data(), nullptr);
    EXPECT_EQ(0, std::memcmp(direct.data(), via.data(), direct.size() * sizeof(HitRecord)));
    occludedBatch(*tracer_, in.data(), in.size(), direct.data());
    backend->occluded(in.data(), in.size(), via.data(), nullptr);
    EXPECT_EQ(0, std::memcmp(direct.data(), via.data(), direct.size() * sizeof(HitRecord)));
}

}  // namespace
}  // namespace ivm
