// The Vulkan tracer (gpu/) against the CPU one, on whatever Vulkan device is here: in CI that is
// Mesa's lavapipe (mesa-vulkan-drivers, from scripts/setup.sh).
//
// Without a device every test here skips with the reason, unless IVM_REQUIRE_VULKAN is set or
// lavapipe's driver file is installed: then a missing device is a failure, so that a broken Vulkan
// setup in CI cannot pass as a silent skip.
#include <gtest/gtest.h>

#ifdef IVM_HAVE_VULKAN

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "convert.h"
#include "record_intersect.h"
#include "record_pairs.h"
#include "render.h"
#include "support/random_rays.h"
#include "support/run_command.h"
#include "support/simple_bvh.h"
#include "support/temp_dir.h"
#include "stages/stages.h"
#include "support/tracer_meshes.h"
#include "tracer.h"
#include "traverse.h"
#include "vulkan_render.h"
#include "vulkan_tracer.h"
#include "watertight_ivm.h"

namespace ivm {
namespace {

using test::BuildOptions;
using test::LoadedFile;

// Where lavapipe's driver manifest lies when mesa-vulkan-drivers is installed.
bool lavapipeInstalled() {
    std::error_code ec;
    for (const char* dir : {"/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d"})
        for (const auto& e : std::filesystem::directory_iterator(dir, ec))
            if (e.path().filename().string().rfind("lvp_icd", 0) == 0) return true;
    return false;
}

// The one context of this test binary, or null with the reason.
const gpu::Context* sharedContext(std::string* why) {
    static std::string reason;
    static std::unique_ptr<gpu::Context> context = [] {
        try {
            auto c = std::make_unique<gpu::Context>();
            std::printf("[ vulkan ] device: %s (%s, Vulkan %s)\n", c->device().name.c_str(), c->device().type.c_str(),
                        c->device().api_version.c_str());
            return c;
        } catch (const std::exception& e) {
            reason = e.what();
            return std::unique_ptr<gpu::Context>();
        }
    }();
    *why = reason;
    return context.get();
}

#define IVM_NEED_VULKAN()                                                                                  \
    do {                                                                                                   \
        std::string why_;                                                                                  \
        if (!sharedContext(&why_)) {                                                                       \
            if (std::getenv("IVM_REQUIRE_VULKAN") || lavapipeInstalled())                                   \
                FAIL() << "no Vulkan device although one is required (IVM_REQUIRE_VULKAN or lavapipe installed): " \
                       << why_;                                                                            \
            GTEST_SKIP() << "no Vulkan device: " << why_;                                                  \
        }                                                                                                  \
    } while (0)

// ---- the triangle test, GLSL against C++ ----------------------------------------------------------

// nextUp / nextDown: tracer/trace_data.h's (through traverse.h), the same as std::nextafter towards +-inf.

// Hard cases for one record, in its (single) cluster's frame: rays through its vertices and edge
// midpoints and just inside/outside its edges, along an edge in its plane, parallel to its plane,
// with the hit exactly at tnear or tfar or one ulp inside, starting on the triangle, along the axes
// (zero direction components), from behind, from far away, and with denormal direction components.
enum Category { kVertex, kEdge, kNearEdge, kInPlane, kParallel, kTightRange, kOnSurface, kAxis, kBehind, kFar, kDenormal, kCategories };
const char* const kCategoryNames[] = {"vertex", "edge",    "near-edge", "in-plane", "parallel", "tight-range",
                                      "on-surface", "axis", "behind",   "far",      "denormal"};

struct HardRay {
    gpu::PairRay ray;
    Category category;
};

void addRay(std::vector<HardRay>* out, Category c, const double o[3], const double d[3], float tnear = 0,
            float tfar = INFINITY) {
    HardRay h;
    for (int k = 0; k < 3; ++k) {
        h.ray.origin[k] = static_cast<float>(o[k]);
        h.ray.dir[k] = static_cast<float>(d[k]);
    }
    h.ray.tnear = tnear;
    h.ray.tfar = tfar;
    h.category = c;
    out->push_back(h);
}

std::vector<HardRay> hardRays(const ivm_file& f, uint32_t slot, std::mt19937_64& rng) {
    std::vector<HardRay> out;
    double v[3][3], n[3], centroid[3], e1[3], e2[3], len = 0;
    for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) v[j][k] = f.positions[3ull * f.indices[3ull * slot + j] + k];
    for (int k = 0; k < 3; ++k) {
        e1[k] = v[1][k] - v[0][k];
        e2[k] = v[2][k] - v[0][k];
        centroid[k] = (v[0][k] + v[1][k] + v[2][k]) / 3;
    }
    n[0] = e1[1] * e2[2] - e1[2] * e2[1];
    n[1] = e1[2] * e2[0] - e1[0] * e2[2];
    n[2] = e1[0] * e2[1] - e1[1] * e2[0];
    double nl = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (int j = 0; j < 3; ++j) {
        double l = 0;
        for (int k = 0; k < 3; ++k) l += (v[(j + 1) % 3][k] - v[j][k]) * (v[(j + 1) % 3][k] - v[j][k]);
        len = std::max(len, std::sqrt(l));
    }
    for (double& x : n) x /= nl;
    std::uniform_real_distribution<double> uni(-1, 1);
    auto eye = [&](double height, double* o) {  // above the plane on the normal's side or below
        for (int k = 0; k < 3; ++k) o[k] = centroid[k] + height * len * n[k] + 0.7 * len * uni(rng);
    };
    auto towards = [&](Category c, const double* o, const double* target, float tnear = 0, float tfar = INFINITY) {
        double d[3];
        for (int k = 0; k < 3; ++k) d[k] = target[k] - o[k];
        addRay(&out, c, o, d, tnear, tfar);
    };
    double o[3];
    for (double side : {1.5, -1.5}) {
        eye(side, o);
        for (int j = 0; j < 3; ++j) towards(kVertex, o, v[j]);
        for (int j = 0; j < 3; ++j) {
            double m[3], in[3], outp[3];
            for (int k = 0; k < 3; ++k) {
                const double a = v[j][k], b = v[(j + 1) % 3][k], c = v[(j + 2) % 3][k];
                m[k] = static_cast<float>(0.5 * (a + b));  // the float midpoint
                in[k] = m[k] + 1e-7 * (c - m[k]);
                outp[k] = m[k] - 1e-7 * (c - m[k]);
            }
            towards(kEdge, o, m);
            towards(kNearEdge, o, in);
            towards(kNearEdge, o, outp);
        }
    }
    // In the plane: along each edge (from beyond its start) and across the triangle.
    for (int j = 0; j < 3; ++j) {
        const double* a = v[j];
        const double* b = v[(j + 1) % 3];
        double start[3], d[3];
        for (int k = 0; k < 3; ++k) {
            d[k] = b[k] - a[k];
            start[k] = a[k] - d[k];
        }
        addRay(&out, kInPlane, start, d);
        for (int k = 0; k < 3; ++k) start[k] = centroid[k] - 2 * (v[j][k] - centroid[k]);
        towards(kInPlane, start, centroid);
    }
    // Parallel to the plane, just above it and exactly in it.
    for (double h : {1e-3, 1e-6, 0.0}) {
        double s[3], d[3];
        for (int k = 0; k < 3; ++k) {
            s[k] = centroid[k] + h * len * n[k] - e1[k];
            d[k] = e1[k];
        }
        addRay(&out, kParallel, s, d);
    }
    // The hit at the ends of the range: t computed by the C++ test itself.
    eye(2.0, o);
    {
        gpu::PairRay probe;
        for (int k = 0; k < 3; ++k) {
            probe.origin[k] = static_cast<float>(o[k]);
            probe.dir[k] = static_cast<float>(centroid[k] - o[k]);
        }
        RecordHit rh;
        if (intersectRecord(f.records + uint64_t(slot) * f.record_floats, f.record_format == IVM_RECORD_IVM12,
                            probe.origin, probe.dir, 0, INFINITY, &rh) == kRecordHit) {
            double d[3];
            for (int k = 0; k < 3; ++k) d[k] = probe.dir[k];
            const float t = rh.t;
            addRay(&out, kTightRange, o, d, 0, t);            // t == tfar: miss
            addRay(&out, kTightRange, o, d, t, INFINITY);     // t == tnear: miss
            addRay(&out, kTightRange, o, d, 0, nextUp(t));    // one ulp inside: hit
            addRay(&out, kTightRange, o, d, nextDown(t), INFINITY);
            addRay(&out, kTightRange, o, d, nextDown(t), nextUp(t));
        }
    }
    // Starting on the triangle (t = 0 up to rounding), leaving and entering.
    for (double s : {1.0, -1.0}) {
        double d[3];
        for (int k = 0; k < 3; ++k) d[k] = s * n[k] + 0.3 * e1[k] / len;
        addRay(&out, kOnSurface, centroid, d);
        addRay(&out, kOnSurface, v[1], d);
    }
    // Along the axes: two zero direction components.
    for (int axis = 0; axis < 3; ++axis)
        for (double s : {1.0, -1.0}) {
            double d[3] = {0, 0, 0}, s0[3];
            d[axis] = s;
            for (int k = 0; k < 3; ++k) s0[k] = centroid[k] - 3 * len * d[k];
            addRay(&out, kAxis, s0, d);
            for (int k = 0; k < 3; ++k) s0[k] = v[0][k] - 3 * len * d[k];  // through a vertex
            addRay(&out, kAxis, s0, d);
        }
    // From behind: the triangle is at negative t.
    eye(1.5, o);
    {
        double d[3];
        for (int k = 0; k < 3; ++k) d[k] = o[k] - centroid[k];
        addRay(&out, kBehind, o, d);
    }
    // From far away: large t, large q'.o.
    for (double far : {1e3, 1e6}) {
        double s[3];
        for (int k = 0; k < 3; ++k) s[k] = centroid[k] + far * len * (n[k] + 0.1 * uni(rng));
        towards(kFar, s, centroid);
        towards(kFar, s, v[2]);
    }
    // Denormal direction components: products below FLT_MIN, which Vulkan may flush to zero.
    for (float tiny : {1e-39f, -1e-39f, 1e-44f}) {
        eye(1.5, o);
        double d[3];
        for (int k = 0; k < 3; ++k) d[k] = centroid[k] - o[k];
        d[1] = tiny;
        addRay(&out, kDenormal, o, d);
    }
    return out;
}

// A single-cluster file (so that every ray is in every record's frame) of hard triangles: a sphere,
// an axis-aligned cube, slivers, needles, large and tiny triangles, and degenerates.
std::vector<test::Triangle> hardTriangles() {
    const double c1[3] = {0.3, -0.2, 0.1}, c2[3] = {2.5, 0.5, -1.0};
    std::vector<test::Triangle> tris = test::icosphere(1, c1, 1.0);
    const auto cube = test::tessellatedCube(2, c2, 0.75);
    tris.insert(tris.end(), cube.begin(), cube.end());
    tris.push_back({0, 0, 0, 1, 0, 0, 0.5, 1e-4, 0});           // sliver
    tris.push_back({0, 0, 1, 1e-3, 0, 1, 0.5e-3, 2.0, 1});      // needle
    tris.push_back({-1e3, -1e3, 5, 1e3, -1e3, 5, 0, 1e3, 5.5});  // large
    tris.push_back({1, 1, 1, 1 + 1e-3, 1, 1, 1, 1 + 1e-3, 1 + 1e-3});  // tiny
    tris.push_back({0.1, 0.2, 0.3, 0.7, -0.4, 0.9, -0.5, 0.6, 0.15});  // generic, no axis alignment
    test::insertDegenerates(&tris, 16);
    return tris;
}

void pairsAgree(uint32_t record_format) {
    IVM_NEED_VULKAN();
    std::string why;
    const gpu::Context& context = *sharedContext(&why);
    BuildOptions opt;
    opt.cluster_triangles = 1u << 20;  // one cluster
    opt.record_format = record_format;
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(hardTriangles(), opt), &lf));
    const ivm_file& f = lf.file;
    ASSERT_EQ(f.cluster_count, 1u);
    std::mt19937_64 rng(7);
    std::vector<HardRay> rays;
    for (uint32_t s = 0; s < f.triangle_count; ++s) {
        if (f.triangle_flags[s] & IVM_TRI_DEGENERATE) continue;
        auto r = hardRays(f, s, rng);
        rays.insert(rays.end(), r.begin(), r.end());
    }
    std::vector<gpu::PairRay> pair_rays;
    for (const HardRay& h : rays) pair_rays.push_back(h.ray);
    const std::vector<float> records(f.records, f.records + uint64_t(f.triangle_count) * f.record_floats);
    const auto gpu_results = gpu::intersectPairs(context, records, f.record_floats, pair_rays);

    const bool ivm12 = record_format == IVM_RECORD_IVM12;
    size_t mismatches[kCategories] = {}, pairs[kCategories] = {}, hits[kCategories] = {};
    std::map<uint32_t, size_t> codes;
    for (size_t r = 0; r < rays.size(); ++r)
        for (uint32_t s = 0; s < f.triangle_count; ++s) {
            const gpu::PairRay& pr = rays[r].ray;
            RecordHit rh;
            const uint32_t code = intersectRecord(f.records + uint64_t(s) * f.record_floats, ivm12, pr.origin, pr.dir,
                                                  pr.tnear, pr.tfar, &rh);
            const gpu::PairResult& g = gpu_results[r * f.triangle_count + s];
            const Category c = rays[r].category;
            ++pairs[c];
            ++codes[code];
            hits[c] += code == kRecordHit;
            bool same = g.code == code;
            if (same && code == kRecordHit)
                same = std::memcmp(&g.t, &rh.t, 4) == 0 && std::memcmp(&g.b1, &rh.b1, 4) == 0 &&
                       std::memcmp(&g.b2, &rh.b2, 4) == 0;
            if (!same && mismatches[c]++ < 3)
                std::printf("  mismatch (%s) ray %zu record %u: cpu code %u t %a b1 %a b2 %a | gpu code %u t %a b1 %a b2 %a\n",
                            kCategoryNames[c], r, s, code, rh.t, rh.b1, rh.b2, g.code, g.t, g.b1, g.b2);
        }
    size_t total = 0, total_mismatches = 0;
    for (int c = 0; c < kCategories; ++c) {
        std::printf("[ pairs %s ] %-12s %8zu pairs, %6zu hits, %zu differ\n", ivm12 ? "ivm12" : "ivm9", kCategoryNames[c],
                    pairs[c], hits[c], mismatches[c]);
        total += pairs[c];
        total_mismatches += mismatches[c];
    }
    std::printf("[ pairs %s ] %zu rays x %u records; codes:", ivm12 ? "ivm12" : "ivm9", rays.size(), f.triangle_count);
    for (const auto& [code, n] : codes) std::printf(" %u:%zu", code, n);
    std::printf("\n");
    // Bit-identical everywhere: both sides do the same correctly rounded float32 operations in the
    // same order (the division through float64, innocuous double rounding). The one exception
    // Vulkan allows is a denormal result flushed to zero; none of these pairs produce a denormal b_k
    // or t that decides the answer (see the denormal category, which is reported but held to the same 0).
    EXPECT_EQ(total_mismatches, 0u);
    // The test means something: every kind of answer occurs.
    for (uint32_t code = kRecordHit; code <= kRecordOutside2; ++code) EXPECT_GT(codes[code], 0u) << "code " << code;
    for (int c : {kVertex, kEdge, kNearEdge, kTightRange, kAxis, kFar, kDenormal}) EXPECT_GT(hits[c], 0u) << kCategoryNames[c];
    EXPECT_GT(total, 100000u);
}

