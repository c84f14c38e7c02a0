// Vulkan tracer speed against the CPU tracer on the same rays, on whatever device Vulkan offers:
// primary rays of the default camera and incoherent rays (from a sphere three times the mesh's size
// towards random points of its box), closest hit and any hit. Kernel time comes from GPU
// timestamps; "batch" time adds the host's ray setup, uploads and readback. Each figure is the median
// of --runs runs; the CPU peer (all cores, TBB) is measured in the same run on the same rays, and the
// agreement of every GPU hit with the CPU's is counted. Prints one JSON document, then a Markdown table.
//
//   bench_gpu [--mesh PATH] [--width W --height H] [--rays N] [--runs R] [--simple-bvh] [--flat-bvh]
// PATH: any mesh importMesh reads (converted with the default settings) or an .ivm file; default:
// the dragon of the shared meshes (IVM_BENCH_DEFAULT_MESH). --simple-bvh adds the tests' simple BVHN
// (tests/support/simple_bvh.h) to a file that has none, so that the GPU's BVHN kernel is timed.
// --flat-bvh replaces the file's BVHN by the tests' simple format 2 one (withSimpleFlatBvh), so that
// trace_flat.comp is timed.
#include <nlohmann/json.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "convert.h"
#include "render.h"
#include "support/simple_bvh.h"
#include "tracer.h"
#include "vulkan_tracer.h"
#include "writer.h"

namespace {

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0 : v[v.size() / 2];
}

double seconds(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

struct Result {
    std::string name;
    size_t rays = 0, hits = 0, identical = 0;
    double gpu_kernel_s = 0, gpu_batch_s = 0, cpu_s = 0;
};

std::vector<ivm::Ray> incoherentRays(const ivm::Tracer& tracer, size_t n) {
    double lo[3], hi[3];
    tracer.worldBounds(lo, hi);
    std::mt19937_64 rng(1);
    std::uniform_real_distribution<double> u(0, 1), s(-1, 1);
    double c[3], r = 0;
    for (int k = 0; k < 3; ++k) {
        c[k] = 0.5 * (lo[k] + hi[k]);
        r += (hi[k] - lo[k]) * (hi[k] - lo[k]);
    }
    r = 0.5 * std::sqrt(r);
    std::vector<ivm::Ray> rays(n);
    for (ivm::Ray& ray : rays) {
        double o[3], l2;
        do {
            for (double& x : o) x = s(rng);
            l2 = o[0] * o[0] + o[1] * o[1] + o[2] * o[2];
        } while (l2 > 1 || l2 < 1e-3);
        double dl = 0;
        for (int k = 0; k < 3; ++k) {
            ray.origin[k] = c[k] + 3 * r * o[k] / std::sqrt(l2);
            ray.dir[k] = lo[k] + u(rng) * (hi[k] - lo[k]) - ray.origin[k];
            dl += ray.dir[k] * ray.dir[k];
        }
        for (double& x : ray.dir) x /= std::sqrt(dl);
    }
    return rays;
}

Result measure(const std::string& name, const ivm::Tracer& cpu, const ivm::gpu::VulkanTracer& gpu,
               const std::vector<ivm::Ray>& rays, bool any_hit, int runs) {
    Result r;
    r.name = name + (any_hit ? " any-hit" : " closest");
    r.rays = rays.size();
    std::vector<ivm::Hit> gh(rays.size()), ch(rays.size());
    std::vector<uint8_t> go(rays.size()), co(rays.size());
    std::vector<double> kernel, batch, host;
    for (int i = 0; i < runs; ++i) {
        ivm::gpu::BatchTiming t;
        if (any_hit)
            gpu.occluded(rays.data(), rays.size(), go.data(), &t);
        else
            gpu.intersect(rays.data(), rays.size(), gh.data(), &t);
        kernel.push_back(t.kernel_seconds);
        batch.push_back(t.total_seconds);
        const auto start = std::chrono::steady_clock::now();
        tbb::parallel_for(tbb::blocked_range<size_t>(0, rays.size(), 256), [&](const tbb::blocked_range<size_t>& b) {
            for (size_t j = b.begin(); j != b.end(); ++j) {
                if (any_hit)
                    co[j] = cpu.occluded(rays[j]);
                else
                    ch[j] = cpu.intersect(rays[j]);
            }
        });
        host.push_back(seconds(start));
    }
    for (size_t j = 0; j < rays.size(); ++j) {
        if (any_hit) {
            r.hits += co[j];
            r.identical += (go[j] != 0) == (co[j] != 0);
        } else {
            r.hits += ch[j].valid();
            r.identical += ch[j].triangle == gh[j].triangle && (!ch[j].valid() || (ch[j].t == gh[j].t && ch[j].u == gh[j].u &&
                                                                                   ch[j].v == gh[j].v));
        }
    }
    r.gpu_kernel_s = median(kernel);
    r.gpu_batch_s = median(batch);
    r.cpu_s = median(host);
    return r;
}

}  // namespace

