// Loader speed on a 1M-triangle file: structural parse (touches only the header and the table) and
// full validation with checksums, in GB/s. Google Benchmark prints the table; --benchmark_format=json
// (or --benchmark_out=FILE --benchmark_out_format=json) gives JSON. Medians of repetitions are
// reported with --benchmark_repetitions=N --benchmark_report_aggregates_only=true.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <random>

#include "ivm.h"
#include "mesh.h"
#include "writer.h"

namespace {

// A synthetic file with real-looking contents: 1M triangles of a jittered grid in 64-triangle clusters,
// IVM12 records filled with finite values. Validation cost depends on sizes, not on geometry.
std::vector<uint8_t> makeFile(uint32_t triangles) {
    ivm::PreparedMesh m;
    m.frame.translation[0] = 1000.0;
    const uint32_t per_cluster = 64;
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(-1.f, 1.f);
    for (uint32_t first = 0; first < triangles; first += per_cluster) {
        const uint32_t n = std::min(per_cluster, triangles - first);
        ivm_cluster c{};
        c.origin[0] = first * 0.01;
        c.first_triangle = first;
        c.triangle_count = n;
        c.first_vertex = static_cast<uint32_t>(m.positions.size() / 3);
        c.vertex_count = n + 2;
        for (int k = 0; k < 3; ++k) {
            c.bounds_min[k] = -1.f;
            c.bounds_max[k] = 1.f;
        }
        for (uint32_t v = 0; v < n + 2; ++v)
            for (int k = 0; k < 3; ++k) m.positions.push_back(u(rng));
        for (uint32_t t = 0; t < n; ++t) {
            m.indices.insert(m.indices.end(), {c.first_vertex + t, c.first_vertex + t + 1, c.first_vertex + t + 2});
            for (int k = 0; k < 12; ++k) m.records.push_back(u(rng));
            m.triangle_flags.push_back(0);
            m.source_triangles.push_back(first + t);
        }
        m.clusters.push_back(c);
    }
    for (size_t v = 0; v < m.positions.size() / 3; ++v) m.source_vertices.push_back(static_cast<uint32_t>(v));
    std::string error;
    std::vector<uint8_t> bytes = ivm::serializeIvm(m, &error);
    if (bytes.empty()) {
        std::fprintf(stderr, "bench_loader: %s\n", error.c_str());
        std::abort();
    }
    return bytes;
}

struct AlignedFile {
    std::unique_ptr<uint8_t, decltype(&std::free)> bytes{nullptr, &std::free};
    size_t size = 0;
};

const AlignedFile& file1M() {
    static AlignedFile f = [] {
        const std::vector<uint8_t> v = makeFile(1u << 20);
        AlignedFile a;
        a.size = v.size();
        a.bytes.reset(static_cast<uint8_t*>(std::aligned_alloc(64, (v.size() + 63) / 64 * 64)));
        std::memcpy(a.bytes.get(), v.data(), v.size());
        return a;
    }();
    return f;
}

void BM_ParseStructure(benchmark::State& state) {
    const AlignedFile& f = file1M();
    for (auto _ : state) {
        ivm_file file;
        const ivm_result r = ivm_parse(f.bytes.get(), f.size, &file, nullptr);
        if (r != IVM_OK) state.SkipWithError(ivm_result_name(r));
        benchmark::DoNotOptimize(file.triangle_count);
    }
    state.counters["triangles"] = 1 << 20;
}
BENCHMARK(BM_ParseStructure)->Unit(benchmark::kMicrosecond);

void validateBench(benchmark::State& state, uint32_t checks) {
    const AlignedFile& f = file1M();
    ivm_file file;
    if (ivm_parse(f.bytes.get(), f.size, &file, nullptr) != IVM_OK) state.SkipWithError("parse failed");
    for (auto _ : state) {
        const ivm_result r = ivm_validate(&file, checks, nullptr);
        if (r != IVM_OK) state.SkipWithError(ivm_result_name(r));
    }
    state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(f.size));
    state.counters["file_MiB"] = f.size / 1048576.0;
}
void BM_ValidateAll(benchmark::State& state) { validateBench(state, IVM_CHECK_ALL); }
void BM_ValidateChecksumsOnly(benchmark::State& state) { validateBench(state, IVM_CHECK_CHECKSUMS); }
BENCHMARK(BM_ValidateAll)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ValidateChecksumsOnly)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