// The watertight test on the same hard pairs: the GPU accepts exactly the records the CPU's
// intersectWatertight accepts, with the same t and (clamped) weights. The rays' error bounds are
// those of a ray rounded into a frame 1e3 away (watertightRay's formula) and corners of a cluster of
// extent 2 there, so the slow path (a weight below 0, within its bound) decides many pairs.
void watertightPairsAgree(uint32_t record_format) {
    IVM_NEED_VULKAN();
    std::string why;
    const gpu::Context& context = *sharedContext(&why);
    BuildOptions opt;
    opt.cluster_triangles = 1u << 20;
    opt.record_format = record_format;
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(hardTriangles(), opt), &lf));
    const ivm_file& f = lf.file;
    std::mt19937_64 rng(9);
    std::vector<gpu::WatertightPairRay> rays;
    const double T[3] = {1e3, -1e3, 5e2}, C[3] = {0, 0, 0};
    for (uint32_t s = 0; s < f.triangle_count; ++s) {
        if (f.triangle_flags[s] & IVM_TRI_DEGENERATE) continue;
        for (const HardRay& h : hardRays(f, s, rng)) {
            double o[3], d[3];
            for (int k = 0; k < 3; ++k) {
                o[k] = double(h.ray.origin[k]) + T[k];
                d[k] = h.ray.dir[k];
            }
            const WatertightRay wr = watertightRay(o, d, T, C, 2.0);
            gpu::WatertightPairRay p;
            for (int k = 0; k < 3; ++k) {
                p.origin[k] = wr.o[k];
                p.dir[k] = h.ray.dir[k];
                p.o_err[k] = wr.o_err[k];
            }
            p.tnear = h.ray.tnear;
            p.tfar = h.ray.tfar;
            p.vertex_err = wr.vertex_err;
            rays.push_back(p);
        }
    }
    const std::vector<float> records(f.records, f.records + uint64_t(f.triangle_count) * f.record_floats);
    const auto g = gpu::intersectWatertightPairs(context, records, f.record_floats, rays);
    const bool ivm12 = record_format == IVM_RECORD_IVM12;
    size_t pairs = 0, hits = 0, slow_hits = 0, mismatches = 0;
    for (size_t r = 0; r < rays.size(); ++r)
        for (uint32_t s = 0; s < f.triangle_count; ++s) {
            const gpu::WatertightPairRay& p = rays[r];
            WatertightRay wr;
            for (int k = 0; k < 3; ++k) {
                wr.o[k] = p.origin[k];
                wr.d[k] = p.dir[k];
                wr.o_err[k] = p.o_err[k];
                wr.d_err[k] = 0;
            }
            wr.vertex_err = p.vertex_err;
            const float* rec = f.records + uint64_t(s) * f.record_floats;
            WatertightHit wh;
            const bool hit = intersectWatertight(rec, ivm12, wr, p.tnear, p.tfar, &wh);
            RecordHit rh;
            const bool plain = intersectRecord(rec, ivm12, p.origin, p.dir, p.tnear, p.tfar, &rh) == kRecordHit;
            const gpu::PairResult& gr = g[r * f.triangle_count + s];
            ++pairs;
            hits += hit;
            slow_hits += hit && !plain;
            bool same = (gr.code == 1u) == hit;
            if (same && hit)
                same = std::memcmp(&gr.t, &wh.t, 4) == 0 && std::memcmp(&gr.b1, &wh.b[1], 4) == 0 &&
                       std::memcmp(&gr.b2, &wh.b[2], 4) == 0;
            if (!same && mismatches++ < 3)
                std::printf("  mismatch ray %zu record %u: cpu %d t %a b1 %a b2 %a | gpu %u t %a b1 %a b2 %a\n", r, s, hit,
                            wh.t, wh.b[1], wh.b[2], gr.code, gr.t, gr.b1, gr.b2);
        }
    std::printf("[ watertight pairs %s ] %zu pairs, %zu hits, %zu only through the bound, %zu differ\n",
                ivm12 ? "ivm12" : "ivm9", pairs, hits, slow_hits, mismatches);
    EXPECT_EQ(mismatches, 0u);
    EXPECT_GT(slow_hits, 100u);  // the bound's float64 arithmetic decided many pairs
    EXPECT_GT(pairs, 100000u);
}

