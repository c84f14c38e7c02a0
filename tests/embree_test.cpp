// The reference tracer against Embree 3 (the peer tracer), which traces the same triangles as float32
// world-space vertices. Skipped when the build has no Embree.
#include <gtest/gtest.h>

#ifdef IVM_HAVE_EMBREE
#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "support/tracer_meshes.h"
#include "tracer.h"
#endif

namespace ivm {
namespace {

#ifdef IVM_HAVE_EMBREE

// One Embree scene over the non-degenerate triangles of a file; primID -> file slot.
class EmbreeScene {
public:
    explicit EmbreeScene(const ivm_file& f) {
        device_ = rtcNewDevice("threads=1");
        scene_ = rtcNewScene(device_);
        rtcSetSceneFlags(scene_, RTC_SCENE_FLAG_ROBUST);
        RTCGeometry g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
        for (uint32_t c = 0; c < f.cluster_count; ++c) {
            const ivm_cluster& cl = f.clusters[c];
            for (uint32_t s = cl.first_triangle; s < cl.first_triangle + cl.triangle_count; ++s)
                if (!(f.triangle_flags[s] & IVM_TRI_DEGENERATE)) {
                    slots_.push_back(s);
                    clusters_.push_back(c);
                }
        }
        auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                             3 * sizeof(float), 3 * slots_.size()));
        auto* idx = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                  3 * sizeof(unsigned), slots_.size()));
        for (size_t i = 0; i < slots_.size(); ++i)
            for (int j = 0; j < 3; ++j) {
                double p[3];
                test::worldVertex(f, clusters_[i], f.indices[3ull * slots_[i] + j], p);
                for (int k = 0; k < 3; ++k) v[9 * i + 3 * j + k] = static_cast<float>(p[k]);
                idx[3 * i + j] = static_cast<unsigned>(3 * i + j);
            }
        rtcCommitGeometry(g);
        rtcAttachGeometry(scene_, g);
        rtcReleaseGeometry(g);
        rtcCommitScene(scene_);
    }
    ~EmbreeScene() {
        rtcReleaseScene(scene_);
        rtcReleaseDevice(device_);
    }
    // File slot of the closest hit and its t, or UINT32_MAX.
    uint32_t intersect(const Ray& r, float* t) const {
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        RTCRayHit rh;
        rh.ray.org_x = static_cast<float>(r.origin[0]);
        rh.ray.org_y = static_cast<float>(r.origin[1]);
        rh.ray.org_z = static_cast<float>(r.origin[2]);
        rh.ray.dir_x = static_cast<float>(r.dir[0]);
        rh.ray.dir_y = static_cast<float>(r.dir[1]);
        rh.ray.dir_z = static_cast<float>(r.dir[2]);
        rh.ray.tnear = static_cast<float>(r.tnear);
        rh.ray.tfar = std::isinf(r.tfar) ? INFINITY : static_cast<float>(r.tfar);
        rh.ray.time = 0;
        rh.ray.mask = ~0u;
        rh.ray.id = 0;
        rh.ray.flags = 0;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(scene_, &ctx, &rh);
        if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return UINT32_MAX;
        *t = rh.ray.tfar;
        return slots_[rh.hit.primID];
    }

private:
    RTCDevice device_;
    RTCScene scene_;
    std::vector<uint32_t> slots_, clusters_;
};

std::vector<Ray> rays(const double c[3], size_t n, uint32_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> uni(-1, 1);
    std::vector<Ray> out(n);
    for (Ray& r : out) {
        double o[3], l = 0, dl = 0;
        for (double& x : o) {
            x = uni(rng);
            l += x * x;
        }
        l = std::sqrt(l);
        for (int k = 0; k < 3; ++k) {
            r.origin[k] = c[k] + 3 * o[k] / l;
            r.dir[k] = c[k] + 1.3 * uni(rng) - r.origin[k];
            dl += r.dir[k] * r.dir[k];
        }
        for (double& x : r.dir) x /= std::sqrt(dl);
    }
    return out;
}

struct Counts {
    size_t n = 0, agree = 0, same = 0, both = 0;
    double max_t = 0, max_t_cos = 0;  // relative t difference, and times |cos| of the incidence
};

Counts compareWithEmbree(const double center[3], const double translation[3], uint32_t seed) {
    auto tris = test::icosphere(4, center, 1.0);
    test::BuildOptions opt;
    for (int k = 0; k < 3; ++k) opt.translation[k] = translation[k];
    test::LoadedFile lf;
    EXPECT_TRUE(test::load(test::buildMesh(tris, opt), &lf));
    const Tracer tracer(lf.file);
    const EmbreeScene embree(lf.file);
    double world_center[3];
    for (int k = 0; k < 3; ++k) world_center[k] = translation[k] + center[k];
    Counts c;
    for (const Ray& r : rays(world_center, 50000, seed)) {
        ++c.n;
        const Hit h = tracer.intersect(r);
        float te = 0;
        const uint32_t e = embree.intersect(r, &te);
        c.agree += h.valid() == (e != UINT32_MAX);
        if (!h.valid() || e == UINT32_MAX) continue;
        ++c.both;
        c.same += h.triangle == e;
        const double rel = std::fabs(h.t - te) / h.t;
        double cosine = 0;
        for (int k = 0; k < 3; ++k) cosine += h.normal[k] * r.dir[k];
        c.max_t = std::max(c.max_t, rel);
        c.max_t_cos = std::max(c.max_t_cos, rel * std::fabs(cosine));
    }
    return c;
}

TEST(Embree, SameHitsNearTheOrigin) {
    const double c[3] = {0.2, -0.1, 0.3}, zero[3] = {0, 0, 0};
    const Counts r = compareWithEmbree(c, zero, 21);
    std::printf("[ embree near origin ] rays %zu, hit/miss agree %.4f%%, same triangle %.4f%% of %zu, max t rel diff %.3g "
                "(x |cos| %.3g)\n",
                r.n, 100.0 * r.agree / r.n, 100.0 * r.same / r.both, r.both, r.max_t, r.max_t_cos);
    EXPECT_GE(double(r.agree) / r.n, 0.9999);
    EXPECT_GE(double(r.same) / r.both, 0.9999);
    // Both compute t in float32; each error grows as 1/|cos| at grazing incidence.
    EXPECT_LE(r.max_t, 2e-5);
    EXPECT_LE(r.max_t_cos, 2e-6);
}

TEST(Embree, FarFromTheOriginFloatWorldVerticesLoseWhatClustersKeep) {
    // At 1e6 float32 world vertices are 0.0625 apart, so Embree traces a visibly different mesh; the
    // .ivm tracer still matches the float64 reference (tracer_test). Reported, with a loose check that
    // the two still mostly agree.
    const double c[3] = {0, 0, 0}, far[3] = {1.0e6 + 0.3, -0.7e6, 0.5e6};
    const Counts r = compareWithEmbree(c, far, 22);
    std::printf("[ embree at 1e6 ] rays %zu, hit/miss agree %.4f%%, same triangle %.4f%% of %zu, max t rel diff %.3g\n",
                r.n, 100.0 * r.agree / r.n, 100.0 * r.same / r.both, r.both, r.max_t);
    EXPECT_GE(double(r.agree) / r.n, 0.9);
}

#else
TEST(Embree, SameHitsNearTheOrigin) { GTEST_SKIP() << "built without Embree 3"; }
#endif

}  // namespace
}  // namespace ivm
