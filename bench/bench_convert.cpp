// Conversion speed on a real scan: importMesh + prepareMesh + serializeIvm, repeated, timed by phase,
// against two references in the same run: the 2M triangles/s target for everything after reading,
// and OpenMesh's own reader (OpenMesh::IO::read_mesh into a TriMesh_ArrayKernelT<>) for the read.
//
//   bench_convert [MESH] [--repetitions N] [--json FILE] [--no-write]
//
// MESH defaults to $IVM_BENCH_MESH, else the Stanford dragon in ../shared/meshes (compile time).
// Prints the machine, a Markdown table of per-phase medians, then one JSON document (to FILE with
// --json, otherwise to stdout after the table). Serialization is timed in memory (it includes the
// writer's own parse + full validation, which is also timed on its own); writing the file is timed
// separately (writeFileAtomic to /tmp, with fsync) and is not part of the after-reading sum.
//
// Exit status: 0 ok, 1 a conversion failed, 2 the output bytes differ between repetitions or between
// TBB limited to one thread and the default, 3 bad arguments or the peer could not read the mesh.
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <sys/resource.h>
#include <unistd.h>
#include <vector>

#include "convert.h"
#include "ivm.h"
#include "memory_policy.h"
#include "writer.h"

#ifndef IVM_BENCH_DEFAULT_MESH
#define IVM_BENCH_DEFAULT_MESH "dragon_vrip.ply"
#endif
#include "bench_commit.h"  // generated at build time: IVM_BENCH_BUILD_COMMIT, IVM_BENCH_BUILD_DIRTY
#include "output_hash.h"
#ifndef IVM_SOURCE_DIR
#define IVM_SOURCE_DIR "."
#endif