TEST(GpuRecordTest, WatertightIvm12IsBitIdenticalToCpuOnHardCases) { watertightPairsAgree(IVM_RECORD_IVM12); }
TEST(GpuRecordTest, WatertightIvm9IsBitIdenticalToCpuOnHardCases) { watertightPairsAgree(IVM_RECORD_IVM9); }

TEST(GpuRecordTest, Ivm12IsBitIdenticalToCpuOnHardCases) { pairsAgree(IVM_RECORD_IVM12); }
TEST(GpuRecordTest, Ivm9IsBitIdenticalToCpuOnHardCases) { pairsAgree(IVM_RECORD_IVM9); }

// ---- whole traversals, GPU tracer against CPU tracer ------------------------------------------------

using test::raysHalfAtTriangles;

struct Agreement {
    size_t rays = 0, same = 0, hits = 0, ties = 0, bit_differences = 0, occlusion_differences = 0;
    size_t different_triangle = 0;  // one hits, the other misses, or they hit different triangles
    double fraction() const { return rays ? double(same) / rays : 0; }
};

// Same answer: both miss, or both hit the same triangle with the same t, u, v bits. A different
// triangle at the same t is a tie (two triangles sharing the hit point, e.g. at an edge), which the
// two traversal orders may break differently; it is counted, and it is not agreement.
Agreement compareTracers(const Tracer& cpu, const gpu::VulkanTracer& gpu, const std::vector<Ray>& rays) {
    Agreement a;
    a.rays = rays.size();
    std::vector<Hit> g(rays.size());
    gpu.intersect(rays.data(), rays.size(), g.data());
    std::vector<uint8_t> occ(rays.size());
    gpu.occluded(rays.data(), rays.size(), occ.data());
    for (size_t i = 0; i < rays.size(); ++i) {
        const Hit c = cpu.intersect(rays[i]);
        a.hits += c.valid();
        a.occlusion_differences += (occ[i] != 0) != cpu.occluded(rays[i]);
        if (!c.valid() && !g[i].valid()) {
            ++a.same;
            continue;
        }
        if (c.valid() && g[i].valid() && c.triangle == g[i].triangle) {
            const bool bits = c.t == g[i].t && std::memcmp(&c.u, &g[i].u, 4) == 0 && std::memcmp(&c.v, &g[i].v, 4) == 0 &&
                              c.source_triangle == g[i].source_triangle && c.cluster == g[i].cluster &&
                              std::memcmp(c.normal, g[i].normal, sizeof c.normal) == 0;
            if (bits)
                ++a.same;
            else
                ++a.bit_differences;
            continue;
        }
        if (c.valid() && g[i].valid() && c.t == g[i].t) ++a.ties;
        if (++a.different_triangle <= 4)
            std::printf("  differ: ray %zu cpu %s slot %u t %.9g u %.3g v %.3g | gpu %s slot %u t %.9g u %.3g v %.3g\n", i,
                        c.valid() ? "hit" : "miss", c.triangle, c.t, c.u, c.v, g[i].valid() ? "hit" : "miss",
                        g[i].triangle, g[i].t, g[i].u, g[i].v);
        if (std::getenv("IVM_GPU_DEBUG")) {
            const test::RefHit ref = test::referenceIntersect(cpu.file(), rays[i].origin, rays[i].dir, rays[i].tnear, rays[i].tfar);
            double tt, tu, tv;
            const bool on = g[i].valid() && test::referenceTriangle(cpu.file(), g[i].triangle, rays[i].origin, rays[i].dir, &tt, &tu, &tv);
            std::printf("    float64 reference: %s slot %u t %.9g; on the gpu's triangle: %d t %.9g u %.3g v %.3g\n", ref.hit ? "hit" : "miss",
                        ref.triangle, ref.t, on, tt, tu, tv);
        }
    }
    return a;
}

