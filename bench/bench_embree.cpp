// The reference tracer against Embree 3 in the same process, on the same float32 rays and the same
// float32 triangles: each mesh's world positions are rounded to float32 (the triangles a float32
// tracer such as Embree can hold), converted in memory with the project's converter, written to a
// temporary .ivm file and loaded from it (as a user would), and Embree gets the file's vertices in
// world coordinates rounded to float32 (translation + cluster origin + local, in float64, then float),
// which gives back the float32 source positions (the count that does is printed).
// --float64-source converts the positions as read instead (PLY text and glTF node transforms are
// float64): Embree's float32 copy is then another triangle than the file's, off by up to half a
// float32 step of the world coordinates.
//
// Per mesh: conversion, load (map + full validation), our build and Embree's rtcCommitScene
// (RTC_BUILD_QUALITY_HIGH), bytes per triangle of everything each tracer touches while tracing, and
// for each ray set Mrays/s of ours (batch API), of ours with t refined (Tracer::Settings::refine_t,
// closest-hit sets), Embree's rtcIntersect1 and its rtcIntersect16 packets, one thread and two (TBB
// arenas), medians of N runs after a warm-up, interleaved run by run.
// Agreement, of ours and of ours with t refined: same hit/miss and t within 1e-4 relative; every
// disagreement is re-checked in long double against both candidate triangles (the file's vertices).
// Accuracy: each tracer's t against the long-double t of the triangle it reported, over all hits
// (relative error quantiles), so that each variant's error stands beside its speed.
//
// Markdown on stdout, progress on stderr, JSON with --json FILE. Exits 1 (and says so loudly) when any
// agreement is below --min-agreement (default 99.99 %), 2 on bad arguments.
#include <embree3/rtcore.h>
#include <malloc.h>
#include <nlohmann/json.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <new>
#include <numeric>
#include <random>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

#include "batch.h"
#include "bench_commit.h"
#include "convert.h"
#include "cpu_clock.h"
#include "memory_policy.h"
#include "open_ivm.h"
#include "render.h"
#include "tracer.h"
#include "writer.h"

// ---- Heap accounting: our tracer's own allocations are measured as the live bytes it adds. ----
namespace {
std::atomic<int64_t> g_heap_live{0};
void* countedAlloc(size_t n) {
    void* p = std::malloc(n ? n : 1);
    if (!p) throw std::bad_alloc();
    g_heap_live += static_cast<int64_t>(malloc_usable_size(p));
    return p;
}
void* countedAlignedAlloc(size_t n, size_t align) {
    void* p = nullptr;
    if (posix_memalign(&p, std::max(align, sizeof(void*)), n ? n : 1) != 0) throw std::bad_alloc();
    g_heap_live += static_cast<int64_t>(malloc_usable_size(p));
    return p;
}
void countedFree(void* p) {
    if (!p) return;
    g_heap_live -= static_cast<int64_t>(malloc_usable_size(p));
    std::free(p);
}
}  // namespace
void* operator new(size_t n) { return countedAlloc(n); }
void* operator new[](size_t n) { return countedAlloc(n); }
void* operator new(size_t n, std::align_val_t a) { return countedAlignedAlloc(n, static_cast<size_t>(a)); }
void* operator new[](size_t n, std::align_val_t a) { return countedAlignedAlloc(n, static_cast<size_t>(a)); }
void operator delete(void* p) noexcept { countedFree(p); }
void operator delete[](void* p) noexcept { countedFree(p); }
void operator delete(void* p, size_t) noexcept { countedFree(p); }
void operator delete[](void* p, size_t) noexcept { countedFree(p); }
void operator delete(void* p, std::align_val_t) noexcept { countedFree(p); }
void operator delete[](void* p, std::align_val_t) noexcept { countedFree(p); }
void operator delete(void* p, size_t, std::align_val_t) noexcept { countedFree(p); }
void operator delete[](void* p, size_t, std::align_val_t) noexcept { countedFree(p); }

namespace ivm {
namespace {

using Clock = std::chrono::steady_clock;
double secondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double median(std::vector<double> v) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double geomean(const std::vector<double>& v) {
    if (v.empty()) return 0;
    double s = 0;
    for (double x : v) s += std::log(x);
    return std::exp(s / v.size());
}

struct Options {
    int repetitions = 5;
    size_t rays = 1 << 18;
    std::string json_path;
    std::string meshes_dir = IVM_SHARED_MESHES_DIR;
    std::vector<std::string> only;  // mesh names; empty: all
    bool smoke = false;
    double min_agreement = 0.9999;
    uint32_t terrain_cells = 512;  // per side
    bool one_level = ConvertSettings{}.bvh_format == IVM_BVH_FORMAT_WIDE8_FLAT;  // --bvh: the files' BVHN format
    // --cpu-time: one-thread runs timed in the calling thread's CPU seconds, not wall seconds (a
    // one-slot task_arena runs its work in the calling thread), so that time another process takes
    // from this one's core is not counted: for A/B runs on a shared, loaded machine.
    bool cpu_time = false;
    // --float64-source: convert the positions as read, not rounded to float32 first (see the top).
    bool float64_source = false;
    // --embree-quality medium: Embree's scene and geometry at RTC_BUILD_QUALITY_MEDIUM (no spatial
    // splits), to see what its spatial splits are worth; the default is high.
    bool embree_medium = false;
    size_t examples = 8;  // --examples N: disagreements kept in full in the JSON, per ray set
};

// ---- Meshes ----

// A height field of cells x cells squares (4 m) far from the origin, as survey data is: the
// coordinates are around (4e5, 120, -6e5), where float32 steps are 1/32 to 1/16 m.
SourceMesh terrain(uint32_t cells) {
    SourceMesh m;
    m.path = "terrain";
    const uint32_t n = cells + 1;
    const double x0 = 4.0e5, z0 = -6.0e5, step = 4.0;
    for (uint32_t j = 0; j < n; ++j)
        for (uint32_t i = 0; i < n; ++i) {
            const double x = i * step, z = j * step;
            const double h = 120 + 40 * std::sin(x / 97) * std::cos(z / 131) + 15 * std::sin((x + z) / 37) +
                             3 * std::sin(x / 7.3) * std::cos(z / 5.1);
            m.positions.insert(m.positions.end(), {x0 + x, h, z0 + z});
        }
    for (uint32_t j = 0; j < cells; ++j)
        for (uint32_t i = 0; i < cells; ++i) {
            const uint32_t a = j * n + i, b = a + 1, c = a + n, d = c + 1;
            m.indices.insert(m.indices.end(), {a, c, b, b, c, d});
        }
    return m;
}

struct MeshSource {
    std::string name;
    std::string path;  // empty: generated
};

// ---- Embree ----

std::atomic<int64_t> g_embree_live{0};
bool embreeMemoryMonitor(void*, ssize_t bytes, bool) {
    g_embree_live += bytes;
    return true;
}
void embreeError(void*, RTCError code, const char* str) { std::fprintf(stderr, "bench_embree: Embree error %d: %s\n", code, str); }

// The file's vertices in world coordinates as float32, 3 per vertex: translation + cluster origin +
// local, in float64, then rounded (all Embree can hold).
std::vector<float> worldVerticesFloat32(const ivm_file& f) {
    std::vector<float> world(3ull * f.vertex_count);
    for (uint32_t c = 0; c < f.cluster_count; ++c) {
        const ivm_cluster& cl = f.clusters[c];
        for (uint64_t i = cl.first_vertex; i < uint64_t{cl.first_vertex} + cl.vertex_count; ++i)
            for (int k = 0; k < 3; ++k)
                world[3 * i + k] = static_cast<float>((f.frame->translation[k] + cl.origin[k]) + double(f.positions[3 * i + k]));
    }
    return world;
}

class EmbreeScene {
public:
    // The file's non-degenerate triangles over `world` (worldVerticesFloat32); primID -> TSRC.
    EmbreeScene(RTCDevice device, const ivm_file& f, const std::vector<float>& world, RTCBuildQuality quality,
                double* commit_s)
        : device_(device) {
        const int64_t before = g_embree_live;
        for (uint32_t s = 0; s < f.triangle_count; ++s)
            if (!(f.triangle_flags[s] & IVM_TRI_DEGENERATE)) prim_source_.push_back(f.source_triangles[s]);
        scene_ = rtcNewScene(device);
        rtcSetSceneBuildQuality(scene_, quality);
        RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
        rtcSetGeometryBuildQuality(g, quality);
        // One float of padding at the end: Embree reads vertices with 16-byte loads.
        auto* v = static_cast<float*>(
            rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), f.vertex_count + 1));
        std::copy(world.begin(), world.end(), v);
        v[3ull * f.vertex_count] = v[3ull * f.vertex_count + 1] = v[3ull * f.vertex_count + 2] = 0;
        auto* idx = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                  3 * sizeof(uint32_t), prim_source_.size()));
        size_t p = 0;
        for (uint32_t s = 0; s < f.triangle_count; ++s)
            if (!(f.triangle_flags[s] & IVM_TRI_DEGENERATE)) {
                for (int j = 0; j < 3; ++j) idx[3 * p + j] = f.indices[3ull * s + j];
                ++p;
            }
        rtcCommitGeometry(g);
        rtcAttachGeometry(scene_, g);
        rtcReleaseGeometry(g);
        const auto t = Clock::now();
        rtcCommitScene(scene_);
        *commit_s = secondsSince(t);
        bytes_ = g_embree_live - before;
    }
    ~EmbreeScene() { rtcReleaseScene(scene_); }
    EmbreeScene(const EmbreeScene&) = delete;
    EmbreeScene& operator=(const EmbreeScene&) = delete;

    RTCScene scene() const { return scene_; }
    // Everything Embree allocated for the scene: its BVH, its copies of the vertex and index buffers.
    int64_t bytes() const { return bytes_; }
    uint32_t source(uint32_t prim) const { return prim_source_[prim]; }

