// prepareMesh(): the stages of tool/stages/ in order, timed, plus the metadata. See stages/stages.h
// for what each stage does and why; this file only wires them and checks the input.
//
// Output bytes are a pure function of (mesh, settings): no timestamps in META, no dependence on the
// thread count (every parallel stage writes disjoint slots or reduces exactly).
#include <chrono>
#include <limits>

#include <nlohmann/json.hpp>

#include "convert.h"
#include "diagnostics.h"
#include "large_buffer.h"
#include "stages/stages.h"

namespace ivm {
namespace {

class Stopwatch {
public:
    double lap() {
        const auto now = std::chrono::steady_clock::now();
        const double s = std::chrono::duration<double>(now - last_).count();
        last_ = now;
        return s;
    }

private:
    std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

const char* recordName(uint32_t format) { return format == IVM_RECORD_IVM9 ? "IVM9" : "IVM12"; }

// Everything in META is deterministic: settings and stats, never timings or dates.
std::string metadata(const ConvertSettings& settings, uint32_t cluster_triangles, const ConvertStats& s) {
    nlohmann::json j;
    j["generator"] = generatorName();
    j["source"] = settings.source_name;
    j["settings"] = {{"origin", settings.origin == OriginMode::kGlobal ? "global" : "local"},
                     {"record_format", recordName(settings.record_format)},
                     {"cluster_triangles", cluster_triangles},
                     {"bvh", settings.bvh},
                     {"bvh_format", settings.bvh_format == IVM_BVH_FORMAT_WIDE8_FLAT ? "one-level" : "two-level"}};
    nlohmann::json worst = nlohmann::json::array();
    for (const auto& w : s.worst_triangles) worst.push_back({{"source_triangle", w.first}, {"error_bound", w.second}});
    j["stats"] = {{"source_triangles", s.source_triangles},
                  {"source_vertices", s.source_vertices},
                  {"vertices", s.vertices},
                  {"clusters", s.clusters},
                  {"degenerate", s.degenerate},
                  {"zero_area", s.zero_area},
                  {"zero_area_stored", s.zero_area_stored},
                  {"repeated_index", s.repeated_index},
                  {"non_finite", s.non_finite},
                  {"unrepresentable", s.unrepresentable},
                  {"skipped_lines", s.skipped_lines},
                  {"skipped_points", s.skipped_points},
                  {"polygons", s.polygons},
                  {"fan_polygons", s.fan_polygons},
                  {"origin_retries", s.origin_retries},
                  {"ill_conditioned", s.ill_conditioned},
                  {"error_bound_max", s.error_bound_max},
                  {"error_bound_p99", s.error_bound_p99},
                  {"worst_triangles", worst}};
    return j.dump();
}

}  // namespace

bool prepareMesh(const SourceMesh& mesh, const ConvertSettings& settings, PreparedMesh* out, ConvertStats* stats,
                 std::string* error) {
    std::string local_error;
    std::string* err = error ? error : &local_error;
    ConvertStats fresh;
    if (stats) {
        // read_s and write_s belong to the caller's phases around this one.
        fresh.read_s = stats->read_s;
        fresh.write_s = stats->write_s;
    }
    ConvertStats& st = fresh;
    const auto fail = [&](const std::string& why) {
        *err = why;
        if (stats) *stats = fresh;
        return false;
    };
    if (settings.record_format != IVM_RECORD_IVM9 && settings.record_format != IVM_RECORD_IVM12)
        return fail("unknown record format " + std::to_string(settings.record_format));
    if (mesh.positions.size() % 3 || mesh.indices.size() % 3) return fail("malformed mesh: arrays not in triples");
    if (mesh.vertexCount() > std::numeric_limits<uint32_t>::max())
        return fail("too many vertices for 32-bit indices");
    if (mesh.triangleCount() == 0) return fail("no triangles");
    const uint32_t cluster_triangles = settings.cluster_triangles ? settings.cluster_triangles : 64u;

    st.source_triangles = mesh.triangleCount();
    st.source_vertices = mesh.vertexCount();
    st.skipped_lines = mesh.skipped_lines;
    st.skipped_points = mesh.skipped_points;
    st.polygons = mesh.polygons;
    st.fan_polygons = mesh.fan_polygons;

    *out = PreparedMesh{};
    out->record_format = settings.record_format;
    Stopwatch clock;

    std::vector<uint8_t> source_flags;
    cleanTriangles(mesh, &source_flags);
    st.clean_s = clock.lap();

    if (!orderTriangles(mesh, source_flags, cluster_triangles, out, err)) return fail(*err);
    st.cluster_s = clock.lap();

    chooseOrigins(mesh, settings, out);
    st.reorigin_s = clock.lap();

    if (!buildClusterVertices(mesh, out, err)) return fail(*err);
    st.cluster_s += clock.lap();

    storeAllLocalPositions(mesh, out);
    st.reorigin_s += clock.lap();

    if (!exactCheck(mesh, settings, out, &st, err)) return fail(*err);
    st.exact_check_s = clock.lap();

    computeIvms(out, &st);
    st.ivm_s = clock.lap();
    if (!settings.error_bounds) out->error_bounds.clear();

    if (settings.bvh) {
        buildStoredBvh(settings, out);
        // The nodes were allocated while the stage's temporaries (tens of MB) were live, so they sit
        // above them in the heap, and the hole those leave is then too small for the writer's file,
        // which goes on top (dragon: 73 MB free below the 8.9 MB of nodes, 86.5 MB of file; the heap
        // reached 311 MB with at most 215 MB live). Copied now, they go into that hole and the file
        // fits where the temporaries were (memory_policy.h: the heap is reused, never trimmed).
        moveIntoFreshStorage(&out->bvh);
    }
    st.bvh_s = clock.lap();

    // Counts from the final flags, so every stage's verdict is in them exactly once.
    st.clusters = out->clusters.size();
    st.vertices = out->vertexCount();
    for (const uint8_t f : out->triangle_flags) {
        st.degenerate += (f & IVM_TRI_DEGENERATE) != 0;
        st.zero_area += (f & IVM_TRI_ZERO_AREA) != 0;
        st.repeated_index += (f & IVM_TRI_REPEATED_INDEX) != 0;
        st.non_finite += (f & IVM_TRI_NON_FINITE) != 0;
        st.unrepresentable += (f & IVM_TRI_UNREPRESENTABLE) != 0;
    }
    out->metadata_json = metadata(settings, cluster_triangles, st);
    if (stats) *stats = fresh;
    return true;
}

}  // namespace ivm