void expectAgreement(const char* name, const Agreement& a) {
    std::printf("[ %s ] %zu rays, %zu hits: %.4f%% identical, %zu ties, %zu bit differences, %zu occlusion differences\n",
                name, a.rays, a.hits, 100.0 * a.fraction(), a.ties, a.bit_differences, a.occlusion_differences);
    EXPECT_GE(a.fraction(), 0.9999);      // the bound; measured: 100% on every mesh here
    EXPECT_EQ(a.bit_differences, 0u);     // same triangle: same operations, same bits
    EXPECT_EQ(a.occlusion_differences, 0u);  // any hit is any hit, whatever the order
    EXPECT_GT(a.hits, a.rays / 3);        // the test means something
}

void boundsOf(const Tracer& t, double c[3], double* radius) {
    double lo[3], hi[3];
    ASSERT_TRUE(t.worldBounds(lo, hi));
    test::boxSphere(lo, hi, c, radius);
}

// The file with a BVHN section added (tests/support/simple_bvh.h) of format 1 (two levels) or, with
// `flat`, format 2 (one tree whose leaves name their cluster), parsed and validated.
bool addBvh(const LoadedFile& in, LoadedFile* out, bool flat = false) {
    std::string error;
    out->bytes = flat ? test::withSimpleFlatBvh(in.file, 4, &error) : test::withSimpleBvh(in.file, 4, &error);
    EXPECT_TRUE(error.empty()) << error;
    return !out->bytes.empty() && ivm_parse(out->bytes.data(), out->bytes.size(), &out->file, nullptr) == IVM_OK &&
           out->file.bvh != nullptr && out->file.bvh_format == (flat ? IVM_BVH_FORMAT_WIDE8_FLAT : IVM_BVH_FORMAT_WIDE8);
}

// The GPU traversals against the CPU tracer: the per-cluster loop over the file as it is, the file's
// own BVHN when it has one, and both BVHN kernels over the same file with a simple BVHN of format 1
// (trace_bvh.comp) and of format 2 (trace_flat.comp) added. The CPU tracer traces the file as it is
// (its own BVHN, or trees it builds), so every GPU tree is checked against another tree's answers.
// `with_clusters` false: BVHN only (the per-cluster loop is slow on lavapipe for large meshes).
void tracersAgree(const std::string& name, const LoadedFile& lf, size_t ray_count, uint32_t seed,
                  bool with_clusters = true) {
    const Tracer cpu(lf.file);
    double c[3], radius;
    boundsOf(cpu, c, &radius);
    const std::vector<Ray> rays = raysHalfAtTriangles(lf.file, c, radius, ray_count, seed);
    if (with_clusters) {
        gpu::VulkanTracer::Settings clusters;
        clusters.traversal = gpu::Traversal::kClusters;
        const gpu::VulkanTracer by_clusters(lf.file, clusters);
        ASSERT_EQ(by_clusters.traversal(), gpu::Traversal::kClusters);
        expectAgreement((name + ", clusters").c_str(), compareTracers(cpu, by_clusters, rays));
    }
    if (lf.file.bvh) {  // the converter's own BVHN: the tree the CPU tracer traverses too
        const gpu::VulkanTracer own(lf.file);
        ASSERT_EQ(own.traversal(), gpu::Traversal::kBvhn);
        ASSERT_EQ(own.bvhFormat(), lf.file.bvh_format);
        expectAgreement((name + ", the file's BVHN").c_str(), compareTracers(cpu, own, rays));
    }
    for (const bool flat : {false, true}) {
        LoadedFile with_bvh;
        ASSERT_TRUE(addBvh(lf, &with_bvh, flat));
        const gpu::VulkanTracer by_bvh(with_bvh.file);
        ASSERT_EQ(by_bvh.traversal(), gpu::Traversal::kBvhn);
        ASSERT_EQ(by_bvh.bvhFormat(), flat ? IVM_BVH_FORMAT_WIDE8_FLAT : IVM_BVH_FORMAT_WIDE8);
        expectAgreement((name + (flat ? ", simple BVHN format 2" : ", simple BVHN")).c_str(), compareTracers(cpu, by_bvh, rays));
    }
}

void generatedMeshAgrees(const char* name, std::vector<test::Triangle> tris, const BuildOptions& opt, size_t ray_count) {
    IVM_NEED_VULKAN();
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(tris, opt), &lf));
    tracersAgree(name, lf, ray_count, 11);
}

const double kZero[3] = {0, 0, 0};

TEST(GpuTracer, SphereAgreesWithCpu) {
    generatedMeshAgrees("sphere ivm12", test::icosphere(4, kZero, 1.0), BuildOptions(), 20000);
}

TEST(GpuTracer, Ivm9CubeWithDegeneratesAgreesWithCpu) {
    const double c[3] = {0.2, -0.3, 0.4};
    auto tris = test::tessellatedCube(12, c, 1.0);
    test::insertDegenerates(&tris, 7);
    BuildOptions opt;
    opt.record_format = IVM_RECORD_IVM9;
    opt.cluster_triangles = 50;
    generatedMeshAgrees("cube+degenerates ivm9", tris, opt, 20000);
}