private:
    RTCDevice device_;
    RTCScene scene_;
    std::vector<uint32_t> prim_source_;
    int64_t bytes_ = 0;
};

inline void toEmbree(const RayRecord& r, RTCRay* ray) {
    ray->org_x = r.origin[0];
    ray->org_y = r.origin[1];
    ray->org_z = r.origin[2];
    ray->dir_x = r.dir[0];
    ray->dir_y = r.dir[1];
    ray->dir_z = r.dir[2];
    ray->tnear = r.tmin;
    ray->tfar = r.tmax;
    ray->time = 0;
    ray->mask = ~0u;
    ray->id = 0;
    ray->flags = 0;
}

// Results as the HITS records, but with Embree's primID (mapped to TSRC after the timing).
void embreeIntersect1(const EmbreeScene& s, const RayRecord* rays, size_t n, HitRecord* out, uint32_t threads) {
    tbb::task_arena arena(static_cast<int>(threads));
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 256), [&](const tbb::blocked_range<size_t>& r) {
            RTCIntersectContext ctx;
            rtcInitIntersectContext(&ctx);
            for (size_t i = r.begin(); i != r.end(); ++i) {
                RTCRayHit rh;
                toEmbree(rays[i], &rh.ray);
                rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
                rtcIntersect1(s.scene(), &ctx, &rh);
                if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID)
                    out[i] = {INFINITY, 0, 0, kNoHit};
                else
                    out[i] = {rh.ray.tfar, rh.hit.u, rh.hit.v, rh.hit.primID};
            }
        });
    });
}

void embreeOccluded1(const EmbreeScene& s, const RayRecord* rays, size_t n, HitRecord* out, uint32_t threads) {
    tbb::task_arena arena(static_cast<int>(threads));
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 256), [&](const tbb::blocked_range<size_t>& r) {
            RTCIntersectContext ctx;
            rtcInitIntersectContext(&ctx);
            for (size_t i = r.begin(); i != r.end(); ++i) {
                RTCRay ray;
                toEmbree(rays[i], &ray);
                rtcOccluded1(s.scene(), &ctx, &ray);
                out[i] = {ray.tfar == -INFINITY ? -INFINITY : INFINITY, 0, 0, kNoHit};
            }
        });
    });
}

template <typename Ray16>
void fill16(const RayRecord* rays, size_t first, size_t count, Ray16* p, int* valid) {
    for (size_t j = 0; j < 16; ++j) {
        const bool on = j < count;
        valid[j] = on ? -1 : 0;
        const RayRecord& r = rays[first + (on ? j : 0)];
        p->org_x[j] = r.origin[0];
        p->org_y[j] = r.origin[1];
        p->org_z[j] = r.origin[2];
        p->dir_x[j] = r.dir[0];
        p->dir_y[j] = r.dir[1];
        p->dir_z[j] = r.dir[2];
        p->tnear[j] = r.tmin;
        p->tfar[j] = r.tmax;
        p->time[j] = 0;
        p->mask[j] = ~0u;
        p->id[j] = 0;
        p->flags[j] = 0;
    }
}

void embreeIntersect16(const EmbreeScene& s, const RayRecord* rays, size_t n, HitRecord* out, uint32_t threads,
                       bool coherent) {
    tbb::task_arena arena(static_cast<int>(threads));
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, (n + 15) / 16, 16), [&](const tbb::blocked_range<size_t>& r) {
            RTCIntersectContext ctx;
            rtcInitIntersectContext(&ctx);
            ctx.flags = coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
            alignas(64) RTCRayHit16 rh;
            alignas(64) int valid[16];
            for (size_t b = r.begin(); b != r.end(); ++b) {
                const size_t first = 16 * b, count = std::min<size_t>(16, n - first);
                fill16(rays, first, count, &rh.ray, valid);
                for (int j = 0; j < 16; ++j) rh.hit.geomID[j] = rh.hit.primID[j] = RTC_INVALID_GEOMETRY_ID;
                rtcIntersect16(valid, s.scene(), &ctx, &rh);
                for (size_t j = 0; j < count; ++j)
                    out[first + j] = rh.hit.geomID[j] == RTC_INVALID_GEOMETRY_ID
                                         ? HitRecord{INFINITY, 0, 0, kNoHit}
                                         : HitRecord{rh.ray.tfar[j], rh.hit.u[j], rh.hit.v[j], rh.hit.primID[j]};
            }
        });
    });
}

void embreeOccluded16(const EmbreeScene& s, const RayRecord* rays, size_t n, HitRecord* out, uint32_t threads) {
    tbb::task_arena arena(static_cast<int>(threads));
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, (n + 15) / 16, 16), [&](const tbb::blocked_range<size_t>& r) {
            RTCIntersectContext ctx;
            rtcInitIntersectContext(&ctx);
            alignas(64) RTCRay16 ray;
            alignas(64) int valid[16];
            for (size_t b = r.begin(); b != r.end(); ++b) {
                const size_t first = 16 * b, count = std::min<size_t>(16, n - first);
                fill16(rays, first, count, &ray, valid);
                rtcOccluded16(valid, s.scene(), &ctx, &ray);
                for (size_t j = 0; j < count; ++j)
                    out[first + j] = {ray.tfar[j] == -INFINITY ? -INFINITY : INFINITY, 0, 0, kNoHit};
            }
        });
    });
}

// ---- Rays ----

struct RaySet {
    std::string name;
    bool occlusion = false;
    bool coherent = false;
    std::vector<RayRecord> rays;
};

RayRecord toRecord(const Ray& r) {
    RayRecord out;
    for (int k = 0; k < 3; ++k) {
        out.origin[k] = static_cast<float>(r.origin[k]);
        out.dir[k] = static_cast<float>(r.dir[k]);
    }
    out.tmin = static_cast<float>(r.tnear);
    out.tmax = std::isinf(r.tfar) ? INFINITY : static_cast<float>(r.tfar);
    return out;
}

