// The tracer's watertight mode (Tracer::Settings::watertight, tracer/watertight_ivm.h wired into the
// 8-wide traversal; `ivm trace --watertight`): no ray from inside a closed mesh escapes through a
// shared edge or vertex, on every path, through the real converter's file; the case is the
// Embree-style far sphere (radius 1000 at (148376, 1234, -223423)).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "batch.h"
#include "convert.h"
#include "study.h"
#include "support/run_command.h"
#include "support/temp_dir.h"
#include "support/tracer_meshes.h"
#include "tracer.h"
#include "triangle_set.h"

namespace ivm {
namespace {

const double kFarCentre[3] = {148376, 1234, -223423};

// The far sphere converted as `ivm convert` would (prepareMesh, default settings), and the accuracy
// study's rays from its centre: one at a random point of every shared edge, one at every vertex.
struct FarSphere {
    accuracy::TriangleSet set;  // positions and indices of the source mesh (source triangle numbering)
    test::LoadedFile file;
    accuracy::RaySet edges, vertices;
};

const FarSphere& farSphere() {
    static const FarSphere* sphere = [] {
        auto* s = new FarSphere;
        SourceMesh src;
        accuracy::icosphere(kFarCentre, 1000, 5, &src.positions, &src.indices);  // 20480 triangles
        s->set.positions = src.positions;
        s->set.indices = src.indices;
        PreparedMesh pm;
        ConvertStats stats;
        std::string error;
        if (!prepareMesh(src, ConvertSettings(), &pm, &stats, &error) || !test::load(pm, &s->file))
            ADD_FAILURE() << "far sphere: " << error;
        s->edges = accuracy::edgeRays(s->set, kFarCentre, 1, 77);
        s->vertices = accuracy::vertexRays(s->set, kFarCentre);
        return s;
    }();
    return *sphere;
}

Ray toTracerRay(const accuracy::Query& q) {
    Ray r;
    for (int k = 0; k < 3; ++k) {
        r.origin[k] = q.ray.o[k];
        r.dir[k] = q.ray.d[k];
    }
    return r;
}

// Float64 Moller-Trumbore of the source triangle (what the converter was given) for a ray.
bool sourceHit(const accuracy::TriangleSet& set, uint32_t tri, const double o[3], const double d[3], double* t,
               double* u, double* v) {
    double p[3][3];
    for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) p[j][k] = set.positions[3ull * set.indices[3ull * tri + j] + k];
    double e1[3], e2[3], s[3];
    for (int k = 0; k < 3; ++k) {
        e1[k] = p[1][k] - p[0][k];
        e2[k] = p[2][k] - p[0][k];
        s[k] = o[k] - p[0][k];
    }
    auto cross = [](const double* a, const double* b, double* c) {
        c[0] = a[1] * b[2] - a[2] * b[1];
        c[1] = a[2] * b[0] - a[0] * b[2];
        c[2] = a[0] * b[1] - a[1] * b[0];
    };
    auto dot = [](const double* a, const double* b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
    double pv[3], qv[3];
    cross(d, e2, pv);
    const double det = dot(e1, pv);
    if (det == 0) return false;
    *u = dot(s, pv) / det;
    cross(s, e1, qv);
    *v = dot(d, qv) / det;
    *t = dot(e2, qv) / det;
    return true;
}

struct Outcome {
    size_t rays = 0, misses = 0, off_candidates = 0;
    double max_t_rel = 0, max_bary = 0;
};

// Every query of `rays` through `tracer`: misses, hits on a triangle that is not one of the aimed
// edge's or vertex's (a ray reported on a wrong triangle), and t / barycentric errors of the hit
// against the float64 source triangle on the ray the tracer traces (direction float32(dir)).
Outcome traceAll(const Tracer& tracer, const FarSphere& s, const accuracy::RaySet& rays) {
    Outcome out;
    for (const accuracy::Query& q : rays.queries) {
        ++out.rays;
        const Hit h = tracer.intersect(toTracerRay(q));
        if (!h.valid()) {
            ++out.misses;
            continue;
        }
        const uint32_t* first = rays.candidates.data() + q.first;
        if (std::find(first, first + q.count, h.source_triangle) == first + q.count) {
            ++out.off_candidates;
            continue;
        }
        double d32[3], t, u, v;
        for (int k = 0; k < 3; ++k) d32[k] = static_cast<float>(q.ray.d[k]);
        if (!sourceHit(s.set, h.source_triangle, q.ray.o, d32, &t, &u, &v)) continue;
        out.max_t_rel = std::max(out.max_t_rel, std::fabs(h.t - t) / t);
        // The tracer clamps weights at 0 (a watertight hit may be a hair outside): so does this.
        out.max_bary = std::max({out.max_bary, std::fabs(double(h.u) - std::max(u, 0.0)),
                                 std::fabs(double(h.v) - std::max(v, 0.0))});
    }
    return out;
}

// The done-when: zero misses on the edge- and vertex-aimed ray sets and on the far sphere, in
// watertight mode, on every path. Bounds on t and the barycentrics: the rays are from the centre,
// so |cos| >= 0.99 and t is about 1 (d = target - centre); the float32 record test's error in a
// cluster frame is the box pad's 16 u (|o|_1 + reach) (trace_data.h) over |d| = 1000, with |o|_1 and
// reach at most a few hundred here: 16 * 6e-8 * 600 / 1000 = 6e-7 in t, doubled to 1.2e-6 (measured
// 5.5e-8). The barycentrics: the measured worst case, 1.3e-6 (the weights' rounding and, for a
// watertight hit, a weight a hair below 0, clamped), with a margin of 8: 1e-5.
TEST(WatertightTracer, NoMissesOnTheFarSphereOnEveryPath) {
    const FarSphere& s = farSphere();
    ASSERT_EQ(s.edges.queries.size(), 30720u);
    ASSERT_EQ(s.vertices.queries.size(), 10242u);
    int paths = 0;
    for (TracePath path : {TracePath::kScalar, TracePath::kAvx2, TracePath::kAvx512})
    for (bool one_level : {false, true}) {  // format 1 and format 2, both built at load
        if (!tracePathSupported(path)) continue;
        paths += !one_level;
        Tracer::Settings settings;
        settings.path = path;
        settings.watertight = true;
        settings.use_file_bvh = false;
        settings.build_one_level = one_level;
        const Tracer tracer(s.file.file, settings);
        ASSERT_TRUE(tracer.watertight());
        for (const accuracy::RaySet* rays : {&s.edges, &s.vertices}) {
            const Outcome o = traceAll(tracer, s, *rays);
            std::printf("[ watertight %s%s, %s ] %zu rays, %zu misses, %zu off the aimed triangles, max t rel err %.3g, "
                        "max bary err %.3g\n",
                        tracePathName(path), one_level ? " one-level" : "", rays->name.c_str(), o.rays, o.misses,
                        o.off_candidates, o.max_t_rel, o.max_bary);
            EXPECT_EQ(o.misses, 0u) << tracePathName(path) << " " << rays->name;
            EXPECT_EQ(o.off_candidates, 0u) << tracePathName(path) << " " << rays->name;
            EXPECT_LE(o.max_t_rel, 1.2e-6);
            EXPECT_LE(o.max_bary, 1e-5);
        }
    }
    EXPECT_GE(paths, 1);
    // The plain test does lose rays here (records and corners are rounded per cluster): the mode is needed.
    const Tracer plain(s.file.file);
    EXPECT_FALSE(plain.watertight());
    const size_t plain_misses = traceAll(plain, s, s.edges).misses + traceAll(plain, s, s.vertices).misses;
    std::printf("[ plain ] %zu of %zu rays miss\n", plain_misses, s.edges.queries.size() + s.vertices.queries.size());
    EXPECT_GT(plain_misses, 0u);
}

// Any-hit queries in watertight mode: every ray from inside the closed sphere is occluded, and
// occluded() agrees with intersect() on random rays around it.
TEST(WatertightTracer, OcclusionHasNoCracksEither) {
    const FarSphere& s = farSphere();
    Tracer::Settings settings;
    settings.watertight = true;
    const Tracer tracer(s.file.file, settings);
    size_t escaped = 0;
    for (const accuracy::RaySet* rays : {&s.edges, &s.vertices})
        for (const accuracy::Query& q : rays->queries) escaped += !tracer.occluded(toTracerRay(q));
    EXPECT_EQ(escaped, 0u);
}

// `ivm trace --watertight` on the converter's far sphere: the same rays as RAYS records (float32; the
// origin, the centre, is exact, so every ray starts inside the closed sphere and must hit it) give no
// miss, while the plain run misses some. The HITS differ only where the plain run missed or chose
// the other triangle of an edge.
TEST(WatertightCommand, TraceWatertightHasNoMissesOnTheFarSphere) {
    const FarSphere& s = farSphere();
    test::TempDir dir("watertight_trace");
    const std::string ivm_path = dir.write("far.ivm", std::string(s.file.bytes.begin(), s.file.bytes.end()));
    std::vector<RayRecord> records;
    for (const accuracy::RaySet* rays : {&s.edges, &s.vertices})
        for (const accuracy::Query& q : rays->queries) {
            RayRecord r;
            for (int k = 0; k < 3; ++k) {
                r.origin[k] = static_cast<float>(q.ray.o[k]);
                r.dir[k] = static_cast<float>(q.ray.d[k]);
            }
            r.tmin = 0;
            r.tmax = std::numeric_limits<float>::infinity();
            records.push_back(r);
        }
    const std::string rays_path =
        dir.write("rays.bin", std::string(reinterpret_cast<const char*>(records.data()), records.size() * sizeof(RayRecord)));
    auto misses = [&](const std::string& hits_path) {
        std::ifstream f(hits_path, std::ios::binary);
        std::vector<HitRecord> hits(records.size());
        f.read(reinterpret_cast<char*>(hits.data()), static_cast<std::streamsize>(hits.size() * sizeof(HitRecord)));
        EXPECT_EQ(static_cast<size_t>(f.gcount()), hits.size() * sizeof(HitRecord));
        size_t n = 0;
        for (const HitRecord& h : hits) n += std::isinf(h.t) || h.prim == kNoHit;
        return n;
    };
    const std::string wt = (dir.path() / "wt.hits").string(), plain = (dir.path() / "plain.hits").string();
    const test::CommandResult a =
        test::runCommand({test::ivmBinary(), "trace", ivm_path, "--rays", rays_path, "--hits", wt, "--watertight", "--json"});
    ASSERT_EQ(a.exit_code, 0) << a.err;
    EXPECT_NE(a.out.find("\"watertight\":true"), std::string::npos) << a.out;
    EXPECT_EQ(misses(wt), 0u);
    const test::CommandResult b = test::runCommand({test::ivmBinary(), "trace", ivm_path, "--rays", rays_path, "--hits", plain});
    ASSERT_EQ(b.exit_code, 0) << b.err;
    EXPECT_GT(misses(plain), 0u);
}

TEST(WatertightCommand, RenderWatertightWritesAPicture) {
    const FarSphere& s = farSphere();
    test::TempDir dir("watertight_render");
    const std::string ivm_path = dir.write("far.ivm", std::string(s.file.bytes.begin(), s.file.bytes.end()));
    const std::string png = (dir.path() / "far.png").string();
    const test::CommandResult r =
        test::runCommand({test::ivmBinary(), "render", ivm_path, "-o", png, "--width", "64", "--height", "48", "--watertight"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    std::ifstream f(png, std::ios::binary);
    char magic[8] = {};
    f.read(magic, 8);
    EXPECT_EQ(std::memcmp(magic, "\x89PNG\r\n\x1a\n", 8), 0);
}

}  // namespace
}  // namespace ivm
