// CPU seconds of each conversion stage on one thread, for before/after comparisons on a shared
// machine. Wall times there move with the other sessions' load; the CPU time of a single thread's
// own work moves far less (cache sharing remains). So this runs the stages of prepareMesh
// (tool/convert.cpp, same order, same calls) plus serializeIvm with TBB limited to one thread, reads
// CLOCK_THREAD_CPUTIME_ID around each, and prints the minimum over N repetitions per stage (the
// least disturbed run). It also prints the FNV-1a hash of the bytes, which must not change when a
// change is meant to keep them. Not a throughput figure: bench_convert is (all threads, wall time).
//
//   bench_convert_stages [MESH] [--repetitions N]      (MESH defaults as in bench_convert)
//
// Compare two builds by running them alternately (A B A B ...) and taking each one's minima.
//
//   bench_convert_stages [MESH] --threads 1,2 [--repetitions N]
//
// Scaling mode: every repetition runs the stages once per listed thread count (a tbb::task_arena of
// that concurrency, interleaved so each count sees the same load), and the table gives per stage the
// minimum wall seconds and process CPU seconds (all threads) for each count, and the wall speed-up of
// the last count over the first. Where a stage scales badly shows as a speed-up far below the thread
// ratio, or as CPU seconds that grow with the thread count (overhead, contention, false sharing).
#include <tbb/global_control.h>
#include <tbb/task_arena.h>
#include <sys/resource.h>
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "convert.h"
#include "memory_policy.h"
#include "stages/stages.h"
#include "writer.h"
#include "output_hash.h"
#include "cpu_clock.h"

#ifndef IVM_BENCH_DEFAULT_MESH
#define IVM_BENCH_DEFAULT_MESH "dragon_vrip.ply"
#endif

namespace {

using ivm::bench::clockSeconds;
using ivm::bench::threadCpuSeconds;

// One stage boundary: the three clocks read together.
struct Stamp {
    double thread_cpu, process_cpu, wall;
    long minor_faults;  // of the process: first touches of fresh pages (each one a trip to the kernel)
};
Stamp stamp() {
    rusage u;
    ::getrusage(RUSAGE_SELF, &u);
    return Stamp{threadCpuSeconds(), clockSeconds(CLOCK_PROCESS_CPUTIME_ID), clockSeconds(CLOCK_MONOTONIC),
                 u.ru_minflt};
}

using ivm::bench::hashBytes;

constexpr int kStages = 9;
const char* const kStageNames[kStages] = {"clean",          "cluster: order",  "reorigin: choose origins",
                                          "cluster: vertices", "reorigin: store", "exact_check",
                                          "compute_ivm",    "build_bvh",       "serialize"};

// The stages of prepareMesh in its order, plus serializeIvm; t[0..kStages] are the boundaries.
bool runStages(const ivm::SourceMesh& mesh, const ivm::ConvertSettings& settings, uint32_t cluster_triangles,
               Stamp* t, std::vector<uint8_t>* bytes, std::string* error) {
    ivm::PreparedMesh out;
    out.record_format = settings.record_format;
    ivm::ConvertStats stats;
    std::vector<uint8_t> flags;
    int k = 0;
    bool ok = true;
    t[k++] = stamp();
    ivm::cleanTriangles(mesh, &flags);
    t[k++] = stamp();
    ok = ok && ivm::orderTriangles(mesh, flags, cluster_triangles, &out, error);
    t[k++] = stamp();
    ivm::chooseOrigins(mesh, settings, &out);
    t[k++] = stamp();
    ok = ok && ivm::buildClusterVertices(mesh, &out, error);
    t[k++] = stamp();
    ivm::storeAllLocalPositions(mesh, &out);
    t[k++] = stamp();
    ok = ok && ivm::exactCheck(mesh, settings, &out, &stats, error);
    t[k++] = stamp();
    ivm::computeIvms(&out, &stats);
    t[k++] = stamp();
    if (settings.bvh) ivm::buildStoredBvh(settings, &out);
    t[k++] = stamp();
    *bytes = ivm::serializeIvm(out, error);
    t[k++] = stamp();
    return ok && !bytes->empty();
}

}  // namespace