uint64_t spread3(uint64_t x) {  // 21 bits -> every third bit
    x &= 0x1fffff;
    x = (x | x << 32) & 0x1f00000000ffffull;
    x = (x | x << 16) & 0x1f0000ff0000ffull;
    x = (x | x << 8) & 0x100f00f00f00f00full;
    x = (x | x << 4) & 0x10c30c30c30c30c3ull;
    x = (x | x << 2) & 0x1249249249249249ull;
    return x;
}

std::vector<RaySet> makeRays(const Tracer& tracer, size_t n) {
    std::vector<RaySet> sets;
    double lo[3] = {-1, -1, -1}, hi[3] = {1, 1, 1};
    tracer.worldBounds(lo, hi);

    // Pinhole primary rays of the default camera, scanline order.
    RaySet primary{"primary", false, true, {}};
    const uint32_t w = std::max<uint32_t>(1, static_cast<uint32_t>(std::lround(std::sqrt(n * 4.0 / 3.0))));
    const uint32_t h = std::max<uint32_t>(1, static_cast<uint32_t>(n / w));
    const Camera cam = defaultCamera(tracer, w, h);
    for (uint32_t y = 0; y < h; ++y)
        for (uint32_t x = 0; x < w; ++x) primary.rays.push_back(toRecord(primaryRay(cam, w, h, x, y)));

    // Incoherent: random origins in the box, random unit directions. "ordered": sorted by the Morton
    // code of the origin, so neighbours in the batch start close together; "shuffled": the same rays
    // in random order.
    RaySet ordered{"incoherent ordered", false, false, {}};
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> uni(0, 1);
    std::normal_distribution<double> gauss;
    std::vector<std::pair<uint64_t, RayRecord>> keyed(n);
    for (auto& [key, rec] : keyed) {
        Ray r;
        double d[3], l = 0;
        do {
            l = 0;
            for (double& x : d) {
                x = gauss(rng);
                l += x * x;
            }
        } while (l < 1e-12);
        uint64_t code = 0;
        for (int k = 0; k < 3; ++k) {
            const double u = uni(rng);
            r.origin[k] = lo[k] + u * (hi[k] - lo[k]);
            r.dir[k] = d[k] / std::sqrt(l);
            code |= spread3(static_cast<uint64_t>(u * 2097151.0)) << k;
        }
        key = code;
        rec = toRecord(r);
    }
    std::stable_sort(keyed.begin(), keyed.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& kr : keyed) ordered.rays.push_back(kr.second);
    RaySet shuffled{"incoherent shuffled", false, false, ordered.rays};
    std::shuffle(shuffled.rays.begin(), shuffled.rays.end(), rng);

    // Occlusion: shadow rays from the primary rays' hit points towards a light above the box
    // (unnormalised direction, tmax just short of the light, tmin 1e-4 of the way off the surface).
    RaySet shadow{"occlusion", true, false, {}};
    double light[3], diag = 0;
    for (int k = 0; k < 3; ++k) diag += (hi[k] - lo[k]) * (hi[k] - lo[k]);
    diag = std::sqrt(diag);
    const double offset[3] = {0.3, 1.0, 0.2};
    for (int k = 0; k < 3; ++k) light[k] = 0.5 * (lo[k] + hi[k]) + offset[k] * diag;
    for (const RayRecord& p : primary.rays) {
        const Hit hit = tracer.intersect(toRay(p));
        if (!hit.valid()) continue;
        Ray r;
        for (int k = 0; k < 3; ++k) {
            r.origin[k] = double(p.origin[k]) + hit.t * double(p.dir[k]);
            r.dir[k] = light[k] - r.origin[k];
        }
        r.tnear = 1e-4;
        r.tfar = 1 - 1e-4;
        shadow.rays.push_back(toRecord(r));
    }
    if (shadow.rays.empty()) shadow.rays = ordered.rays;  // nothing seen: any rays will do
    sets.push_back(std::move(primary));
    sets.push_back(std::move(ordered));
    sets.push_back(std::move(shuffled));
    sets.push_back(std::move(shadow));
    return sets;
}

// ---- Long-double re-check ----

struct Exact {
    const ivm_file* f;
    std::vector<uint32_t> slot_of_source;  // TSRC -> slot
    std::vector<uint32_t> cluster_of_slot;

    explicit Exact(const ivm_file& file) : f(&file) {
        slot_of_source.assign(file.triangle_count, kNoHit);
        for (uint32_t s = 0; s < file.triangle_count; ++s) slot_of_source[file.source_triangles[s]] = s;
        cluster_of_slot.resize(file.triangle_count);
        for (uint32_t c = 0; c < file.cluster_count; ++c)
            for (uint32_t s = 0; s < file.clusters[c].triangle_count; ++s)
                cluster_of_slot[file.clusters[c].first_triangle + s] = c;
    }
    // Moller-Trumbore in long double on the file's vertices (translation + origin + local, exact
    // enough in long double); no epsilons.
    bool hit(uint32_t source, const RayRecord& r, long double* t_out, long double* edge_out = nullptr) const {
        const uint32_t s = slot_of_source[source];
        if (s == kNoHit || (f->triangle_flags[s] & IVM_TRI_DEGENERATE)) return false;
        const ivm_cluster& c = f->clusters[cluster_of_slot[s]];
        long double p[3][3];
        for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 3; ++k)
                p[j][k] = ((long double)f->frame->translation[k] + c.origin[k]) + f->positions[3ull * f->indices[3ull * s + j] + k];
        long double e1[3], e2[3], o[3], d[3];
        for (int k = 0; k < 3; ++k) {
            e1[k] = p[1][k] - p[0][k];
            e2[k] = p[2][k] - p[0][k];
            o[k] = (long double)r.origin[k] - p[0][k];
            d[k] = r.dir[k];
        }
        auto cross = [](const long double* a, const long double* b, long double* out) {
            out[0] = a[1] * b[2] - a[2] * b[1];
            out[1] = a[2] * b[0] - a[0] * b[2];
            out[2] = a[0] * b[1] - a[1] * b[0];
        };
        auto dot = [](const long double* a, const long double* b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
        long double pv[3], qv[3];
        cross(d, e2, pv);
        const long double det = dot(e1, pv);
        if (det == 0) return false;
        const long double u = dot(o, pv) / det;
        cross(o, e1, qv);
        const long double v = dot(d, qv) / det;
        const long double t = dot(e2, qv) / det;
        if (edge_out) *edge_out = std::min({u, v, 1 - u - v});  // < 0: outside; near 0: at an edge
        if (u < 0 || v < 0 || u + v > 1) return false;
        if (!(t > r.tmin && t < r.tmax)) return false;
        *t_out = t;
        return true;
    }
};

bool sameT(double a, double b) { return std::fabs(a - b) <= 1e-4 * std::max(std::fabs(a), std::fabs(b)); }

// The additional criterion, in units of float32 rounding: t within kRoundingUlps units of roundoff of
// the ray's largest world coordinate (origin or hit point), along the ray: |a - b| <= kRoundingUlps u
// max_k(|o_k|, |o_k + t d_k|) / |d|. A ray that starts a hair off a surface hits it at a t far below
// what rounding the coordinates to float32 (either tracer's, or Embree's world-space vertices) moves
// the hit point by, so 1e-4 of t cannot hold there for either tracer. 4: both tracers' roundings of
// the point (about one unit each) with a margin of 2; it does not cover grazing rays (the error
// grows with 1 / cos there).
constexpr double kRoundingUlps = 4;
bool sameTWithinRounding(double a, double b, const RayRecord& r) {
    if (sameT(a, b)) return true;
    double m = 0, d2 = 0;
    const double t = std::max(std::fabs(a), std::fabs(b));
    for (int k = 0; k < 3; ++k) {
        m = std::max({m, std::fabs(double(r.origin[k])), std::fabs(double(r.origin[k]) + t * double(r.dir[k]))});
        d2 += double(r.dir[k]) * double(r.dir[k]);
    }
    return d2 > 0 && std::fabs(a - b) <= kRoundingUlps * 0x1p-24 * m / std::sqrt(d2);
}

