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
#include <tbb/global_control.h>
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "convert.h"
#include "stages/stages.h"
#include "writer.h"
#include "output_hash.h"

#ifndef IVM_BENCH_DEFAULT_MESH
#define IVM_BENCH_DEFAULT_MESH "dragon_vrip.ply"
#endif

namespace {

double threadCpuSeconds() {
    timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

using ivm::bench::hashBytes;

}  // namespace

int main(int argc, char** argv) {
    const char* env = std::getenv("IVM_BENCH_MESH");
    std::string path = env && *env ? env : IVM_BENCH_DEFAULT_MESH;
    int repetitions = 5;
    for (int i = 1; i < argc; ++i) {
        if ((!std::strcmp(argv[i], "--repetitions") || !std::strcmp(argv[i], "-n")) && i + 1 < argc) {
            repetitions = std::max(1, std::atoi(argv[++i]));
        } else if (argv[i][0] != '-') {
            path = argv[i];
        } else {
            std::fprintf(stderr, "usage: bench_convert_stages [MESH] [--repetitions N]\n");
            return 3;
        }
    }
    tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
    ivm::SourceMesh mesh;
    std::string error;
    if (!ivm::importMesh(path, &mesh, &error)) {
        std::fprintf(stderr, "bench_convert_stages: %s: %s\n", path.c_str(), error.c_str());
        return 1;
    }
    const ivm::ConvertSettings settings;
    const uint32_t cluster_triangles = settings.cluster_triangles ? settings.cluster_triangles : 64u;
    const char* names[] = {"clean",         "cluster: order",    "reorigin: choose origins",
                           "cluster: vertices", "reorigin: store", "exact_check",
                           "compute_ivm",   "build_bvh",         "serialize"};
    constexpr int kStages = 9;
    std::vector<double> best(kStages, 1e300);
    uint64_t hash = 0;
    for (int r = 0; r < repetitions; ++r) {
        ivm::PreparedMesh out;
        out.record_format = settings.record_format;
        ivm::ConvertStats stats;
        std::vector<uint8_t> flags, bytes;
        double t[kStages + 1];
        int k = 0;
        bool ok = true;
        t[k++] = threadCpuSeconds();
        ivm::cleanTriangles(mesh, &flags);
        t[k++] = threadCpuSeconds();
        ok = ok && ivm::orderTriangles(mesh, flags, cluster_triangles, &out, &error);
        t[k++] = threadCpuSeconds();
        ivm::chooseOrigins(mesh, settings, &out);
        t[k++] = threadCpuSeconds();
        ok = ok && ivm::buildClusterVertices(mesh, &out, &error);
        t[k++] = threadCpuSeconds();
        ivm::storeAllLocalPositions(mesh, &out);
        t[k++] = threadCpuSeconds();
        ok = ok && ivm::exactCheck(mesh, settings, &out, &stats, &error);
        t[k++] = threadCpuSeconds();
        ivm::computeIvms(&out, &stats);
        t[k++] = threadCpuSeconds();
        if (settings.bvh) ivm::buildStoredBvh(settings, &out);
        t[k++] = threadCpuSeconds();
        bytes = ivm::serializeIvm(out, &error);
        t[k++] = threadCpuSeconds();
        if (!ok || bytes.empty()) {
            std::fprintf(stderr, "bench_convert_stages: %s: conversion failed: %s\n", path.c_str(), error.c_str());
            return 1;
        }
        for (int i = 0; i < kStages; ++i) best[i] = std::min(best[i], t[i + 1] - t[i]);
        hash = hashBytes(bytes);  // the same every repetition: the stages are deterministic
    }
    std::printf("%s: %llu triangles, one TBB thread, min of %d repetitions, CPU s of the thread\n", path.c_str(),
                static_cast<unsigned long long>(mesh.triangleCount()), repetitions);
    std::printf("| stage | CPU s |\n|---|---:|\n");
    double sum = 0;
    for (int i = 0; i < kStages; ++i) {
        std::printf("| %s | %.4f |\n", names[i], best[i]);
        sum += best[i];
    }
    std::printf("| sum of minima | %.4f |\n", sum);
    std::printf("hash %016llx (META omitted: prepareMesh's metadata is not built here)\n",
                static_cast<unsigned long long>(hash));
    return 0;
}