namespace {

constexpr double kTargetTrianglesPerSecond = 2e6;

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double median(std::vector<double> v) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    const size_t m = v.size() / 2;
    return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

using ivm::bench::hashBytes;

std::string hex(uint64_t v) {
    char s[17];
    std::snprintf(s, sizeof s, "%016llx", static_cast<unsigned long long>(v));
    return s;
}

std::string readFirstLine(const char* path) {
    std::ifstream f(path);
    std::string line;
    std::getline(f, line);
    return line;
}

std::string cpuModel() {
    std::ifstream f("/proc/cpuinfo");
    std::string line;
    while (std::getline(f, line))
        if (line.rfind("model name", 0) == 0) {
            const size_t colon = line.find(':');
            if (colon != std::string::npos) return line.substr(line.find_first_not_of(' ', colon + 1));
        }
    return "unknown";
}

std::string loadAverage() {
    std::istringstream s(readFirstLine("/proc/loadavg"));
    std::string a, b, c;
    s >> a >> b >> c;
    return a + " " + b + " " + c;
}

std::string runCommand(const std::string& cmd) {
    std::string out;
    if (FILE* p = ::popen(cmd.c_str(), "r")) {
        char buf[256];
        while (std::fgets(buf, sizeof buf, p)) out += buf;
        ::pclose(p);
    }
    while (!out.empty() && (out.back() == '\n' || out.back() == '\r')) out.pop_back();
    return out;
}

// The commit the binary was built from and the tracked files that differed from it then (the binary
// contains that uncommitted code), plus HEAD now, to tell when the binary is older than the tree.
struct GitInfo {
    std::string built = IVM_BENCH_BUILD_COMMIT, built_dirty = IVM_BENCH_BUILD_DIRTY, head;
};
GitInfo gitInfo() {
    GitInfo g;
    g.head = runCommand(std::string("git -C '") + IVM_SOURCE_DIR + "' rev-parse --short HEAD 2>/dev/null");
    return g;
}

struct Phase {
    const char* name;
    bool after_read;  // counts towards the after-reading sum
    std::vector<double> seconds;
};

struct Run {
    bool ok = false;
    std::string error;
    uint64_t hash = 0;
    size_t bytes = 0;
    uint64_t triangles = 0;
    double read = 0, clean = 0, cluster = 0, reorigin = 0, exact = 0, ivm = 0, prepare_other = 0, serialize = 0,
           validate = 0, write = 0;
    double afterRead() const { return clean + cluster + reorigin + exact + ivm + prepare_other + serialize; }
    double after_read_cpu = 0;  // CPU seconds of all threads over prepareMesh + serializeIvm
};

// User + system CPU time of the whole process (all threads). On a machine shared with other work,
// wall time depends on how much of the cores this process gets; CPU time much less so, which makes
// it the steadier number for comparing two builds.
double processCpuSeconds() {
    rusage u;
    ::getrusage(RUSAGE_SELF, &u);
    return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

Run convertOnce(const std::string& path, bool time_write, const std::string& write_path) {
    Run r;
    ivm::SourceMesh mesh;
    auto t = Clock::now();
    if (!ivm::importMesh(path, &mesh, &r.error)) return r;
    r.read = since(t);
    r.triangles = mesh.triangleCount();

    ivm::ConvertSettings settings;
    settings.source_name = path.substr(path.find_last_of('/') + 1);
    ivm::PreparedMesh prepared;
    ivm::ConvertStats stats;
    t = Clock::now();
    const double cpu_start = processCpuSeconds();
    if (!ivm::prepareMesh(mesh, settings, &prepared, &stats, &r.error)) return r;
    const double prepare = since(t);
    r.clean = stats.clean_s;
    r.cluster = stats.cluster_s;
    r.reorigin = stats.reorigin_s;
    r.exact = stats.exact_check_s;
    r.ivm = stats.ivm_s;
    r.prepare_other = std::max(0.0, prepare - (r.clean + r.cluster + r.reorigin + r.exact + r.ivm));

    t = Clock::now();
    const std::vector<uint8_t> bytes = ivm::serializeIvm(prepared, &r.error);
    r.serialize = since(t);
    r.after_read_cpu = processCpuSeconds() - cpu_start;
    if (bytes.empty()) return r;

    // The writer's own check, timed alone (it is inside `serialize` too).
    t = Clock::now();
    ivm_file file;
    ivm_result res = ivm_parse(bytes.data(), bytes.size(), &file, nullptr);
    if (res == IVM_OK) res = ivm_validate(&file, IVM_CHECK_ALL, nullptr);
    r.validate = since(t);
    if (res != IVM_OK) {
        r.error = std::string("re-validation failed: ") + ivm_result_name(res);
        return r;
    }

    if (time_write) {
        t = Clock::now();
        const ivm::WriteStatus ws = ivm::writeFileAtomic(write_path, bytes, true, &r.error);
        r.write = since(t);
        ::unlink(write_path.c_str());
        if (ws != ivm::WriteStatus::kOk) return r;
    }
    r.hash = hashBytes(bytes);
    r.bytes = bytes.size();
    r.ok = true;
    return r;
}

bool openMeshRead(const std::string& path, double* seconds, size_t* faces) {
    OpenMesh::TriMesh_ArrayKernelT<> m;
    OpenMesh::IO::Options opt;
    const auto t = Clock::now();
    const bool ok = OpenMesh::IO::read_mesh(m, path, opt);
    *seconds = since(t);
    *faces = m.n_faces();
    return ok;
}

void usage() {
    std::fprintf(stderr, "usage: bench_convert [MESH] [--repetitions N] [--json FILE] [--no-write]\n");
}

#if defined(__clang__)
constexpr const char* kCompiler = "clang " __clang_version__;
#elif defined(__GNUC__)
constexpr const char* kCompiler = "GCC " __VERSION__;
#else
constexpr const char* kCompiler = __VERSION__;
#endif

std::string fmt(const char* f, double v) {
    char s[64];
    std::snprintf(s, sizeof s, f, v);
    return s;
}

}  // namespace

int main(int argc, char** argv) {
    ivm::applyMemoryPolicy();  // as `ivm` runs (tool/memory_policy.h)
    std::string mesh_path;
    if (const char* env = std::getenv("IVM_BENCH_MESH"); env && *env) mesh_path = env;
    int repetitions = 5;
    std::string json_path;
    bool time_write = true;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if ((a == "--repetitions" || a == "-n") && i + 1 < argc) {
            repetitions = std::atoi(argv[++i]);
        } else if (a.rfind("--repetitions=", 0) == 0) {
            repetitions = std::atoi(a.c_str() + 14);
        } else if (a == "--json" && i + 1 < argc) {
            json_path = argv[++i];
        } else if (a.rfind("--json=", 0) == 0) {
            json_path = a.substr(7);
        } else if (a == "--no-write") {
            time_write = false;
        } else if (a == "-h" || a == "--help") {
            usage();
            return 0;
        } else if (!a.empty() && a[0] != '-') {
            mesh_path = a;
        } else {
            usage();
            return 3;
        }
    }
    if (mesh_path.empty()) mesh_path = IVM_BENCH_DEFAULT_MESH;
    if (repetitions < 1) {
        std::fprintf(stderr, "bench_convert: --repetitions must be at least 1\n");
        return 3;
    }

    const GitInfo git = gitInfo();
    const std::string cpu = cpuModel();
    const unsigned cores = std::thread::hardware_concurrency();
    const int tbb_threads = tbb::info::default_concurrency();
    const std::string load_before = loadAverage();
    const std::string write_path = "/tmp/bench_convert-" + std::to_string(::getpid()) + ".ivm";

