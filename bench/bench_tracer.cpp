// Reference tracer speed: BVH build, primary rays of the default camera (one thread), and incoherent
// closest-hit and any-hit rays, in rays/s (items_per_second). The mesh is samples/knot.obj converted
// with the default settings, or IVM_BENCH_MESH=PATH (any format importMesh reads).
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

const ivm::Tracer& tracer() {
    static const ivm::Tracer t(mesh().file);
    return t;
}

void BM_Build(benchmark::State& state) {
    ivm::Tracer::Settings s;
    s.threads = 1;
    for (auto _ : state) {
        ivm::Tracer t(mesh().file, s);
        benchmark::DoNotOptimize(t.bottomNodeCount());
    }
    state.SetItemsProcessed(state.iterations() * mesh().file.triangle_count);
}

void BM_PrimaryRays(benchmark::State& state) {
    ivm::RenderSettings s;
    s.width = 400;
    s.height = 300;
    s.threads = 1;
    const ivm::Camera cam = ivm::defaultCamera(tracer(), s.width, s.height);
    for (auto _ : state) benchmark::DoNotOptimize(ivm::render(tracer(), cam, s).rgb.data());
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
    const std::vector<ivm::Ray> rays = incoherentRays(1 << 16);
    for (auto _ : state)
        for (const ivm::Ray& r : rays) benchmark::DoNotOptimize(tracer().intersect(r).t);
    state.SetItemsProcessed(state.iterations() * rays.size());
}

void BM_IncoherentOccluded(benchmark::State& state) {
    const std::vector<ivm::Ray> rays = incoherentRays(1 << 16);
    for (auto _ : state)
        for (const ivm::Ray& r : rays) benchmark::DoNotOptimize(tracer().occluded(r));
    state.SetItemsProcessed(state.iterations() * rays.size());
}

BENCHMARK(BM_Build)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PrimaryRays)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_IncoherentClosest)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_IncoherentOccluded)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