// The ray of tests/tracer_test.cpp Tracer.GrazingRayIsNotCulledNextToAnEdge (a CPU false miss until the
// bottom-level boxes were padded by the record test's error bound, trace_data.h), on the same cube
// with the converter's own BVHN (tool/stages/build_bvh.cpp), so that the GPU kernel traverses the
// leaves the CPU tracer traverses: a grazing ray next to an edge of an axis-aligned face, whose hit
// record lies in a flat leaf box the unpadded slab test culls.
TEST(GpuTracer, GrazingRayIsNotCulledNextToAnEdge) {
    IVM_NEED_VULKAN();
    const double c[3] = {0.2, -0.3, 0.4};
    auto tris = test::tessellatedCube(12, c, 1.0);
    test::insertDegenerates(&tris, 7);
    BuildOptions opt;
    opt.record_format = IVM_RECORD_IVM9;
    opt.cluster_triangles = 50;
    PreparedMesh mesh = test::buildMesh(tris, opt);
    buildStoredBvh(ConvertSettings(), &mesh);
    LoadedFile lf;
    ASSERT_TRUE(test::load(mesh, &lf));
    ASSERT_NE(lf.file.bvh, nullptr);
    Ray r;
    for (int k = 0; k < 3; ++k) {
        r.origin[k] = test::kGrazingCubeRayOrigin[k];
        r.dir[k] = test::kGrazingCubeRayDir[k];
    }
    const test::RefHit ref = test::referenceIntersect(lf.file, r.origin, r.dir, r.tnear, r.tfar);
    ASSERT_TRUE(ref.hit);
    ASSERT_NEAR(ref.t, 5.4569, 1e-4);  // the case as recorded: the near face, not the far one at 5.706
    const Tracer cpu(lf.file);
    ASSERT_TRUE(cpu.usesFileBvh());
    const gpu::VulkanTracer gpu(lf.file);
    ASSERT_EQ(gpu.traversal(), gpu::Traversal::kBvhn);
    const Hit want = cpu.intersect(r);
    ASSERT_TRUE(want.valid());
    Hit got;
    gpu.intersect(&r, 1, &got);
    ASSERT_TRUE(got.valid()) << "GPU false miss (CPU slot " << want.triangle << ", reference " << ref.triangle << ")";
    EXPECT_EQ(got.triangle, want.triangle);
    EXPECT_EQ(got.t, want.t);  // bit for bit: the same record test on the same record
    uint8_t occluded = 0;
    gpu.occluded(&r, 1, &occluded);
    EXPECT_TRUE(occluded);
}

TEST(GpuTracer, FarFromOriginAgreesWithCpu) {
    BuildOptions opt;
    opt.translation[0] = 1.2e5;
    opt.translation[1] = -6.5e5;
    opt.translation[2] = 9.9e5;
    const double far[3] = {1e6, 1e6, -1e6};  // and cluster origins at 1e6 in the mesh frame
    generatedMeshAgrees("far sphere ivm12", test::icosphere(3, far, 2.0), opt, 20000);
}

TEST(GpuTracer, EmptyBatchesAndInvalidRays) {
    IVM_NEED_VULKAN();
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(test::icosphere(1, kZero, 1.0), BuildOptions()), &lf));
    const gpu::VulkanTracer gpu(lf.file);
    gpu.intersect(nullptr, 0, nullptr);
    std::vector<Ray> rays(5);
    for (Ray& r : rays) {
        r.origin[2] = 3;
        r.dir[2] = -1;  // would hit the sphere at t = 2
    }
    rays[0].origin[0] = NAN;
    rays[1].dir[1] = INFINITY;
    rays[2].tnear = 5;
    rays[2].tfar = 1;
    rays[3].tfar = NAN;
    std::vector<Hit> hits(rays.size());
    gpu.intersect(rays.data(), rays.size(), hits.data());
    for (int i = 0; i < 4; ++i) EXPECT_FALSE(hits[i].valid()) << i;
    ASSERT_TRUE(hits[4].valid());
    EXPECT_NEAR(hits[4].t, 2.0, 0.02);  // the icosphere's faces lie a little inside the unit sphere
}

// Uploads and readbacks through staging copies (IVM_VULKAN_STAGING: what a discrete GPU without
// host-visible device memory does) give the same hits as in-place buffers.
TEST(GpuTracer, StagedTransfersGiveTheSameHits) {
    IVM_NEED_VULKAN();
    LoadedFile lf, with_bvh;
    ASSERT_TRUE(test::load(test::buildMesh(test::icosphere(3, kZero, 1.0), BuildOptions()), &lf));
    ASSERT_TRUE(addBvh(lf, &with_bvh));
    const Tracer cpu(lf.file);
    double c[3], radius;
    boundsOf(cpu, c, &radius);
    const std::vector<Ray> rays = raysHalfAtTriangles(lf.file, c, radius, 3000, 21);
    ::setenv("IVM_VULKAN_STAGING", "1", 1);
    std::unique_ptr<gpu::VulkanTracer> staged;
    try {
        staged = std::make_unique<gpu::VulkanTracer>(with_bvh.file);
    } catch (...) {
        ::unsetenv("IVM_VULKAN_STAGING");
        throw;
    }
    ::unsetenv("IVM_VULKAN_STAGING");
    expectAgreement("sphere, staged transfers", compareTracers(cpu, *staged, rays));
}

// A file whose triangles are all degenerate has an empty BVHN (header only): nothing is hit.
TEST(GpuTracer, EmptyBvhHitsNothing) {
    IVM_NEED_VULKAN();
    std::vector<test::Triangle> tris = {{0, 0, 0, 1, 0, 0, 2, 0, 0}, {0, 0, 0, 0, 0, 0, 0, 1, 0}};
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(tris, BuildOptions()), &lf));
    for (const bool flat : {false, true}) {
        LoadedFile with_bvh;
        ASSERT_TRUE(addBvh(lf, &with_bvh, flat));
        EXPECT_EQ(with_bvh.file.bvh->top_node_count, 0u);
        const gpu::VulkanTracer gpu(with_bvh.file);
        ASSERT_EQ(gpu.traversal(), gpu::Traversal::kBvhn);
        ASSERT_EQ(gpu.bvhFormat(), with_bvh.file.bvh_format);
        Ray r;
        r.origin[0] = 0.5;
        r.origin[2] = -1;
        Hit h;
        gpu.intersect(&r, 1, &h);
        EXPECT_FALSE(h.valid());
    }
}

// The far sphere (radius 1000 at kFarSphereCentre), subdivided `subdivisions` times, as a
// source mesh of separate triangles, converted with the default settings (per-cluster origins, its
// BVHN) and loaded.
constexpr double kFarSphereCentre[3] = {148376, 1234, -223423};  // integers: exact in float32 rays
void convertFarSphere(int subdivisions, SourceMesh* source, LoadedFile* lf) {
    for (const test::Triangle& t : test::icosphere(subdivisions, kFarSphereCentre, 1000.0))
        for (int j = 0; j < 3; ++j) {
            for (int k = 0; k < 3; ++k) source->positions.push_back(t[3 * j + k]);
            source->indices.push_back(static_cast<uint32_t>(source->indices.size()));
        }
    PreparedMesh prepared;
    ConvertStats stats;
    std::string error;
    ASSERT_TRUE(prepareMesh(*source, ConvertSettings(), &prepared, &stats, &error)) << error;
    ASSERT_TRUE(test::load(prepared, lf));
    ASSERT_NE(lf->file.bvh, nullptr);
}