    std::printf("# bench_convert\n\n");
    std::printf("- mesh: %s\n", mesh_path.c_str());
    std::printf("- cpu: %s, %u logical cores (TBB default concurrency %d)\n", cpu.c_str(), cores, tbb_threads);
    std::printf("- load average before: %s\n", load_before.c_str());
    std::printf("- compiler: %s, build: %s\n", kCompiler,
#ifdef NDEBUG
                "NDEBUG"
#else
                "assertions on"
#endif
    );
    std::printf("- commit: built from %s%s%s%s\n", git.built.c_str(),
                git.built_dirty.empty() ? "" : " plus uncommitted changes in: ", git.built_dirty.c_str(),
                git.head == git.built ? "" : (" (HEAD is now " + git.head + ": rebuild to measure it)").c_str());
    std::printf("- repetitions: %d (medians; ours and the OpenMesh read interleaved)\n\n", repetitions);
    std::fflush(stdout);

    // Warm the page cache so that the first repetition does not pay for the disk.
    {
        std::ifstream f(mesh_path, std::ios::binary);
        if (!f) {
            std::fprintf(stderr, "bench_convert: cannot open %s\n", mesh_path.c_str());
            return 3;
        }
        std::vector<char> buf(1 << 20);
        while (f.read(buf.data(), buf.size()) || f.gcount() > 0) {
        }
    }