struct Agreement {
    uint64_t rays = 0, agree = 0, same_triangle = 0, both_hit = 0;
    uint64_t agree_within_rounding = 0;  // agree, or both hit with t within sameTWithinRounding
    uint64_t disagree = 0, ours_confirmed = 0, embree_confirmed = 0;
    uint64_t ours_nearer = 0, embree_nearer = 0;  // of disagreements: whose t is nearer the exact one
    uint64_t packets_equal_single = 0;  // rtcIntersect16 gives rtcIntersect1's record
    nlohmann::json examples = nlohmann::json::array();  // the first few disagreements, in full
    double fraction() const { return rays ? double(agree) / rays : 1.0; }
    double fractionWithinRounding() const { return rays ? double(agree_within_rounding) / rays : 1.0; }
};

// Which answers the long-double re-check of the candidate triangles confirms. A candidate is a
// triangle either tracer reported; the truth among them is the nearest that the exact test hits.
void recheck(const Exact& exact, const RayRecord& r, const HitRecord& ours, const HitRecord& theirs, size_t max_examples,
             Agreement* a) {
    long double best = INFINITY;
    uint32_t best_prim = kNoHit;
    for (uint32_t prim : {ours.prim, theirs.prim}) {
        long double t;
        if (prim != kNoHit && exact.hit(prim, r, &t) && t < best) {
            best = t;
            best_prim = prim;
        }
    }
    auto confirmed = [&](const HitRecord& h) {
        if (best_prim == kNoHit) return h.prim == kNoHit;
        long double t;
        return h.prim != kNoHit && exact.hit(h.prim, r, &t) && sameT(h.t, double(best));
    };
    const bool ours_ok = confirmed(ours), theirs_ok = confirmed(theirs);
    a->ours_confirmed += ours_ok;
    a->embree_confirmed += theirs_ok;
    // Both on the true triangle but neither within 1e-4 (rays that start a hair off the surface):
    // whose t is nearer the exact one.
    if (best_prim != kNoHit && ours.prim == best_prim && theirs.prim == best_prim) {
        const long double eo = std::fabs(ours.t - best), ee = std::fabs(theirs.t - best);
        a->ours_nearer += eo < ee;
        a->embree_nearer += ee < eo;
    }
    if (a->examples.size() < max_examples) {
        auto record = [&](const HitRecord& h) {
            long double t = 0, edge = 0;
            const bool exact_hit = h.prim != kNoHit && exact.hit(h.prim, r, &t, &edge);
            // smallest exact barycentric: how far inside (> 0) or outside (< 0) the triangle the ray passes
            return nlohmann::json{{"t", h.prim == kNoHit ? nlohmann::json(nullptr) : nlohmann::json(h.t)},
                                  {"prim", h.prim == kNoHit ? nlohmann::json(nullptr) : nlohmann::json(h.prim)},
                                  {"exact_t", exact_hit ? nlohmann::json(double(t)) : nlohmann::json(nullptr)},
                                  {"exact_min_barycentric", h.prim == kNoHit ? nlohmann::json(nullptr) : nlohmann::json(double(edge))}};
        };
        a->examples.push_back({{"ray", {r.origin[0], r.origin[1], r.origin[2], r.dir[0], r.dir[1], r.dir[2], r.tmin,
                                        std::isinf(r.tmax) ? 1e300 : double(r.tmax)}},
                               {"ours", record(ours)},
                               {"embree", record(theirs)},
                               {"ours_confirmed", ours_ok},
                               {"embree_confirmed", theirs_ok}});
    }
}

// ---- Environment ----

std::string cpuModel() {
    std::ifstream in("/proc/cpuinfo");
    for (std::string line; std::getline(in, line);)
        if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
    return "unknown";
}
std::string loadAverage() {
    std::ifstream in("/proc/loadavg");
    std::string a, b, c;
    in >> a >> b >> c;
    return a + " " + b + " " + c;
}
std::string compilerName() {
#if defined(__clang__)
    return std::string("clang ") + __clang_version__;
#elif defined(__GNUC__)
    return std::string("GCC ") + __VERSION__;
#else
    return "unknown";
#endif
}

// ---- The run ----

struct Timing {
    double ours = 0, embree1 = 0, embree16 = 0;  // Mrays/s, medians
    double refined = 0;                          // ours with Tracer::Settings::refine_t (closest-hit sets)
};

// How far each tracer's t is from the long-double re-check of the triangle it reported, relative
// (|t - t_exact| / t_exact), over every hit the exact test confirms on that triangle: the accuracy
// side of each variant's speed. Hits the exact test does not confirm (a hair outside the triangle)
// are counted apart; they are what the agreement's re-check is for.
struct TError {
    std::vector<double> rel;
    uint64_t unconfirmed = 0;
    void add(const Exact& exact, const RayRecord& r, const HitRecord& h) {
        long double t;
        if (h.prim == kNoHit) return;
        if (!exact.hit(h.prim, r, &t) || !(t > 0)) {
            ++unconfirmed;
            return;
        }
        rel.push_back(double(std::fabs((long double)h.t - t) / t));
    }
    // The q-quantile (0 <= q <= 1) of the relative errors; sorts once.
    double quantile(double q) {
        if (rel.empty()) return 0;
        if (!std::is_sorted(rel.begin(), rel.end())) std::sort(rel.begin(), rel.end());
        return rel[std::min(rel.size() - 1, static_cast<size_t>(q * double(rel.size())))];
    }
    uint64_t over(double x) const { return std::count_if(rel.begin(), rel.end(), [x](double e) { return e > x; }); }
    nlohmann::json json() {
        return {{"hits", rel.size()}, {"unconfirmed", unconfirmed}, {"p50", quantile(0.5)}, {"p99", quantile(0.99)},
                {"p9999", quantile(0.9999)}, {"max", quantile(1)}, {"over_1e-4", over(1e-4)}};
    }
};

struct SetResult {
    std::string name;
    size_t rays = 0;
    bool occlusion = false;
    Timing t1, t2;
    Agreement agreement;
    Agreement agreement_refined;  // closest-hit sets: ours with refine_t against the same Embree hits
    TError err_ours, err_refined, err_embree;
    TraceCounters work;  // our traversal's work over the whole set (one untimed pass)
};

struct MeshResult {
    std::string name, source;
    uint64_t triangles = 0, traceable = 0;
    double convert_s = 0, load_s = 0, build_s = 0, embree_commit_s = 0;
    uint64_t file_bytes = 0, ours_file_bytes = 0, ours_heap_bytes = 0, embree_bytes = 0;
    uint64_t ours_traced_bytes = 0;  // the tracer's own count (Tracer::tracedBytes)
    // Of the file's vertices (VSRC names their source vertex), how many Embree's float32 world copy
    // gives back exactly as float32(source): all of them means both tracers trace the same triangles.
    uint64_t vertices = 0, vertices_equal_source = 0;
    std::string path;                // our traversal's instruction-set path
    bool file_bvh = false;           // traced the file's BVHN (no build at load)
    std::vector<SetResult> sets;
    uint64_t refine_bytes = 0;       // what refine_t reads besides: TRIS and VPOS
    double oursBytesPerTriangle() const { return double(ours_file_bytes + ours_heap_bytes) / triangles; }
    double refinedBytesPerTriangle() const { return double(ours_file_bytes + ours_heap_bytes + refine_bytes) / triangles; }
    double embreeBytesPerTriangle() const { return double(embree_bytes) / triangles; }
};

// Mrays/s of one run of `fn` over n rays: wall time, or with `cpu` this thread's CPU time.
template <typename Fn>
double mrays(size_t n, bool cpu, Fn&& fn) {
    const auto t = Clock::now();
    const double c = cpu ? bench::threadCpuSeconds() : 0;
    fn();
    const double s = cpu ? bench::threadCpuSeconds() - c : secondsSince(t);
    return s > 0 ? n / s * 1e-6 : 0;
}