int main(int argc, char** argv) {
    ivm::applyMemoryPolicy();  // as `ivm` runs (tool/memory_policy.h)
    const char* env = std::getenv("IVM_BENCH_MESH");
    std::string path = env && *env ? env : IVM_BENCH_DEFAULT_MESH;
    int repetitions = 5;
    std::vector<int> thread_counts;  // empty: the one-thread CPU mode
    for (int i = 1; i < argc; ++i) {
        if ((!std::strcmp(argv[i], "--repetitions") || !std::strcmp(argv[i], "-n")) && i + 1 < argc) {
            repetitions = std::max(1, std::atoi(argv[++i]));
        } else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) {
            for (const char* p = argv[++i]; *p;) {
                thread_counts.push_back(std::max(1, std::atoi(p)));
                while (*p && *p != ',') ++p;
                if (*p == ',') ++p;
            }
        } else if (argv[i][0] != '-') {
            path = argv[i];
        } else {
            std::fprintf(stderr, "usage: bench_convert_stages [MESH] [--repetitions N] [--threads N,M,...]\n");
            return 3;
        }
    }
    ivm::SourceMesh mesh;
    std::string error;
    if (!ivm::importMesh(path, &mesh, &error)) {
        std::fprintf(stderr, "bench_convert_stages: %s: %s\n", path.c_str(), error.c_str());
        return 1;
    }
    const ivm::ConvertSettings settings;
    const uint32_t cluster_triangles = settings.cluster_triangles ? settings.cluster_triangles : 64u;

    if (!thread_counts.empty()) {
        const size_t m = thread_counts.size();
        std::vector<std::vector<double>> wall(m, std::vector<double>(kStages + 1, 1e300)),
            cpu(m, std::vector<double>(kStages + 1, 1e300));
        std::vector<uint64_t> hashes(m, 0);
        for (int r = 0; r < repetitions; ++r)
            for (size_t c = 0; c < m; ++c) {
                tbb::task_arena arena(thread_counts[c]);
                Stamp t[kStages + 1];
                std::vector<uint8_t> bytes;
                bool ok = false;
                arena.execute([&] { ok = runStages(mesh, settings, cluster_triangles, t, &bytes, &error); });
                if (!ok) {
                    std::fprintf(stderr, "bench_convert_stages: %s: conversion failed: %s\n", path.c_str(),
                                 error.c_str());
                    return 1;
                }
                for (int i = 0; i < kStages; ++i) {
                    wall[c][i] = std::min(wall[c][i], t[i + 1].wall - t[i].wall);
                    cpu[c][i] = std::min(cpu[c][i], t[i + 1].process_cpu - t[i].process_cpu);
                }
                wall[c][kStages] = std::min(wall[c][kStages], t[kStages].wall - t[0].wall);
                cpu[c][kStages] = std::min(cpu[c][kStages], t[kStages].process_cpu - t[0].process_cpu);
                hashes[c] = hashBytes(bytes);
            }
        std::printf("%s: %llu triangles, min of %d repetitions per thread count (interleaved), wall s and "
                    "process CPU s\n",
                    path.c_str(), static_cast<unsigned long long>(mesh.triangleCount()), repetitions);
        std::printf("| stage |");
        for (int n : thread_counts) std::printf(" wall %d | CPU %d |", n, n);
        std::printf(" speed-up %d/%d |\n|---|", thread_counts.back(), thread_counts.front());
        for (size_t c = 0; c < m; ++c) std::printf("---:|---:|");
        std::printf("---:|\n");
        for (int i = 0; i <= kStages; ++i) {
            std::printf("| %s |", i < kStages ? kStageNames[i] : "all (min of the totals)");
            for (size_t c = 0; c < m; ++c) std::printf(" %.4f | %.4f |", wall[c][i], cpu[c][i]);
            std::printf(" %.2fx |\n", wall[0][i] / wall[m - 1][i]);
        }
        bool same = true;
        for (size_t c = 0; c < m; ++c) same = same && hashes[c] == hashes[0];
        std::printf("hash %016llx (META omitted)%s\n", static_cast<unsigned long long>(hashes[0]),
                    same ? ", the same for every thread count" : ", DIFFERS between thread counts");
        return same ? 0 : 2;
    }

    tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
    std::vector<double> best(kStages, 1e300);
    std::vector<long> faults(kStages, 0);  // of the last repetition (the same allocations each time)
    uint64_t hash = 0;
    for (int r = 0; r < repetitions; ++r) {
        Stamp t[kStages + 1];
        std::vector<uint8_t> bytes;
        if (!runStages(mesh, settings, cluster_triangles, t, &bytes, &error)) {
            std::fprintf(stderr, "bench_convert_stages: %s: conversion failed: %s\n", path.c_str(), error.c_str());
            return 1;
        }
        for (int i = 0; i < kStages; ++i) {
            best[i] = std::min(best[i], t[i + 1].thread_cpu - t[i].thread_cpu);
            faults[i] = t[i + 1].minor_faults - t[i].minor_faults;
        }
        hash = hashBytes(bytes);  // the same every repetition: the stages are deterministic
    }
    std::printf("%s: %llu triangles, one TBB thread, min of %d repetitions, CPU s of the thread\n", path.c_str(),
                static_cast<unsigned long long>(mesh.triangleCount()), repetitions);
    std::printf("| stage | CPU s | page faults |\n|---|---:|---:|\n");
    double sum = 0;
    long fault_sum = 0;
    for (int i = 0; i < kStages; ++i) {
        std::printf("| %s | %.4f | %ld |\n", kStageNames[i], best[i], faults[i]);
        sum += best[i];
        fault_sum += faults[i];
    }
    std::printf("| sum of minima | %.4f | %ld |\n", sum, fault_sum);
    std::printf("hash %016llx (META omitted: prepareMesh's metadata is not built here)\n",
                static_cast<unsigned long long>(hash));
    return 0;
}
