// ivm trace: ray queries in bulk for other programs. Raw RAYS records in, raw HITS records out
// (layouts in tracer/batch.h), never a partial HITS file.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "backend.h"
#include "batch.h"
#include "commands.h"
#include "diagnostics.h"
#include "exit_codes.h"
#include "mapped_file.h"
#include "open_ivm.h"
#include "writer.h"

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "ivm trace reads and writes little-endian records as they are in memory"
#endif

namespace ivm {
namespace {

struct TraceOptions {
    std::string input, rays, hits;
    uint32_t threads = 0;
    std::string backend = "cpu";
    bool occlusion = false, json = false, force = false, watertight = false, refine_t = false;
};

double secondsSince(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

int run(const TraceOptions& o) {
    std::error_code ec;
    // Outputs that would be refused are refused before any work.
    if (!o.force && std::filesystem::exists(o.hits, ec)) {
        reportError(o.hits, "exists", "", "use --force to overwrite it");
        return kExitCannotWrite;
    }

    if (o.refine_t && o.backend != "cpu") {
        reportError("", "--refine-t applies to the cpu backend only", "the " + o.backend + " kernels do not refine t",
                    "use --backend cpu");
        return kExitUsage;
    }

    MappedFile rays_map;
    std::string error;
    if (!rays_map.open(o.rays, &error)) {
        reportError(o.rays, error);
        return kExitFailed;
    }
    if (rays_map.size() % sizeof(RayRecord) != 0) {
        reportError(o.rays, "not a whole number of 32-byte ray records",
                    std::to_string(rays_map.size()) + " bytes, " + std::to_string(rays_map.size() % sizeof(RayRecord)) +
                        " left over",
                    "each ray is 8 float32 little-endian values: ox oy oz dx dy dz tmin tmax");
        return kExitFailed;
    }
    const size_t count = rays_map.size() / sizeof(RayRecord);
    // The map is page-aligned, so its bytes can be read as float records directly.
    const auto* rays = reinterpret_cast<const RayRecord*>(rays_map.data());

    const auto load_start = std::chrono::steady_clock::now();
    OpenedIvm opened;
    if (!openIvmOrReport(o.input, IVM_CHECK_ALL, &opened)) return kExitFailed;
    BackendOptions backend_options;
    backend_options.threads = o.threads;
    backend_options.watertight = o.watertight;
    backend_options.refine_t = o.refine_t;
    std::unique_ptr<RayQueryBackend> backend;
    int backend_exit = kExitOk;
    if (!makeRayQueryBackend(o.backend, opened.file, backend_options, o.input, &backend, &backend_exit))
        return backend_exit;
    const double load_s = secondsSince(load_start);

    std::vector<uint8_t> out(count * sizeof(HitRecord));
    auto* hits = reinterpret_cast<HitRecord*>(out.data());
    BatchStats stats;
    const auto trace_start = std::chrono::steady_clock::now();
    try {
        if (o.occlusion)
            backend->occluded(rays, count, hits, &stats);
        else
            backend->intersect(rays, count, hits, &stats);
    } catch (const std::runtime_error& e) {  // a GPU backend's device failing mid-way
        reportError(o.input, std::string("the ") + backend->name() + " backend failed", e.what());
        return kExitFailed;
    }
    const double trace_s = secondsSince(trace_start);

    const auto write_start = std::chrono::steady_clock::now();
    if (writeFileAtomic(o.hits, out, o.force, &error) != WriteStatus::kOk) {
        reportError(o.hits, error);
        return kExitCannotWrite;
    }
    const double write_s = secondsSince(write_start);

    if (o.json) {
        const nlohmann::json doc = {{"generator", generatorName()},
                                    {"schema_version", 1},
                                    {"file", o.input},
                                    {"backend", backend->name()},
                                    {"query", o.occlusion ? "occlusion" : "closest"},
                                    {"watertight", o.watertight},
                                    {"refine_t", o.refine_t},
                                    {"threads", o.threads},
                                    {"rays", stats.rays},
                                    {"hits", stats.hits},
                                    {"invalid_rays", stats.invalid_rays},
                                    {"load_s", load_s},
                                    {"trace_s", trace_s},
                                    {"write_s", write_s},
                                    {"mrays_s", trace_s > 0 ? stats.rays / trace_s * 1e-6 : 0.0}};
        std::printf("%s\n", doc.dump().c_str());
    }
    if (stats.invalid_rays > 0) {
        report(Severity::kWarning, o.rays,
               std::to_string(stats.invalid_rays) + " of " + std::to_string(stats.rays) +
                   " rays have a non-finite origin or direction or a NaN tmin/tmax; reported as misses");
    }
    return kExitOk;
}

}  // namespace

CLI::App* addTraceCommand(CLI::App& app, int* exit_code) {
    CLI::App* cmd = app.add_subcommand(
        "trace", "Trace a file of rays against an .ivm file (CPU or Vulkan tracer) and write one hit record per ray.");
    cmd->footer(
        "Example: ivm trace bunny.ivm --rays rays.bin --hits hits.bin --json\n"
        "RAYS: records of 8 float32 little-endian values, ox oy oz dx dy dz tmin tmax (32 bytes), in the\n"
        "  world coordinates of the source mesh; hits need tmin < t < tmax; tmax may be +inf; d need not\n"
        "  be unit length (t is in units of |d|). A file whose size is not a multiple of 32 is refused.\n"
        "  Rays with a non-finite origin or direction, or a NaN tmin or tmax, are reported as misses,\n"
        "  counted (invalid_rays) and warned about; they are not an error.\n"
        "HITS: one 16-byte little-endian record per ray, in the order of the rays:\n"
        "  t float32 (+inf for a miss), u, v float32 (barycentric weights of the triangle's 2nd and 3rd\n"
        "  vertex, as Embree reports them; 0 for a miss), prim uint32 (the triangle's index in the source\n"
        "  mesh, 0xFFFFFFFF for a miss).\n"
        "  With --occlusion: t = -inf when anything is hit in (tmin, tmax) (as Embree's rtcOccluded1 sets\n"
        "  tfar), +inf otherwise; u = v = 0 and prim = 0xFFFFFFFF always.\n"
        "--watertight: no ray passes between two triangles that share an edge or a vertex (a weight is\n"
        "  accepted above minus its derived error bound; a ray through an edge may then hit both, and the\n"
        "  closest is reported). Slower; see docs/tracer.md.\n"
        "--refine-t: a hit nearer the ray origin than 1/16 of its cluster's reach gets t again in float64\n"
        "  from the triangle's vertices (rays that start near a surface: secondary rays, probes); the\n"
        "  float32 t of the cluster frame errs by about 2^-24 of the cluster's size there. CPU only.\n"
        "The output is the same bytes for any --threads. The file is fully validated first.\n"
        "--json prints one line: rays, hits, invalid_rays, load_s (open, validate, build), trace_s (the\n"
        "  queries alone), write_s, mrays_s (rays / trace_s), backend, query, threads.");
    auto o = std::make_shared<TraceOptions>();
    cmd->add_option("file", o->input, "The .ivm file to trace")->required();
    cmd->add_option("--rays", o->rays, "The ray records to read (required)")->required();
    cmd->add_option("--hits", o->hits, "The hit records to write (required)")->required();
    cmd->add_option("--threads", o->threads, "Tracing threads; 0: all cores; the output is the same for any (default: 0)");
    cmd->add_option("--backend", o->backend, kBackendHelp)->check(CLI::IsMember({"cpu", "vulkan"}));
    cmd->add_flag("--occlusion", o->occlusion, "Any-hit (shadow) queries instead of closest hits (default: off)");
    cmd->add_flag("--watertight", o->watertight,
                  "Watertight test: no ray slips between triangles sharing an edge or vertex (default: off)");
    cmd->add_flag("--refine-t", o->refine_t,
                  "Near hits' t recomputed in float64 from the triangle's vertices (cpu backend; default: off)");
    cmd->add_flag("--json", o->json, "Print one JSON line with counts and timings on stdout (default: off)");
    cmd->add_flag("--force", o->force, "Overwrite an existing HITS file (default: off)");
    cmd->callback([o, exit_code]() { *exit_code = run(*o); });
    return cmd;
}

}  // namespace ivm