bool runMesh(const MeshSource& src, const Options& opt, RTCDevice device, MeshResult* out) {
    MeshResult& m = *out;
    m.name = src.name;
    m.source = src.path;
    std::string error;
    SourceMesh mesh;
    auto t = Clock::now();
    if (src.path.empty()) {
        mesh = terrain(opt.terrain_cells);
    } else if (!importMesh(src.path, &mesh, &error)) {
        std::fprintf(stderr, "bench_embree: %s: %s\n", src.path.c_str(), error.c_str());
        return false;
    }
    // The triangles both tracers can hold (see the top): what a float32 source would have given.
    // Through a volatile float: GCC 12's vectorizer was seen dropping exactly this double -> float ->
    // double rounding (tests/tracer_test.cpp FarRayOriginsAreAsAccurateAsNearOnes).
    if (!opt.float64_source)
        for (double& x : mesh.positions) {
            volatile float rounded = static_cast<float>(x);
            x = rounded;
        }
    PreparedMesh prepared;
    ConvertStats stats;
    ConvertSettings settings;
    settings.source_name = src.name;
    settings.bvh_format = opt.one_level ? IVM_BVH_FORMAT_WIDE8_FLAT : IVM_BVH_FORMAT_WIDE8;
    if (!prepareMesh(mesh, settings, &prepared, &stats, &error)) {
        std::fprintf(stderr, "bench_embree: %s: %s\n", src.name.c_str(), error.c_str());
        return false;
    }
    const std::vector<uint8_t> bytes = serializeIvm(prepared, &error);
    m.convert_s = secondsSince(t);
    if (bytes.empty()) {
        std::fprintf(stderr, "bench_embree: %s: %s\n", src.name.c_str(), error.c_str());
        return false;
    }
    m.file_bytes = bytes.size();
    const std::string path =
        (std::filesystem::temp_directory_path() / ("bench_embree_" + std::to_string(::getpid()) + "_" + src.name + ".ivm")).string();
    if (writeFileAtomic(path, bytes, true, &error) != WriteStatus::kOk) {
        std::fprintf(stderr, "bench_embree: %s: %s\n", path.c_str(), error.c_str());
        return false;
    }

    // Load and build, N times: what a program pays before its first ray.
    std::vector<double> load_s, build_s;
    OpenedIvm opened;
    std::unique_ptr<Tracer> tracer;
    for (int rep = 0; rep < opt.repetitions; ++rep) {
        tracer.reset();
        opened = OpenedIvm();
        Finding finding;
        t = Clock::now();
        if (!openIvm(path, IVM_CHECK_ALL, &opened, &finding, &error)) {
            std::fprintf(stderr, "bench_embree: %s: %s\n", path.c_str(), error.empty() ? formatFinding(finding).c_str() : error.c_str());
            return false;
        }
        load_s.push_back(secondsSince(t));
        const int64_t heap_before = g_heap_live;
        t = Clock::now();
        Tracer::Settings ts;
        ts.build_one_level = opt.one_level;  // for a loader that does not read format 2 (it builds the same tree)
        tracer = std::make_unique<Tracer>(opened.file, ts);
        build_s.push_back(secondsSince(t));
        m.ours_heap_bytes = static_cast<uint64_t>(std::max<int64_t>(0, g_heap_live - heap_before));
    }
    std::filesystem::remove(path);
    m.load_s = median(load_s);
    m.build_s = median(build_s);
    const ivm_file& f = opened.file;
    m.triangles = f.triangle_count;
    m.traceable = tracer->traceableTriangles();
    m.ours_traced_bytes = tracer->tracedBytes();
    m.path = tracePathName(tracer->path());
    m.file_bvh = tracer->usesFileBvh();
    const std::vector<float> world = worldVerticesFloat32(f);
    if (f.source_vertices) {
        m.vertices = f.vertex_count;
        for (uint64_t i = 0; i < f.vertex_count; ++i) {
            bool equal = true;
            for (int k = 0; k < 3; ++k) equal &= world[3 * i + k] == static_cast<float>(mesh.positions[3ull * f.source_vertices[i] + k]);
            m.vertices_equal_source += equal;
        }
    }
    // The sections our queries read: records, TSRC, clusters, frame, and a stored BVH if any; with
    // refine_t also TRIS and VPOS.
    m.refine_bytes = uint64_t(f.triangle_count) * 12 + uint64_t(f.vertex_count) * 12;
    m.ours_file_bytes = uint64_t(f.triangle_count) * f.record_floats * 4 + uint64_t(f.triangle_count) * 4 +
                        uint64_t(f.cluster_count) * sizeof(ivm_cluster) + sizeof(ivm_frame) + f.bvh_nodes_size;

    std::vector<double> commit_s;
    std::unique_ptr<EmbreeScene> embree;
    for (int rep = 0; rep < opt.repetitions; ++rep) {
        embree.reset();
        double s = 0;
        embree = std::make_unique<EmbreeScene>(device, f, world, opt.embree_medium ? RTC_BUILD_QUALITY_MEDIUM : RTC_BUILD_QUALITY_HIGH, &s);
        commit_s.push_back(s);
    }
    m.embree_commit_s = median(commit_s);
    m.embree_bytes = static_cast<uint64_t>(std::max<int64_t>(0, embree->bytes()));
    std::fprintf(stderr, "bench_embree: %s: %llu triangles, convert %.2f s, load %.4f s, build %.4f s, Embree commit %.4f s\n",
                 m.name.c_str(), (unsigned long long)m.triangles, m.convert_s, m.load_s, m.build_s, m.embree_commit_s);

    // The same file traced with t refined (Tracer::Settings::refine_t), timed and checked beside it.
    Tracer::Settings rs;
    rs.build_one_level = opt.one_level;
    rs.refine_t = true;
    const Tracer refined(f, rs);

    const Exact exact(f);
    for (RaySet& set : makeRays(*tracer, opt.rays)) {
        SetResult sr;
        sr.name = set.name;
        sr.occlusion = set.occlusion;
        sr.rays = set.rays.size();
        const size_t n = set.rays.size();
        const RayRecord* rays = set.rays.data();
        std::vector<HitRecord> ours(n), e1(n), e16(n), ref(set.occlusion ? 0 : n);
        for (uint32_t threads : {1u, 2u}) {
            BatchSettings bs;
            bs.threads = threads;
            auto runOurs = [&] {
                if (set.occlusion) occludedBatch(*tracer, rays, n, ours.data(), bs);
                else intersectBatch(*tracer, rays, n, ours.data(), bs);
            };
            auto runRefined = [&] { intersectBatch(refined, rays, n, ref.data(), bs); };
            auto runE1 = [&] {
                if (set.occlusion) embreeOccluded1(*embree, rays, n, e1.data(), threads);
                else embreeIntersect1(*embree, rays, n, e1.data(), threads);
            };
            auto runE16 = [&] {
                if (set.occlusion) embreeOccluded16(*embree, rays, n, e16.data(), threads);
                else embreeIntersect16(*embree, rays, n, e16.data(), threads, set.coherent);
            };
            runOurs(), runE1(), runE16();  // warm-up
            if (!set.occlusion) runRefined();
            std::vector<double> a, b, c, d;
            const bool cpu = opt.cpu_time && threads == 1;
            for (int rep = 0; rep < opt.repetitions; ++rep) {
                a.push_back(mrays(n, cpu, runOurs));
                if (!set.occlusion) d.push_back(mrays(n, cpu, runRefined));
                b.push_back(mrays(n, cpu, runE1));
                c.push_back(mrays(n, cpu, runE16));
            }
            Timing& tm = threads == 1 ? sr.t1 : sr.t2;
            tm = {median(a), median(b), median(c), set.occlusion ? 0.0 : median(d)};
        }
        // What our traversal did, per ray (an untimed pass; the counts are the same on every path).
        for (size_t i = 0; i < n; ++i) {
            if (set.occlusion) tracer->occluded(toRay(rays[i]), &sr.work);
            else tracer->intersect(toRay(rays[i]), &sr.work);
        }
        // Agreement (results are the same for any thread count; these are the last run's), of ours
        // and of ours with t refined, against the same Embree hits.
        for (size_t i = 0; i < n; ++i) {
            if (e1[i].prim != kNoHit) e1[i].prim = embree->source(e1[i].prim);
            if (e16[i].prim != kNoHit) e16[i].prim = embree->source(e16[i].prim);
            sr.agreement.packets_equal_single += std::memcmp(&e1[i], &e16[i], sizeof(HitRecord)) == 0;
        }
        auto agreementOf = [&](const std::vector<HitRecord>& ours, const Tracer& tr, Agreement& ag) {
            for (size_t i = 0; i < n; ++i) {
                const HitRecord theirs = e1[i];
                ++ag.rays;
                const bool oh = set.occlusion ? ours[i].t == -INFINITY : ours[i].prim != kNoHit;
                const bool eh = set.occlusion ? theirs.t == -INFINITY : theirs.prim != kNoHit;
                bool agree = oh == eh;
                if (agree && oh && !set.occlusion) {
                    ++ag.both_hit;
                    ag.same_triangle += ours[i].prim == theirs.prim;
                    agree = sameT(ours[i].t, theirs.t);
                    ag.agree_within_rounding += !agree && sameTWithinRounding(ours[i].t, theirs.t, rays[i]);
                }
                if (agree) {
                    ++ag.agree;
                    ++ag.agree_within_rounding;
                    continue;
                }
                ++ag.disagree;
                if (!set.occlusion) {
                    recheck(exact, rays[i], ours[i], theirs, opt.examples, &ag);
                } else {
                    // The candidates of an any-hit disagreement: each tracer's closest hit on the interval.
                    HitRecord oc = toHitRecord(tr.intersect(toRay(rays[i]))), ec;
                    embreeIntersect1(*embree, rays + i, 1, &ec, 1);
                    if (ec.prim != kNoHit) ec.prim = embree->source(ec.prim);
                    // An occluded answer stands for its closest hit, an unoccluded one for a miss.
                    if (!oh) oc = {INFINITY, 0, 0, kNoHit};
                    if (!eh) ec = {INFINITY, 0, 0, kNoHit};
                    recheck(exact, rays[i], oc, ec, opt.examples, &ag);
                }
            }
        };
        agreementOf(ours, *tracer, sr.agreement);
        const Agreement& ag = sr.agreement;
        if (!set.occlusion) {
            agreementOf(ref, refined, sr.agreement_refined);
            for (size_t i = 0; i < n; ++i) {
                sr.err_ours.add(exact, rays[i], ours[i]);
                sr.err_refined.add(exact, rays[i], ref[i]);
                sr.err_embree.add(exact, rays[i], e1[i]);
            }
        }
        std::fprintf(stderr,
                     "bench_embree: %s / %s: %zu rays, 1T ours %.2f Embree %.2f (x16 %.2f), 2T ours %.2f Embree %.2f "
                     "Mrays/s, agreement %.4f %%; per ray %.1f nodes, %.1f clusters, %.1f triangle tests\n",
                     m.name.c_str(), sr.name.c_str(), n, sr.t1.ours, sr.t1.embree1, sr.t1.embree16, sr.t2.ours,
                     sr.t2.embree1, 100 * ag.fraction(), double(sr.work.node_visits) / n,
                     double(sr.work.cluster_visits) / n, double(sr.work.triangle_tests) / n);
        m.sets.push_back(std::move(sr));
    }
    return true;
}