// Watertight mode (Tracer::Settings::watertight, shaders/watertight.glsl): the far sphere of the
// issue (radius 1000 at (148376, 1234, -223423), converted with its BVHN), rays from its centre at
// every vertex and every edge's midpoint (the plain test loses some of these): the GPU gives the
// CPU's hits bit for bit, both miss none, and the slow path (a weight below 0 accepted within its
// bound) is exercised. `traversal` kClusters: trace_clusters.comp (what a file without a usable BVHN
// gets), its cluster boxes grown as the CPU's bottom boxes, on a 4-times subdivided sphere (the loop
// tests every cluster box per ray; the 5-times one takes 26 s on lavapipe). The loop visits clusters
// in file order, the CPU its tree's, so where two triangles are hit at the same t (an edge ray hits
// both: the mode fattens triangles by their bound) they may pick differently: such ties are allowed
// for the loop only, each checked against the CPU's watertight test of the GPU's triangle (same t, u,
// v bits, at the CPU's closest t); any other difference, and every same-triangle hit's bits, must agree.
// `flat`: the BVHN kernel over the tests' simple format 2 BVHN (trace_flat.comp) in place of the file's,
// on the 5-times sphere; the CPU traces that same tree, so its answers must be the CPU's, ties included.
void watertightFarSphereAgrees(gpu::Traversal traversal, const char* name, bool flat = false) {
    IVM_NEED_VULKAN();
    const double* c = kFarSphereCentre;
    const bool loop = traversal == gpu::Traversal::kClusters;
    SourceMesh source;
    LoadedFile converted, with_flat;
    convertFarSphere(loop ? 4 : 5, &source, &converted);
    if (::testing::Test::HasFatalFailure()) return;
    if (flat) ASSERT_TRUE(addBvh(converted, &with_flat, true));
    const LoadedFile& lf = flat ? with_flat : converted;
    std::vector<Ray> rays;
    const std::vector<double>& p = source.positions;
    for (size_t t = 0; t + 9 <= p.size(); t += 9)
        for (int j = 0; j < 3; ++j) {
            Ray at_vertex, at_edge;
            for (int k = 0; k < 3; ++k) {
                at_vertex.origin[k] = at_edge.origin[k] = c[k];
                at_vertex.dir[k] = p[t + 3 * j + k] - c[k];
                at_edge.dir[k] = 0.5 * (p[t + 3 * j + k] + p[t + 3 * ((j + 1) % 3) + k]) - c[k];
            }
            rays.push_back(at_vertex);
            rays.push_back(at_edge);
        }
    Tracer::Settings cs;
    cs.watertight = true;
    const Tracer cpu(lf.file, cs);
    const Tracer plain(lf.file);
    gpu::VulkanTracer::Settings gs;
    gs.watertight = true;
    gs.traversal = traversal;
    const gpu::VulkanTracer gpu(lf.file, gs);
    ASSERT_TRUE(gpu.watertight());
    ASSERT_EQ(gpu.traversal(), traversal);
    if (flat) {
        ASSERT_EQ(gpu.bvhFormat(), IVM_BVH_FORMAT_WIDE8_FLAT);
        ASSERT_TRUE(cpu.usesFileBvh());  // the same tree on both sides
    }
    const Agreement a = compareTracers(cpu, gpu, rays);
    if (loop) {
        std::printf("[ %s ] %zu rays: %zu identical, %zu same-t ties, %zu bit differences, %zu occlusion differences\n",
                    name, a.rays, a.same, a.ties, a.bit_differences, a.occlusion_differences);
        EXPECT_EQ(a.different_triangle, a.ties);  // every other answer is the CPU's
        EXPECT_EQ(a.bit_differences, 0u);
        EXPECT_EQ(a.occlusion_differences, 0u);
        EXPECT_EQ(a.same + a.ties, a.rays);
        // Each tie's GPU answer is the CPU's own watertight test of that triangle, bit for bit: the
        // tracer's cluster entry (traverse.h enterCluster, watertightClusterRay with the cluster's
        // clusterVertexError), intersectWatertight on the local interval, t = t0 + t_local.
        std::vector<Hit> gh(rays.size());
        gpu.intersect(rays.data(), rays.size(), gh.data());
        size_t ties_checked = 0;
        for (size_t i = 0; i < rays.size(); ++i) {
            const Hit h = cpu.intersect(rays[i]);
            if (!h.valid() || !gh[i].valid() || h.triangle == gh[i].triangle) continue;
            MeshFrameRay mr;
            ASSERT_TRUE(toMeshFrame(rays[i], lf.file.frame->translation, &mr));
            const uint32_t cl = gh[i].cluster;
            const ClusterEntry ce = enterCluster(mr.origin, mr.dir, lf.file.clusters[cl].origin);
            const WatertightRay wr = watertightClusterRay(mr.origin, mr.dir, lf.file.clusters[cl].origin, ce.t0, ce.lr.o,
                                                          clusterVertexError(lf.file, cl));
            WatertightHit wh;
            const float* rec = lf.file.records + uint64_t{gh[i].triangle} * lf.file.record_floats;
            ASSERT_TRUE(intersectWatertight(rec, lf.file.record_floats == 12, wr, roundDown(double(mr.tnear) - ce.t0),
                                            roundUp(double(mr.tfar) - ce.t0), &wh))
                << "ray " << i;
            EXPECT_EQ(ce.t0 + double(wh.t), gh[i].t) << "ray " << i;
            EXPECT_EQ(gh[i].t, h.t) << "ray " << i;  // the CPU's closest t: a tie
            EXPECT_EQ(std::memcmp(&wh.b[1], &gh[i].u, 4), 0) << "ray " << i;
            EXPECT_EQ(std::memcmp(&wh.b[2], &gh[i].v, 4), 0) << "ray " << i;
            ++ties_checked;
        }
        EXPECT_EQ(ties_checked, a.ties);
    } else {
        expectAgreement(name, a);
        EXPECT_EQ(a.different_triangle, 0u);
    }
    std::vector<Hit> g(rays.size());
    gpu.intersect(rays.data(), rays.size(), g.data());
    size_t gpu_misses = 0, cpu_misses = 0, plain_misses = 0, clamped = 0;
    for (size_t i = 0; i < rays.size(); ++i) {
        gpu_misses += !g[i].valid();
        const Hit h = cpu.intersect(rays[i]);
        cpu_misses += !h.valid();
        plain_misses += !plain.intersect(rays[i]).valid();
        clamped += h.valid() && (h.u == 0.0f || h.v == 0.0f);  // a weight below 0, accepted and clamped
    }
    std::printf("[ %s ] %zu rays: misses gpu %zu, cpu %zu, plain cpu %zu; %zu hits with a clamped weight\n", name,
                rays.size(), gpu_misses, cpu_misses, plain_misses, clamped);
    EXPECT_EQ(gpu_misses, 0u);
    EXPECT_EQ(cpu_misses, 0u);
    EXPECT_GT(plain_misses, 0u);  // the mode is needed on these rays
    EXPECT_GT(clamped, 0u);       // and its slow path ran
}

TEST(GpuTracer, WatertightFarSphereAgreesWithCpuAndHasNoMisses) {
    watertightFarSphereAgrees(gpu::Traversal::kBvhn, "far sphere, watertight, BVHN");
}
TEST(GpuTracer, WatertightFlatBvhAgreesWithCpuAndHasNoMisses) {
    watertightFarSphereAgrees(gpu::Traversal::kBvhn, "far sphere, watertight, BVHN format 2", true);
}
TEST(GpuTracer, WatertightClusterLoopAgreesWithCpuAndHasNoMisses) {
    watertightFarSphereAgrees(gpu::Traversal::kClusters, "far sphere, watertight, cluster loop");
}