    std::vector<Run> runs;
    std::vector<double> om_seconds;
    size_t om_faces = 0;
    int status = 0;
    for (int i = 0; i < repetitions; ++i) {
        Run r = convertOnce(mesh_path, time_write, write_path);
        if (!r.ok) {
            std::fprintf(stderr, "bench_convert: conversion %d failed: %s\n", i + 1, r.error.c_str());
            return 1;
        }
        runs.push_back(r);
        double s;
        if (!openMeshRead(mesh_path, &s, &om_faces)) {
            std::fprintf(stderr, "bench_convert: OpenMesh::IO::read_mesh failed on %s\n", mesh_path.c_str());
            return 3;
        }
        om_seconds.push_back(s);
    }
    // Determinism: every repetition gave the same bytes, and so does TBB limited to one thread.
    Run single;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        single = convertOnce(mesh_path, false, write_path);
    }
    if (!single.ok) {
        std::fprintf(stderr, "bench_convert: single-thread conversion failed: %s\n", single.error.c_str());
        return 1;
    }
    bool deterministic = single.hash == runs[0].hash && single.bytes == runs[0].bytes;
    for (const Run& r : runs) deterministic = deterministic && r.hash == runs[0].hash && r.bytes == runs[0].bytes;
    if (!deterministic) {
        std::fprintf(stderr, "bench_convert: output bytes differ between runs:");
        for (const Run& r : runs) std::fprintf(stderr, " %s", hex(r.hash).c_str());
        std::fprintf(stderr, " (1 thread: %s)\n", hex(single.hash).c_str());
        status = 2;
    }
    const std::string load_after = loadAverage();

    const double tris = static_cast<double>(runs[0].triangles);
    const auto col = [&](double Run::*field) {
        std::vector<double> v;
        for (const Run& r : runs) v.push_back(r.*field);
        return v;
    };
    std::vector<Phase> phases = {
        {"read", false, col(&Run::read)},
        {"clean", true, col(&Run::clean)},
        {"cluster", true, col(&Run::cluster)},
        {"reorigin", true, col(&Run::reorigin)},
        {"exact_check", true, col(&Run::exact)},
        {"ivm", true, col(&Run::ivm)},
        {"prepare_other", true, col(&Run::prepare_other)},
        {"serialize", true, col(&Run::serialize)},
    };
    std::vector<double> after;
    for (const Run& r : runs) after.push_back(r.afterRead());
    const double after_med = median(after);
    const double after_tps = after_med > 0 ? tris / after_med : 0;
    const double read_med = median(col(&Run::read));
    const double om_med = median(om_seconds);
    const double validate_med = median(col(&Run::validate));
    const double write_med = median(col(&Run::write));
    const double single_after = single.afterRead();

    std::printf("Triangles: %.0f, output %zu bytes, hash %s (%s)\n\n", tris, runs[0].bytes, hex(runs[0].hash).c_str(),
                deterministic ? "identical in all repetitions and with 1 TBB thread" : "NOT DETERMINISTIC");
    std::printf("| phase | median s | min s | max s | share of after-read | triangles/s |\n");
    std::printf("|---|---:|---:|---:|---:|---:|\n");
    for (const Phase& p : phases) {
        const double m = median(p.seconds);
        const auto [lo, hi] = std::minmax_element(p.seconds.begin(), p.seconds.end());
        std::printf("| %s | %.4f | %.4f | %.4f | %s | %s |\n", p.name, m, *lo, *hi,
                    p.after_read ? (fmt("%.1f", 100.0 * m / after_med) + " %").c_str() : "-",
                    m > 0 ? fmt("%.3g", tris / m).c_str() : "-");
    }
    const double cpu_med = median(col(&Run::after_read_cpu));
    const auto [alo, ahi] = std::minmax_element(after.begin(), after.end());
    std::printf("| **after read (clean..serialize)** | **%.4f** | %.4f | %.4f | 100 %% | **%.3g** |\n", after_med, *alo,
                *ahi, after_tps);
    std::printf("| (of serialize: parse + validate) | %.4f | | | %.1f %% | |\n", validate_med, 100.0 * validate_med / after_med);
    if (time_write) std::printf("| (write to /tmp, fsync; not in sum) | %.4f | | | | |\n", write_med);
    std::printf("| (after read: CPU s, all threads) | %.4f | | | | |\n", cpu_med);
    std::printf("| after read, TBB 1 thread (1 run) | %.4f | | | | %.3g |\n", single_after, tris / single_after);
    std::printf("| peer: OpenMesh read_mesh | %.4f | %.4f | %.4f | | %.3g |\n\n", om_med,
                *std::min_element(om_seconds.begin(), om_seconds.end()),
                *std::max_element(om_seconds.begin(), om_seconds.end()), tris / om_med);
    std::printf("After reading: %.3g triangles/s = %.2fx the 2M triangles/s target%s\n", after_tps,
                after_tps / kTargetTrianglesPerSecond, after_tps >= kTargetTrianglesPerSecond ? " (met)" : " (not met)");
    std::printf("Read: ours %.4f s vs OpenMesh %.4f s = %.2fx OpenMesh's time (OpenMesh: %zu faces)\n", read_med, om_med,
                om_med > 0 ? read_med / om_med : 0.0, om_faces);
    std::printf("Parallel speed-up after reading: %.2fx (%d TBB threads vs 1)\n", single_after / after_med, tbb_threads);
    std::printf("Load average after: %s\n\n", load_after.c_str());
    std::fflush(stdout);

    nlohmann::json j;
    j["benchmark"] = "bench_convert";
    j["mesh"] = mesh_path;
    j["triangles"] = runs[0].triangles;
    j["repetitions"] = repetitions;
    j["environment"] = {{"cpu", cpu},
                        {"logical_cores", cores},
                        {"tbb_default_concurrency", tbb_threads},
                        {"load_average_before", load_before},
                        {"load_average_after", load_after},
                        {"compiler", kCompiler},
                        {"commit", git.built},
                        {"uncommitted_changes", git.built_dirty},
                        {"head_at_run_time", git.head}};
    nlohmann::json jp = nlohmann::json::object();
    for (const Phase& p : phases)
        jp[p.name] = {{"median_s", median(p.seconds)}, {"seconds", p.seconds},
                      {"triangles_per_s", median(p.seconds) > 0 ? tris / median(p.seconds) : 0.0}};
    jp["validate_within_serialize"] = {{"median_s", validate_med}, {"seconds", col(&Run::validate)}};
    if (time_write) jp["write_tmp_fsync"] = {{"median_s", write_med}, {"seconds", col(&Run::write)}};
    j["phases"] = jp;
    j["after_read"] = {{"median_s", after_med},
                       {"seconds", after},
                       {"triangles_per_s", after_tps},
                       {"target_triangles_per_s", kTargetTrianglesPerSecond},
                       {"ratio_to_target", after_tps / kTargetTrianglesPerSecond},
                       {"single_thread_s", single_after},
                       {"cpu_s_median", cpu_med},
                       {"cpu_s", col(&Run::after_read_cpu)}};
    j["peer_openmesh_read"] = {{"median_s", om_med}, {"seconds", om_seconds}, {"faces", om_faces},
                               {"ours_over_openmesh", om_med > 0 ? read_med / om_med : 0.0}};
    j["output"] = {{"bytes", runs[0].bytes}, {"fnv1a64", hex(runs[0].hash)}, {"deterministic", deterministic}};
    const std::string doc = j.dump(2);
    if (!json_path.empty()) {
        std::ofstream f(json_path);
        f << doc << "\n";
        if (!f) {
            std::fprintf(stderr, "bench_convert: cannot write %s\n", json_path.c_str());
            return status ? status : 3;
        }
        std::printf("JSON written to %s\n", json_path.c_str());
    } else {
        std::printf("%s\n", doc.c_str());
    }
    return status;
}