int usage(const char* why) {
    std::fprintf(stderr,
                 "bench_embree: %s\n"
                 "usage: bench_embree [--repetitions N (5)] [--rays N (262144)] [--json FILE|-] [--meshes DIR]\n"
                 "                    [--only NAME,...] [--terrain-cells N (512)] [--min-agreement F (0.9999)] [--smoke]\n"
                 "                    [--bvh two-level|one-level (one-level)] [--cpu-time] [--float64-source]\n"
                 "                    [--embree-quality high|medium (high)] [--examples N (8)]\n"
                 "  meshes: bunny dragon 2CylinderEngine (from DIR, skipped when absent) terrain (generated)\n"
                 "  --smoke: a 48x48-cell terrain, 3000 rays, 1 repetition, agreement >= 99.9 %% (the CTest smoke test)\n"
                 "  --cpu-time: time the one-thread runs in the thread's CPU seconds, not wall seconds (A/B runs on\n"
                 "              a loaded machine: time taken by other processes is not counted)\n"
                 "  --float64-source: convert the mesh's positions as read (float64), not rounded to float32 first;\n"
                 "              Embree's float32 copy of the triangles is then not the file's\n",
                 why);
    return 2;
}

int run(int argc, char** argv) {
    Options opt;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto value = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
        const char* v = nullptr;
        if (a == "--smoke") {
            opt.smoke = true;
        } else if (a == "--repetitions" && (v = value())) {
            opt.repetitions = std::atoi(v);
        } else if (a == "--rays" && (v = value())) {
            opt.rays = std::strtoull(v, nullptr, 10);
        } else if (a == "--json" && (v = value())) {
            opt.json_path = v;
        } else if (a == "--meshes" && (v = value())) {
            opt.meshes_dir = v;
        } else if (a == "--terrain-cells" && (v = value())) {
            opt.terrain_cells = static_cast<uint32_t>(std::atoi(v));
        } else if (a == "--min-agreement" && (v = value())) {
            opt.min_agreement = std::atof(v);
        } else if (a == "--bvh" && (v = value()) && (std::string(v) == "two-level" || std::string(v) == "one-level")) {
            opt.one_level = std::string(v) == "one-level";
        } else if (a == "--float64-source") {
            opt.float64_source = true;
        } else if (a == "--embree-quality" && (v = value()) && (std::string(v) == "high" || std::string(v) == "medium")) {
            opt.embree_medium = std::string(v) == "medium";
        } else if (a == "--examples" && (v = value())) {
            opt.examples = std::strtoull(v, nullptr, 10);
        } else if (a == "--cpu-time") {
            opt.cpu_time = true;
        } else if (a == "--only" && (v = value())) {
            std::string s = v;
            for (size_t p = 0; p != std::string::npos;) {
                const size_t q = s.find(',', p);
                opt.only.push_back(s.substr(p, q == std::string::npos ? q : q - p));
                p = q == std::string::npos ? q : q + 1;
            }
        } else if (a == "--help" || a == "-h") {
            usage("the reference tracer against Embree 3");
            return 0;
        } else {
            return usage(("unknown or incomplete argument '" + a + "'").c_str());
        }
    }
    if (opt.repetitions < 1 || opt.rays < 16 || opt.terrain_cells < 2) return usage("bad value");
    if (opt.smoke) {
        opt.repetitions = 1;
        opt.rays = 3000;
        opt.terrain_cells = 48;
        opt.only = {"terrain"};
        // 3000 rays cannot resolve 1e-4: the smoke run allows 3 disagreements.
        opt.min_agreement = std::min(opt.min_agreement, 0.999);
    }

    std::vector<MeshSource> sources = {{"bunny", opt.meshes_dir + "/scan/bun_zipper.ply"},
                                       {"dragon", opt.meshes_dir + "/scan/dragon_vrip.ply"},
                                       {"2CylinderEngine", opt.meshes_dir + "/gltf/2CylinderEngine.glb"},
                                       {"terrain", ""}};

    RTCDevice device = rtcNewDevice(nullptr);
    if (!device) {
        std::fprintf(stderr, "bench_embree: cannot create an Embree device\n");
        return 1;
    }
    rtcSetDeviceErrorFunction(device, embreeError, nullptr);
    rtcSetDeviceMemoryMonitorFunction(device, embreeMemoryMonitor, nullptr);

    const std::string load_before = loadAverage();
    std::vector<MeshResult> results;
    std::vector<std::string> skipped;
    bool failed = false;
    for (const MeshSource& src : sources) {
        if (!opt.only.empty() && std::find(opt.only.begin(), opt.only.end(), src.name) == opt.only.end()) continue;
        std::error_code ec;
        if (!src.path.empty() && !std::filesystem::exists(src.path, ec)) {
            std::fprintf(stderr, "bench_embree: skipping %s: no %s\n", src.name.c_str(), src.path.c_str());
            skipped.push_back(src.name);
            continue;
        }
        MeshResult m;
        if (!runMesh(src, opt, device, &m)) {
            failed = true;
            continue;
        }
        results.push_back(std::move(m));
    }
    rtcReleaseDevice(device);
    const std::string load_after = loadAverage();

    // ---- Report ---- (Markdown on stdout, or on stderr when the JSON goes to stdout)
    FILE* md = opt.json_path == "-" ? stderr : stdout;
    const std::string commit = IVM_BENCH_BUILD_COMMIT;
    const std::string dirty = IVM_BENCH_BUILD_DIRTY;
    const unsigned cores = std::thread::hardware_concurrency();
    std::fprintf(md, "## Tracer vs Embree %s (bench_embree)\n\n", RTC_VERSION_STRING);
    std::fprintf(md, "- CPU: %s, %u logical cores; load average %s before, %s after\n", cpuModel().c_str(), cores,
                load_before.c_str(), load_after.c_str());
    std::fprintf(md, "- compiler: %s; commit %s%s%s\n", compilerName().c_str(), commit.c_str(), dirty.empty() ? "" : " + uncommitted: ",
                dirty.c_str());
    std::string paths;
    for (const MeshResult& m : results)
        paths += (paths.empty() ? "" : ", ") + m.name + ": " + m.path + (m.file_bvh ? " on the file's BVHN" : " on a BVH built at load");
    std::fprintf(md, "- our tracer: %s (IVM_TRACER_PATH=scalar|avx2|avx512 forces one); Embree %s, rtcIntersect1 / rtcOccluded1, "
                 "%s, default scene flags\n",
                 paths.c_str(), RTC_VERSION_STRING, opt.embree_medium ? "RTC_BUILD_QUALITY_MEDIUM (--embree-quality medium)" : "RTC_BUILD_QUALITY_HIGH");
    std::string same;
    for (const MeshResult& m : results)
        same += (same.empty() ? "" : ", ") + m.name + " " + std::to_string(m.vertices_equal_source) + " of " + std::to_string(m.vertices);
    std::fprintf(md, "- triangles: %s; the file's vertices whose float32 world copy (Embree's) is float32(source): %s\n",
                 opt.float64_source ? "the source's float64 positions converted as read (--float64-source)"
                                    : "the source's world positions rounded to float32, then converted (both tracers trace the same float32 triangles)",
                 same.c_str());
    std::fprintf(md, "- %d timed runs after one warm-up, medians; runs of ours, Embree x1 and x16 interleaved; %zu rays a set%s\n\n",
                opt.repetitions, opt.rays, opt.cpu_time ? "; 1-thread runs timed in thread CPU seconds (--cpu-time)" : "");

    std::fprintf(md, "| mesh | triangles | ours: load + build ms | Embree commit ms | ratio | ours B/tri | Embree B/tri | ratio | "
                "ours, t refined: B/tri | ratio |\n");
    std::fprintf(md, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for (const MeshResult& m : results)
        std::fprintf(md, "| %s | %llu | %.1f + %.1f | %.1f | %.3f | %.1f | %.1f | %.2f | %.1f | %.2f |\n", m.name.c_str(),
                    (unsigned long long)m.triangles, 1e3 * m.load_s, 1e3 * m.build_s, 1e3 * m.embree_commit_s,
                    (m.load_s + m.build_s) / m.embree_commit_s, m.oursBytesPerTriangle(), m.embreeBytesPerTriangle(),
                    m.oursBytesPerTriangle() / m.embreeBytesPerTriangle(), m.refinedBytesPerTriangle(),
                    m.refinedBytesPerTriangle() / m.embreeBytesPerTriangle());
    std::fprintf(md, "\nMrays/s (ratio = ours / Embree rtcIntersect1 or rtcOccluded1, same run):\n\n");
    std::fprintf(md, "| mesh | rays | 1T ours | 1T Embree | 1T ratio | 2T ours | 2T Embree | 2T ratio | Embree x16 1T / 2T | "
                "agreement | agreement, t also within 4 u of the coordinates | disagreements: ours / Embree confirmed; same triangle, t nearer: ours / Embree |\n");
    std::fprintf(md, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    std::vector<std::string> low, favours_embree;
    for (const MeshResult& m : results)
        for (const SetResult& s : m.sets) {
            const Agreement& a = s.agreement;
            std::fprintf(md, "| %s | %s | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f / %.2f | %.4f %% | %.4f %% | %llu: %llu / %llu; %llu / %llu |\n",
                        m.name.c_str(), s.name.c_str(), s.t1.ours, s.t1.embree1, s.t1.ours / s.t1.embree1, s.t2.ours,
                        s.t2.embree1, s.t2.ours / s.t2.embree1, s.t1.embree16, s.t2.embree16, 100 * a.fraction(),
                        100 * a.fractionWithinRounding(),
                        (unsigned long long)a.disagree, (unsigned long long)a.ours_confirmed,
                        (unsigned long long)a.embree_confirmed, (unsigned long long)a.ours_nearer,
                        (unsigned long long)a.embree_nearer);
            if (a.fraction() < opt.min_agreement) low.push_back(m.name + " / " + s.name);
            if (a.embree_confirmed > a.ours_confirmed) favours_embree.push_back(m.name + " / " + s.name);
        }
    std::fprintf(md, "\nOurs with t refined (`Tracer::Settings::refine_t`: a hit nearer the ray origin than its cluster's "
                "reach / 16 gets t again in float64 from the triangle's vertices), closest-hit sets, the same runs:\n\n");
    std::fprintf(md, "| mesh | rays | 1T refined | 1T ratio | 2T refined | 2T ratio | refined / ours 1T, 2T | agreement | "
                "disagreements: refined / Embree confirmed; same triangle, t nearer: refined / Embree |\n");
    std::fprintf(md, "|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for (const MeshResult& m : results)
        for (const SetResult& s : m.sets) {
            if (s.occlusion) continue;
            const Agreement& a = s.agreement_refined;
            std::fprintf(md, "| %s | %s | %.2f | %.2f | %.2f | %.2f | %.3f, %.3f | %.4f %% | %llu: %llu / %llu; %llu / %llu |\n",
                        m.name.c_str(), s.name.c_str(), s.t1.refined, s.t1.refined / s.t1.embree1, s.t2.refined,
                        s.t2.refined / s.t2.embree1, s.t1.refined / s.t1.ours, s.t2.refined / s.t2.ours, 100 * a.fraction(),
                        (unsigned long long)a.disagree, (unsigned long long)a.ours_confirmed,
                        (unsigned long long)a.embree_confirmed, (unsigned long long)a.ours_nearer,
                        (unsigned long long)a.embree_nearer);
            if (a.embree_confirmed > a.ours_confirmed) favours_embree.push_back(m.name + " / " + s.name + " (t refined)");
        }
    std::fprintf(md, "\nt against the long-double re-check of the triangle each tracer reported, relative error "
                "|t - t_exact| / t_exact over the hits the exact test confirms: p50 / p99 / p99.99 / max (hits over 1e-4):\n\n");
    std::fprintf(md, "| mesh | rays | ours | ours, t refined | Embree rtcIntersect1 |\n|---|---|---|---|---|\n");
    for (MeshResult& m : results)
        for (SetResult& s : m.sets) {
            if (s.occlusion) continue;
            auto cell = [](TError& e) {
                char b[160];
                std::snprintf(b, sizeof b, "%.1e / %.1e / %.1e / %.1e (%llu)", e.quantile(0.5), e.quantile(0.99),
                              e.quantile(0.9999), e.quantile(1), (unsigned long long)e.over(1e-4));
                return std::string(b);
            };
            std::fprintf(md, "| %s | %s | %s | %s | %s |\n", m.name.c_str(), s.name.c_str(), cell(s.err_ours).c_str(),
                        cell(s.err_refined).c_str(), cell(s.err_embree).c_str());
        }
    nlohmann::json geo = nlohmann::json::object();
    if (!results.empty()) {
        std::fprintf(md, "\nGeometric means over the meshes of ours / Embree:\n\n| rays | 1 thread | 2 threads | t refined, 1 thread | "
                    "t refined, 2 threads |\n|---|---:|---:|---:|---:|\n");
        for (size_t k = 0; k < results[0].sets.size(); ++k) {
            std::vector<double> r1, r2, f1, f2;
            for (const MeshResult& m : results) {
                r1.push_back(m.sets[k].t1.ours / m.sets[k].t1.embree1);
                r2.push_back(m.sets[k].t2.ours / m.sets[k].t2.embree1);
                f1.push_back(m.sets[k].t1.refined / m.sets[k].t1.embree1);
                f2.push_back(m.sets[k].t2.refined / m.sets[k].t2.embree1);
            }
            if (results[0].sets[k].occlusion) {
                std::fprintf(md, "| %s | %.3f | %.3f | | |\n", results[0].sets[k].name.c_str(), geomean(r1), geomean(r2));
                geo[results[0].sets[k].name] = {{"threads_1", geomean(r1)}, {"threads_2", geomean(r2)}};
            } else {
                std::fprintf(md, "| %s | %.3f | %.3f | %.3f | %.3f |\n", results[0].sets[k].name.c_str(), geomean(r1), geomean(r2),
                             geomean(f1), geomean(f2));
                geo[results[0].sets[k].name] = {{"threads_1", geomean(r1)}, {"threads_2", geomean(r2)},
                                                {"t_refined_threads_1", geomean(f1)}, {"t_refined_threads_2", geomean(f2)}};
            }
        }
        std::vector<double> bpt;
        for (const MeshResult& m : results) bpt.push_back(m.oursBytesPerTriangle() / m.embreeBytesPerTriangle());
        std::vector<double> rbpt;
        for (const MeshResult& m : results) rbpt.push_back(m.refinedBytesPerTriangle() / m.embreeBytesPerTriangle());
        std::fprintf(md, "| bytes per triangle | %.3f | | %.3f | |\n", geomean(bpt), geomean(rbpt));
        geo["bytes_per_triangle"] = geomean(bpt);
        geo["t_refined_bytes_per_triangle"] = geomean(rbpt);
    }
    for (const std::string& s : skipped) std::fprintf(md, "\nskipped %s: mesh not found under %s\n", s.c_str(), opt.meshes_dir.c_str());

    if (!opt.json_path.empty()) {
        nlohmann::json doc = {{"generator", "bench_embree"},
                              {"schema_version", 1},
                              {"environment",
                               {{"cpu", cpuModel()},
                                {"logical_cores", cores},
                                {"compiler", compilerName()},
                                {"commit", commit},
                                {"uncommitted", dirty},
                                {"embree", RTC_VERSION_STRING},
                                {"load_average_before", load_before},
                                {"load_average_after", load_after}}},
                              {"repetitions", opt.repetitions},
                              {"one_thread_timing", opt.cpu_time ? "thread_cpu_seconds" : "wall_seconds"},
                              {"rays_per_set", opt.rays},
                              {"source_positions", opt.float64_source ? "float64" : "float32"},
                              {"embree_build_quality", opt.embree_medium ? "medium" : "high"},
                              {"bvh", opt.one_level ? "one-level" : "two-level"},
                              {"skipped", skipped},
                              {"geometric_means", geo}};
        nlohmann::json meshes = nlohmann::json::array();
        for (MeshResult& m : results) {
            nlohmann::json sets = nlohmann::json::array();
            for (SetResult& s : m.sets) {
                auto timing = [&](const Timing& t) {
                    nlohmann::json j{{"ours", t.ours}, {"embree_intersect1", t.embree1}, {"embree_intersect16", t.embree16}};
                    if (!s.occlusion) j["ours_t_refined"] = t.refined;
                    return j;
                };
                auto agreementJson = [](const Agreement& a) {
                    return nlohmann::json{{"fraction", a.fraction()},
                                          {"fraction_t_within_4u_of_coordinates", a.fractionWithinRounding()},
                                          {"agree", a.agree},
                                          {"both_hit", a.both_hit},
                                          {"same_triangle", a.same_triangle},
                                          {"disagree", a.disagree},
                                          {"ours_confirmed", a.ours_confirmed},
                                          {"embree_confirmed", a.embree_confirmed},
                                          {"ours_nearer_exact_t", a.ours_nearer},
                                          {"embree_nearer_exact_t", a.embree_nearer},
                                          {"embree_packets_equal_single", a.packets_equal_single},
                                          {"examples", a.examples}};
                };
                sets.push_back({{"rays", s.name},
                                {"count", s.rays},
                                {"mrays_s_1_thread", timing(s.t1)},
                                {"mrays_s_2_threads", timing(s.t2)},
                                {"ours_per_ray",
                                 {{"node_visits", double(s.work.node_visits) / s.rays},
                                  {"cluster_visits", double(s.work.cluster_visits) / s.rays},
                                  {"triangle_tests", double(s.work.triangle_tests) / s.rays}}},
                                {"agreement", agreementJson(s.agreement)}});
                if (!s.occlusion) {
                    nlohmann::json& j = sets.back();
                    s.agreement_refined.packets_equal_single = s.agreement.packets_equal_single;
                    j["agreement_t_refined"] = agreementJson(s.agreement_refined);
                    j["t_relative_error"] = {{"ours", s.err_ours.json()},
                                             {"ours_t_refined", s.err_refined.json()},
                                             {"embree_intersect1", s.err_embree.json()}};
                }
            }
            meshes.push_back({{"name", m.name},
                              {"path", m.source},
                              {"tracer_path", m.path},
                              {"tracer_uses_file_bvh", m.file_bvh},
                              {"ours_traced_bytes_by_tracer", m.ours_traced_bytes},
                              {"vertices", m.vertices},
                              {"vertices_equal_float32_source", m.vertices_equal_source},
                              {"triangles", m.triangles},
                              {"traceable_triangles", m.traceable},
                              {"convert_s", m.convert_s},
                              {"load_s", m.load_s},
                              {"build_s", m.build_s},
                              {"embree_commit_s", m.embree_commit_s},
                              {"file_bytes", m.file_bytes},
                              {"ours_file_bytes_touched", m.ours_file_bytes},
                              {"ours_heap_bytes", m.ours_heap_bytes},
                              {"embree_bytes", m.embree_bytes},
                              {"ours_bytes_per_triangle", m.oursBytesPerTriangle()},
                              {"ours_t_refined_bytes_per_triangle", m.refinedBytesPerTriangle()},
                              {"embree_bytes_per_triangle", m.embreeBytesPerTriangle()},
                              {"sets", sets}});
        }
        doc["meshes"] = meshes;
        const std::string text = doc.dump(2) + "\n";
        std::string error;
        if (opt.json_path == "-") {
            std::fwrite(text.data(), 1, text.size(), stdout);
        } else if (writeFileAtomic(opt.json_path, std::vector<uint8_t>(text.begin(), text.end()), true, &error) !=
            WriteStatus::kOk) {
            std::fprintf(stderr, "bench_embree: %s: %s\n", opt.json_path.c_str(), error.c_str());
            return 1;
        }
    }
    if (!favours_embree.empty()) {
        std::fprintf(md, "\nThe long-double re-check confirms Embree more often than ours on:");
        for (const std::string& s : favours_embree) std::fprintf(md, " %s;", s.c_str());
        std::fprintf(md, "\n");
    }
    if (!low.empty()) {
        std::fprintf(stderr, "\nbench_embree: FAILED: agreement with Embree below %.4f %% on:\n", 100 * opt.min_agreement);
        for (const std::string& s : low) std::fprintf(stderr, "  %s\n", s.c_str());
        std::fprintf(md, "\n**FAILED: agreement below %.4f %% on %zu ray set(s)**\n", 100 * opt.min_agreement, low.size());
        return 1;
    }
    if (failed) return 1;
    return 0;
}

}  // namespace
}  // namespace ivm

int main(int argc, char** argv) {
    ivm::applyMemoryPolicy();  // as `ivm` runs (tool/memory_policy.h)
    return ivm::run(argc, argv);
}