// A mesh through the converter (default settings), then both tracers on it through a BVHN (the
// per-cluster loop is too slow on lavapipe for meshes this size; the generated meshes cover it).
// Then converted with the other BVHN format (`ivm convert --bvh one-level` or two-level), both
// tracers on that file's own tree, which they both traverse.
void convertedAgrees(const std::string& path, const std::string& name, size_t ray_count) {
    IVM_NEED_VULKAN();
    if (!std::ifstream(path)) GTEST_SKIP() << "no " << path;
    SourceMesh source;
    std::string error;
    ASSERT_TRUE(importMesh(path, &source, &error)) << error;
    PreparedMesh prepared;
    ConvertStats stats;
    ConvertSettings settings;
    ASSERT_TRUE(prepareMesh(source, settings, &prepared, &stats, &error)) << error;
    LoadedFile lf;
    ASSERT_TRUE(test::load(prepared, &lf));
    const std::string label = name + " (" + std::to_string(lf.file.triangle_count) + " tris)";
    tracersAgree(label, lf, ray_count, 5, /*with_clusters=*/false);

    settings.bvh_format = settings.bvh_format == IVM_BVH_FORMAT_WIDE8 ? IVM_BVH_FORMAT_WIDE8_FLAT : IVM_BVH_FORMAT_WIDE8;
    PreparedMesh other;
    ASSERT_TRUE(prepareMesh(source, settings, &other, &stats, &error)) << error;
    LoadedFile lo;
    ASSERT_TRUE(test::load(other, &lo));
    ASSERT_EQ(lo.file.bvh_format, settings.bvh_format);
    const Tracer cpu(lo.file);
    ASSERT_TRUE(cpu.usesFileBvh());
    const gpu::VulkanTracer gpu(lo.file);
    ASSERT_EQ(gpu.bvhFormat(), settings.bvh_format);
    double c[3], radius;
    boundsOf(cpu, c, &radius);
    const Agreement a = compareTracers(cpu, gpu, raysHalfAtTriangles(lo.file, c, radius, ray_count, 5));
    expectAgreement((label + ", the file's BVHN of format " + std::to_string(settings.bvh_format)).c_str(), a);
    // trace_flat.comp computes the CPU's float32 entry distances, so on one tree it visits in the CPU's
    // order and breaks ties as it does (trace_bvh.comp's float64 top level may order ties otherwise).
    if (settings.bvh_format == IVM_BVH_FORMAT_WIDE8_FLAT) EXPECT_EQ(a.different_triangle, 0u);
}

// The benchmark meshes: the sample knot (in the repository, 57 km from the origin), the bunny and
// the dragon (../shared/meshes, skipped when absent).
TEST(GpuTracer, KnotAgreesWithCpu) { convertedAgrees(std::string(IVM_SOURCE_DIR) + "/samples/knot.obj", "knot", 20000); }
TEST(GpuTracer, BunnyAgreesWithCpu) {
    convertedAgrees(std::string(IVM_SHARED_MESHES_DIR) + "/scan/bun_zipper.ply", "bunny", 20000);
}
TEST(GpuTracer, DragonAgreesWithCpu) {
    convertedAgrees(std::string(IVM_SHARED_MESHES_DIR) + "/scan/dragon_vrip.ply", "dragon", 20000);
}

// ---- pictures ---------------------------------------------------------------------------------------

TEST(GpuRender, PictureMatchesCpu) {
    IVM_NEED_VULKAN();
    auto tris = test::icosphere(3, kZero, 1.0);
    const double c[3] = {1.1, 0.2, -0.5};
    const auto cube = test::tessellatedCube(6, c, 0.6);
    tris.insert(tris.end(), cube.begin(), cube.end());
    LoadedFile lf, with_bvh;
    ASSERT_TRUE(test::load(test::buildMesh(tris, BuildOptions()), &lf));
    ASSERT_TRUE(addBvh(lf, &with_bvh));
    const Tracer cpu(lf.file);
    const gpu::VulkanTracer gpu(with_bvh.file);
    ASSERT_EQ(gpu.traversal(), gpu::Traversal::kBvhn);
    RenderSettings s;
    s.width = 160;
    s.height = 120;
    const Camera camera = defaultCamera(cpu, s.width, s.height);
    for (Shading shading : {Shading::kHeadlight, Shading::kNormals}) {
        s.shading = shading;
        const Image a = render(cpu, camera, s), b = gpu::renderVulkan(gpu, camera, s);
        ASSERT_EQ(a.rgb.size(), b.rgb.size());
        size_t differ = 0, background = 0;
        for (size_t i = 0; i < size_t(s.width) * s.height; ++i) {
            differ += std::memcmp(&a.rgb[3 * i], &b.rgb[3 * i], 3) != 0;
            background += std::memcmp(&a.rgb[3 * i], kBackground, 3) == 0;
        }
        std::printf("[ render ] %ux%u: %zu pixels differ, %zu background\n", s.width, s.height, differ, background);
        // A pixel can differ only where its ray's closest hit does (same rays, same shading code):
        // at most 0.01% of rays by the tracer bound, so at most 1 of these 19 200 pixels. Measured: 0.
        EXPECT_LE(differ, 1u);
        EXPECT_GT(background, 1000u);                               // the mesh is framed,
        EXPECT_LT(background, size_t(s.width) * s.height - 1000u);  // not filling the picture
    }
}

// ---- the command --------------------------------------------------------------------------------------

TEST(GpuCommand, RenderBackendVulkanWritesTheCpuPicture) {
    IVM_NEED_VULKAN();
    test::TempDir dir("gpu_render");
    LoadedFile lf, with_bvh;  // with a BVHN: the command's GPU path through trace_bvh.comp
    ASSERT_TRUE(test::load(test::buildMesh(test::icosphere(2, kZero, 1.0), BuildOptions()), &lf));
    ASSERT_TRUE(addBvh(lf, &with_bvh));
    const std::string input = dir.write("sphere.ivm", std::string(with_bvh.bytes.begin(), with_bvh.bytes.end()));
    const std::string cpu_png = (dir.path() / "cpu.png").string(), gpu_png = (dir.path() / "gpu.png").string();
    const auto a = test::runCommand({test::ivmBinary(), "render", input, "-o", cpu_png, "--width", "64", "--height", "48"});
    ASSERT_EQ(a.exit_code, 0) << a.err;
    const auto b = test::runCommand({test::ivmBinary(), "render", input, "-o", gpu_png, "--width", "64", "--height", "48",
                                     "--backend", "vulkan", "--stats"});
    ASSERT_EQ(b.exit_code, 0) << b.err;
    EXPECT_NE(b.err.find("vulkan on "), std::string::npos) << b.err;
    std::ifstream fa(cpu_png, std::ios::binary), fb(gpu_png, std::ios::binary);
    const std::string pa((std::istreambuf_iterator<char>(fa)), {}), pb((std::istreambuf_iterator<char>(fb)), {});
    EXPECT_GT(pa.size(), 100u);
    EXPECT_EQ(pa, pb);  // measured identical on this sphere (no ties among its 3072 rays)
}

