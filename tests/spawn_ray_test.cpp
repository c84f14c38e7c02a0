// spawnRay (tracer/spawn_ray.h) through the Tracer itself: rays spawned off the tracer's hits, in
// random directions, never hit the triangle they left (pbrt-v4's re-intersection protocol, with the
// primary rays starting 1e-8 .. 1e8 from their targets), on terrains from R/s = 1 to 1e7. The bound is
// derived (spawn_ray.h); accuracy_test.cpp's AccuracySelfIntersection tests show it is within 10x to
// 100x of what these rays need. Exact claims, no tolerance.
#include "spawn_ray.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "convert.h"
#include "tracer.h"
#include "triangle_set.h"
#include "writer.h"

namespace ivm {
namespace {

struct ConvertedTerrain {
    std::vector<double> positions;
    std::vector<uint32_t> indices;
    std::vector<uint8_t> bytes;
    ivm_file file;
};

// A 16 x 16-cell terrain of cell size 1 at distance R from the world origin, converted with the
// default settings (per-cluster origins, IVM12, BVHN).
void convertTerrain(double R, ConvertedTerrain* out) {
    const double c[3] = {R * 0.48, R * 0.6, R * -0.64};
    accuracy::terrain(c, 1.0, 16, &out->positions, &out->indices);
    SourceMesh src;
    src.positions = out->positions;
    src.indices = out->indices;
    PreparedMesh pm;
    ConvertStats stats;
    std::string error;
    ASSERT_TRUE(prepareMesh(src, ConvertSettings(), &pm, &stats, &error)) << error;
    out->bytes = serializeIvm(pm, &error);
    ASSERT_FALSE(out->bytes.empty()) << error;
    ASSERT_EQ(ivm_parse(out->bytes.data(), out->bytes.size(), &out->file, nullptr), IVM_OK);
    ASSERT_EQ(ivm_validate(&out->file, IVM_CHECK_ALL, nullptr), IVM_OK);
}

void randomUnit(std::mt19937_64& rng, double w[3]) {
    std::normal_distribution<double> g;
    double l = 0;
    do {
        l = 0;
        for (int k = 0; k < 3; ++k) {
            w[k] = g(rng);
            l += w[k] * w[k];
        }
    } while (l < 1e-12);
    for (int k = 0; k < 3; ++k) w[k] /= std::sqrt(l);
}

TEST(SpawnRay, SpawnedRaysNeverHitTheTriangleTheyLeft) {
    for (const double R : {1.0, 1e3, 1e5, 1e7}) {
        ConvertedTerrain terrain;
        convertTerrain(R, &terrain);
        if (HasFatalFailure()) return;
        const Tracer tracer(terrain.file);
        std::mt19937_64 rng(static_cast<uint64_t>(std::log10(R)) + 3);
        std::uniform_int_distribution<size_t> pick(0, terrain.indices.size() / 3 - 1);
        std::uniform_real_distribution<double> u01(0, 1), logd(std::log(1e-8), std::log(1e8));
        size_t hits = 0, spawned = 0, self_hits = 0;
        double worst_offset = 0;
        for (int i = 0; i < 300; ++i) {
            const size_t t = pick(rng);
            double b1 = u01(rng), b2 = u01(rng);
            if (b1 + b2 > 1) b1 = 1 - b1, b2 = 1 - b2;
            const double b[3] = {1 - b1 - b2, b1, b2};
            double aim[3] = {0, 0, 0}, w[3];
            for (int j = 0; j < 3; ++j)
                for (int k = 0; k < 3; ++k) aim[k] += b[j] * terrain.positions[3 * terrain.indices[3 * t + j] + k];
            randomUnit(rng, w);
            const double dist = std::exp(logd(rng));
            Ray ray;
            for (int k = 0; k < 3; ++k) {
                ray.origin[k] = aim[k] - dist * w[k];
                ray.dir[k] = aim[k] - ray.origin[k];
            }
            const Hit hit = tracer.intersect(ray);
            if (!hit.valid()) continue;
            ++hits;
            for (int j = 0; j < 32; ++j) {
                double dir[3];
                randomUnit(rng, dir);
                Ray out;
                ASSERT_TRUE(spawnRay(terrain.file, ray, hit, dir, &out));
                ++spawned;
                double gap = 0;
                for (int k = 0; k < 3; ++k) {
                    // The tracer traces the float32 direction (toMeshFrame): its hit point is on that line.
                    const double p = ray.origin[k] + hit.t * double(static_cast<float>(ray.dir[k]));
                    gap = std::fmax(gap, std::fabs(out.origin[k] - p));
                }
                worst_offset = std::fmax(worst_offset, gap);
                if (tracer.intersect(out).triangle == hit.triangle) ++self_hits;
            }
        }
        EXPECT_GT(hits, 200u) << R;  // most primary rays hit (a few miss by rounding at a corner)
        EXPECT_EQ(self_hits, 0u) << "R/s " << R << ", " << spawned << " spawned";
        // The spawned origin stays at the cluster frame's scale from the hit at every R: the study's
        // closest-approach offsets are at most 2.6e-5 s (docs/ACCURACY.md); 1e-4 leaves 4x for the hit
        // point's own t error in world coordinates.
        EXPECT_LT(worst_offset, 1e-4) << R;
    }
}

}  // namespace
}  // namespace ivm