int main(int argc, char** argv) {
    std::string path = IVM_BENCH_DEFAULT_MESH;
    uint32_t width = 1920, height = 1080;
    size_t ray_count = size_t(1) << 21;
    int runs = 5;
    bool simple_bvh = false, flat_bvh = false;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--simple-bvh") {
            simple_bvh = true;
            continue;
        }
        if (a == "--flat-bvh") {
            flat_bvh = true;
            continue;
        }
        if (i + 1 >= argc) {
            std::fprintf(stderr, "bench_gpu: %s needs a value\n", a.c_str());
            return 2;
        }
        const std::string v = argv[++i];
        if (a == "--mesh") path = v;
        else if (a == "--width") width = std::stoul(v);
        else if (a == "--height") height = std::stoul(v);
        else if (a == "--rays") ray_count = std::stoull(v);
        else if (a == "--runs") runs = std::max(1, std::stoi(v));
        else {
            std::fprintf(stderr, "bench_gpu: unknown option %s\n", a.c_str());
            return 2;
        }
    }
    std::vector<uint8_t> bytes;
    std::string error;
    if (path.size() > 4 && path.substr(path.size() - 4) == ".ivm") {
        std::ifstream in(path, std::ios::binary);
        bytes.assign(std::istreambuf_iterator<char>(in), {});
    } else {
        ivm::SourceMesh source;
        ivm::PreparedMesh prepared;
        ivm::ConvertStats stats;
        if (!ivm::importMesh(path, &source, &error) || !ivm::prepareMesh(source, ivm::ConvertSettings{}, &prepared, &stats, &error))
            bytes.clear();
        else
            bytes = ivm::serializeIvm(prepared, &error);
    }
    ivm_file file{};
    if (bytes.empty() || ivm_parse(bytes.data(), bytes.size(), &file, nullptr) != IVM_OK ||
        ivm_validate(&file, IVM_CHECK_ALL, nullptr) != IVM_OK) {
        std::fprintf(stderr, "bench_gpu: %s: cannot load (%s)\n", path.c_str(), error.c_str());
        return 1;
    }
    bool added_bvh = false;
    if ((simple_bvh && !file.bvh) || flat_bvh) {
        bytes = flat_bvh ? ivm::test::withSimpleFlatBvh(file, 4, &error) : ivm::test::withSimpleBvh(file, 4, &error);
        if (bytes.empty() || ivm_parse(bytes.data(), bytes.size(), &file, nullptr) != IVM_OK) {
            std::fprintf(stderr, "bench_gpu: %s: %s\n", path.c_str(), error.c_str());
            return 1;
        }
        added_bvh = true;
    }
    const ivm::Tracer cpu(file);
    std::unique_ptr<ivm::gpu::VulkanTracer> gpu;
    try {
        gpu = std::make_unique<ivm::gpu::VulkanTracer>(file);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_gpu: no Vulkan tracer: %s\n", e.what());
        return 3;
    }
    const ivm::Camera camera = ivm::defaultCamera(cpu, width, height);
    std::vector<ivm::Ray> primary(size_t(width) * height);
    for (uint32_t y = 0; y < height; ++y)
        for (uint32_t x = 0; x < width; ++x) primary[size_t(y) * width + x] = ivm::primaryRay(camera, width, height, x, y);
    const std::vector<ivm::Ray> incoherent = incoherentRays(cpu, ray_count);

    std::vector<Result> results;
    for (bool any : {false, true}) {
        results.push_back(measure("primary", cpu, *gpu, primary, any, runs));
        results.push_back(measure("incoherent", cpu, *gpu, incoherent, any, runs));
    }

    nlohmann::json doc = {{"generator", "bench_gpu"},
                          {"mesh", path},
                          {"triangles", file.triangle_count},
                          {"clusters", file.cluster_count},
                          {"has_bvhn", file.bvh != nullptr},
                          {"bvhn_from", added_bvh ? "tests/support/simple_bvh" : file.bvh ? "the file" : "none"},
                          {"traversal", gpu->traversal() == ivm::gpu::Traversal::kBvhn ? "bvhn" : "clusters"},
                          {"bvhn_format", gpu->bvhFormat()},
                          {"device", gpu->device().name},
                          {"device_type", gpu->device().type},
                          {"vulkan", gpu->device().api_version},
                          {"runs", runs},
                          {"cpu_threads", tbb::this_task_arena::max_concurrency()}};
    for (const Result& r : results)
        doc["results"].push_back({{"rays", r.name},
                                  {"count", r.rays},
                                  {"hits", r.hits},
                                  {"identical_fraction", double(r.identical) / r.rays},
                                  {"gpu_kernel_s", r.gpu_kernel_s},
                                  {"gpu_batch_s", r.gpu_batch_s},
                                  {"cpu_s", r.cpu_s},
                                  {"gpu_kernel_mrays_s", r.gpu_kernel_s > 0 ? r.rays / r.gpu_kernel_s * 1e-6 : 0.0},
                                  {"gpu_batch_mrays_s", r.rays / r.gpu_batch_s * 1e-6},
                                  {"cpu_mrays_s", r.rays / r.cpu_s * 1e-6}});
    std::printf("%s\n\n", doc.dump(2).c_str());
    std::printf("%s, %u triangles, GPU traversal %s, on %s (%s) vs CPU with %d threads, median of %d\n\n", path.c_str(),
                file.triangle_count,
                gpu->traversal() != ivm::gpu::Traversal::kBvhn ? "per cluster"
                : gpu->bvhFormat() == IVM_BVH_FORMAT_WIDE8_FLAT ? (added_bvh ? "BVHN format 2 (simple, added)" : "BVHN format 2")
                : added_bvh ? "BVHN (simple, added)" : "BVHN",
                gpu->device().name.c_str(), gpu->device().type.c_str(), tbb::this_task_arena::max_concurrency(), runs);
    std::printf("| rays | count | GPU kernel Mrays/s | GPU batch Mrays/s | CPU Mrays/s | kernel / CPU | identical |\n");
    std::printf("|---|---:|---:|---:|---:|---:|---:|\n");
    for (const Result& r : results) {
        const double k = r.gpu_kernel_s > 0 ? r.rays / r.gpu_kernel_s * 1e-6 : 0, c = r.rays / r.cpu_s * 1e-6;
        std::printf("| %s | %zu | %.3g | %.3g | %.3g | %.3gx | %.5f%% |\n", r.name.c_str(), r.rays, k,
                    r.rays / r.gpu_batch_s * 1e-6, c, c > 0 ? k / c : 0, 100.0 * r.identical / r.rays);
    }
    return 0;
}