// The HITS bytes of `ivm trace INPUT --rays RAYS` with one backend ("cpu" or "vulkan"), closest hit or
// occlusion (`query`), and `extra` arguments; its --json line must name the backend and contain
// `json_has`. Empty after a failure.
std::string traceCommandHits(const test::TempDir& dir, const std::string& input, const std::string& rays_path,
                             const std::string& backend, const std::string& query, const std::vector<std::string>& extra,
                             const std::string& json_has) {
    const std::string hits = (dir.path() / (backend + "_" + query + ".bin")).string();
    std::vector<std::string> args = {test::ivmBinary(), "trace", input, "--rays", rays_path, "--hits", hits, "--backend", backend};
    args.insert(args.end(), extra.begin(), extra.end());
    args.push_back("--json");
    if (query == "occlusion") args.push_back("--occlusion");
    const auto r = test::runCommand(args);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    if (r.exit_code != 0) return {};
    EXPECT_NE(r.out.find("\"backend\":\"" + backend + "\""), std::string::npos) << r.out;
    EXPECT_NE(r.out.find(json_has), std::string::npos) << r.out;
    std::ifstream in(hits, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
}

// `ivm trace --backend vulkan` writes the CPU backend's HITS bytes, closest and any hit, with a few
// invalid rays among them, far from the origin (a file without BVHN: the per-cluster kernel).
TEST(GpuCommand, TraceBackendVulkanWritesTheCpuHits) {
    IVM_NEED_VULKAN();
    test::TempDir dir("gpu_trace");
    const double center[3] = {0.1, 0.2, -0.3}, translation[3] = {-3.0e5, 2.5e4, 7.0e5};
    BuildOptions opt;
    double world[3];
    for (int k = 0; k < 3; ++k) {
        opt.translation[k] = translation[k];
        world[k] = translation[k] + center[k];
    }
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(test::icosphere(3, center, 1.0), opt), &lf));
    const std::string input = dir.write("sphere.ivm", std::string(lf.bytes.begin(), lf.bytes.end()));
    std::vector<RayRecord> rays = test::randomRayRecords(world, 1.0, 6000, 3);
    rays[10].origin[0] = NAN;
    rays[11].dir[2] = INFINITY;
    rays[12].tmax = NAN;
    const std::string rays_path =
        dir.write("rays.bin", std::string(reinterpret_cast<const char*>(rays.data()), rays.size() * sizeof(RayRecord)));
    for (const char* query : {"closest", "occlusion"}) {
        std::string bytes[2];
        for (int b = 0; b < 2; ++b)
            bytes[b] = traceCommandHits(dir, input, rays_path, b ? "vulkan" : "cpu", query, {}, "\"invalid_rays\":3");
        ASSERT_EQ(bytes[0].size(), rays.size() * sizeof(HitRecord));
        // Measured identical for these rays (no ties); the tracer bound would allow 0 of 6000 anyway.
        EXPECT_EQ(bytes[0], bytes[1]) << query;
    }
}

// Without any Vulkan driver (VK_ICD_FILENAMES names a file that does not exist) the command says so
// and exits 3, writing nothing. Runs without a device too: this is the path for machines with none.
// `ivm trace --watertight --backend vulkan` (trace_bvh.comp with watertight.glsl) writes the CPU's HITS
// bytes: the far sphere (4 times subdivided, converted with its BVHN, the tree both backends walk) from
// its centre at every vertex and edge midpoint, closest hit and occlusion. Measured: identical, and no
// closest-hit record a miss (the plain CPU misses some of these rays; WatertightFarSphere... counts them).
TEST(GpuCommand, TraceWatertightBackendVulkanWritesTheCpuHits) {
    IVM_NEED_VULKAN();
    test::TempDir dir("gpu_trace_watertight");
    const double* c = kFarSphereCentre;  // integers: exact in the float32 RAYS origin
    SourceMesh source;
    LoadedFile lf;
    convertFarSphere(4, &source, &lf);
    if (HasFatalFailure()) return;
    const std::string input = dir.write("far_sphere.ivm", std::string(lf.bytes.begin(), lf.bytes.end()));
    std::vector<RayRecord> rays;
    const std::vector<double>& p = source.positions;
    for (size_t t = 0; t + 9 <= p.size(); t += 9)
        for (int j = 0; j < 3; ++j)
            for (const bool edge : {false, true}) {
                RayRecord r{};
                for (int k = 0; k < 3; ++k) {
                    const double to = edge ? 0.5 * (p[t + 3 * j + k] + p[t + 3 * ((j + 1) % 3) + k]) : p[t + 3 * j + k];
                    r.origin[k] = static_cast<float>(c[k]);
                    r.dir[k] = static_cast<float>(to - c[k]);
                }
                r.tmin = 0;
                r.tmax = INFINITY;
                rays.push_back(r);
            }
    const std::string rays_path =
        dir.write("rays.bin", std::string(reinterpret_cast<const char*>(rays.data()), rays.size() * sizeof(RayRecord)));
    for (const char* query : {"closest", "occlusion"}) {
        std::string bytes[2];
        for (int b = 0; b < 2; ++b)
            bytes[b] = traceCommandHits(dir, input, rays_path, b ? "vulkan" : "cpu", query, {"--watertight"},
                                        "\"watertight\":true");
        ASSERT_EQ(bytes[0].size(), rays.size() * sizeof(HitRecord));
        EXPECT_EQ(bytes[0], bytes[1]) << query;
        size_t misses = 0;
        for (size_t i = 0; i < rays.size(); ++i) {
            HitRecord h;
            std::memcpy(&h, bytes[1].data() + i * sizeof h, sizeof h);
            misses += h.t == INFINITY;  // occlusion: -inf for a hit
        }
        EXPECT_EQ(misses, 0u) << query;
    }
}

TEST(GpuCommand, NoVulkanDeviceIsExitCodeThree) {
    test::TempDir dir("gpu_nodevice");
    LoadedFile lf;
    ASSERT_TRUE(test::load(test::buildMesh(test::icosphere(1, kZero, 1.0), BuildOptions()), &lf));
    const std::string input = dir.write("sphere.ivm", std::string(lf.bytes.begin(), lf.bytes.end()));
    const std::string out = (dir.path() / "out.png").string();
    const std::string missing = (dir.path() / "no_such_icd.json").string();
    const std::vector<std::string> no_driver = {"/usr/bin/env", "VK_ICD_FILENAMES=" + missing, "VK_DRIVER_FILES=" + missing,
                                                test::ivmBinary()};
    auto with = [&](std::vector<std::string> args) {
        args.insert(args.begin(), no_driver.begin(), no_driver.end());
        return args;
    };
    const auto r = test::runCommand(with({"render", input, "-o", out, "--backend", "vulkan"}));
    EXPECT_EQ(r.exit_code, 3) << r.err;
    EXPECT_NE(r.err.find("the vulkan backend is unavailable"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("--backend cpu"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(out));

    const std::vector<RayRecord> rays = test::randomRayRecords(kZero, 1.0, 10, 1);
    const std::string rays_path =
        dir.write("rays.bin", std::string(reinterpret_cast<const char*>(rays.data()), rays.size() * sizeof(RayRecord)));
    const std::string hits = (dir.path() / "hits.bin").string();
    const auto t = test::runCommand(with({"trace", input, "--rays", rays_path, "--hits", hits, "--backend", "vulkan"}));
    EXPECT_EQ(t.exit_code, 3) << t.err;
    EXPECT_NE(t.err.find("the vulkan backend is unavailable"), std::string::npos) << t.err;
    EXPECT_FALSE(std::filesystem::exists(hits));
    // The CPU backend is unaffected by the missing driver.
    const auto c = test::runCommand(with({"trace", input, "--rays", rays_path, "--hits", hits}));
    EXPECT_EQ(c.exit_code, 0) << c.err;
}

}  // namespace
}  // namespace ivm

#else  // no Vulkan backend in this build

TEST(GpuTracer, NotBuilt) { GTEST_SKIP() << "built without the Vulkan backend (needs glslc and libvulkan-dev)"; }

#endif
