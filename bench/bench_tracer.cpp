// Reference tracer speed: BVH build at load (for files without BVHN), primary rays of the default
// camera (one thread), and incoherent closest-hit and any-hit rays, in rays/s (items_per_second), for
// each instruction-set path this CPU has (/0 scalar, /1 AVX2, /2 AVX-512), on the converter's stored
// BVH. The mesh is samples/knot.obj converted with the default settings, or IVM_BENCH_MESH=PATH (any
// format importMesh reads). Also prints the bytes per triangle a query touches (records + BVH +
// cluster origins). *Watertight: the same queries with Tracer::Settings::watertight.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <random>

#include "convert.h"
#include "render.h"
#include "tracer.h"
#include "writer.h"

namespace {

struct Loaded {
    std::vector<uint8_t> bytes;
    ivm_file file{};
};

const Loaded& mesh() {
    static const Loaded loaded = [] {
        const char* env = std::getenv("IVM_BENCH_MESH");
        const std::string path = env ? env : std::string(IVM_SOURCE_DIR) + "/samples/knot.obj";
        ivm::SourceMesh source;
        ivm::PreparedMesh prepared;
        ivm::ConvertStats stats;
        std::string error;
        Loaded l;
        if (!ivm::importMesh(path, &source, &error) ||
            !ivm::prepareMesh(source, ivm::ConvertSettings{}, &prepared, &stats, &error) ||
            (l.bytes = ivm::serializeIvm(prepared, &error)).empty() ||
            ivm_parse(l.bytes.data(), l.bytes.size(), &l.file, nullptr) != IVM_OK) {
            std::fprintf(stderr, "bench_tracer: %s: %s\n", path.c_str(), error.c_str());
            std::exit(1);
        }
        std::fprintf(stderr, "bench_tracer: %s, %u triangles, %u clusters\n", path.c_str(), l.file.triangle_count,
                     l.file.cluster_count);
        return l;
    }();
    return loaded;
}

const ivm::TracePath kPaths[] = {ivm::TracePath::kScalar, ivm::TracePath::kAvx2, ivm::TracePath::kAvx512};

const ivm::Tracer& tracer(int path = 2) {
    static const ivm::Tracer* tracers[3] = {nullptr, nullptr, nullptr};
    static const bool made = [] {
        for (int i = 0; i < 3; ++i) {
            ivm::Tracer::Settings s;
            s.path = ivm::tracePathSupported(kPaths[i]) ? kPaths[i] : ivm::TracePath::kScalar;
            tracers[i] = new ivm::Tracer(mesh().file, s);
        }
        const ivm::Tracer& t = *tracers[0];
        std::fprintf(stderr, "bench_tracer: stored BVH %s, %zu top + %zu bottom nodes, %.1f bytes/triangle traced\n",
                     t.usesFileBvh() ? "yes" : "no", t.topNodeCount(), t.bottomNodeCount(),
                     double(t.tracedBytes()) / mesh().file.triangle_count);
        return true;
    }();
    (void)made;
    return *tracers[path];
}

// The same in watertight mode (Tracer::Settings::watertight), for its cost against the plain one.
const ivm::Tracer& watertightTracer(int path) {
    static const ivm::Tracer* tracers[3] = {nullptr, nullptr, nullptr};
    static const bool made = [] {
        for (int i = 0; i < 3; ++i) {
            ivm::Tracer::Settings s;
            s.path = ivm::tracePathSupported(kPaths[i]) ? kPaths[i] : ivm::TracePath::kScalar;
            s.watertight = true;
            tracers[i] = new ivm::Tracer(mesh().file, s);
        }
        return true;
    }();
    (void)made;
    return *tracers[path];
}

bool skipUnsupported(benchmark::State& state) {
    if (ivm::tracePathSupported(kPaths[state.range(0)])) return false;
    state.SkipWithError("path not supported by this CPU");
    return true;
}

void BM_Build(benchmark::State& state) {
    ivm::Tracer::Settings s;
    s.threads = 1;
    s.use_file_bvh = false;
    for (auto _ : state) {
        ivm::Tracer t(mesh().file, s);
        benchmark::DoNotOptimize(t.bottomNodeCount());
    }
    state.SetItemsProcessed(state.iterations() * mesh().file.triangle_count);
}

void BM_PrimaryRays(benchmark::State& state) {
    if (skipUnsupported(state)) return;
    const ivm::Tracer& tr = tracer(static_cast<int>(state.range(0)));
    ivm::RenderSettings s;
    s.width = 400;
    s.height = 300;
    s.threads = 1;
    const ivm::Camera cam = ivm::defaultCamera(tr, s.width, s.height);
    for (auto _ : state) benchmark::DoNotOptimize(ivm::render(tr, cam, s).rgb.data());
    state.SetItemsProcessed(state.iterations() * s.width * s.height);
}

// Rays from a sphere three times the mesh's size towards random points of its box.
std::vector<ivm::Ray> incoherentRays(size_t n) {
    double lo[3], hi[3];
    tracer().worldBounds(lo, hi);
    std::mt19937_64 rng(1);
    std::uniform_real_distribution<double> u(0, 1), s(-1, 1);
    std::vector<ivm::Ray> rays(n);
    for (ivm::Ray& r : rays) {
        double d[3], l = 0;
        for (double& x : d) {
            x = s(rng);
            l += x * x;
        }
        l = std::sqrt(l);
        double len = 0;
        for (int k = 0; k < 3; ++k) {
            const double c = 0.5 * (lo[k] + hi[k]), e = hi[k] - lo[k];
            r.origin[k] = c + 1.5 * (hi[0] - lo[0] + hi[1] - lo[1] + hi[2] - lo[2]) * d[k] / l;
            r.dir[k] = lo[k] + u(rng) * e - r.origin[k];
            len += r.dir[k] * r.dir[k];
        }
        for (double& x : r.dir) x /= std::sqrt(len);
    }
    return rays;
}

void BM_IncoherentClosest(benchmark::State& state) {
    if (skipUnsupported(state)) return;
    const ivm::Tracer& tr = tracer(static_cast<int>(state.range(0)));
    const std::vector<ivm::Ray> rays = incoherentRays(1 << 16);
    for (auto _ : state)
        for (const ivm::Ray& r : rays) benchmark::DoNotOptimize(tr.intersect(r).t);
    state.SetItemsProcessed(state.iterations() * rays.size());
}

void BM_IncoherentOccluded(benchmark::State& state) {
    if (skipUnsupported(state)) return;
    const ivm::Tracer& tr = tracer(static_cast<int>(state.range(0)));
    const std::vector<ivm::Ray> rays = incoherentRays(1 << 16);
    for (auto _ : state)
        for (const ivm::Ray& r : rays) benchmark::DoNotOptimize(tr.occluded(r));
    state.SetItemsProcessed(state.iterations() * rays.size());
}

void BM_PrimaryRaysWatertight(benchmark::State& state) {
    if (skipUnsupported(state)) return;
    const ivm::Tracer& tr = watertightTracer(static_cast<int>(state.range(0)));
    ivm::RenderSettings s;
    s.width = 400;
    s.height = 300;
    s.threads = 1;
    const ivm::Camera cam = ivm::defaultCamera(tracer(), s.width, s.height);
    for (auto _ : state) benchmark::DoNotOptimize(ivm::render(tr, cam, s).rgb.data());
    state.SetItemsProcessed(state.iterations() * s.width * s.height);
}

void BM_IncoherentClosestWatertight(benchmark::State& state) {
    if (skipUnsupported(state)) return;
    const ivm::Tracer& tr = watertightTracer(static_cast<int>(state.range(0)));
    const std::vector<ivm::Ray> rays = incoherentRays(1 << 16);
    for (auto _ : state)
        for (const ivm::Ray& r : rays) benchmark::DoNotOptimize(tr.intersect(r).t);
    state.SetItemsProcessed(state.iterations() * rays.size());
}

BENCHMARK(BM_Build)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PrimaryRays)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_IncoherentClosest)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_IncoherentOccluded)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PrimaryRaysWatertight)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_IncoherentClosestWatertight)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
