// BVH stage: the 8-wide two-level BVH (wide_bvh.h) of the finished file, stored as BVHN, and the
// triangle and cluster order the format asks of it (format/SPEC.md 6.9): each cluster's triangles in
// leaf order, so that a leaf is a contiguous run of IVMR records, and the clusters in the order the
// top level references them. Runs last, on final records: moving a whole cluster or a triangle within
// its cluster changes no local coordinate, so every record, bound and flag moves unchanged, and
// TSRC/VSRC keep the source numbering.
#include <cstring>

#include "stages/stages.h"
#include "wide_bvh.h"

namespace ivm {
namespace {

template <typename T>
void permuteRuns(std::vector<T>* v, size_t per_item, const std::vector<std::pair<uint64_t, uint64_t>>& runs) {
    if (v->empty()) return;
    std::vector<T> out;
    out.reserve(v->size());
    for (const auto& r : runs) out.insert(out.end(), v->begin() + r.first * per_item, v->begin() + (r.first + r.second) * per_item);
    v->swap(out);
}

template <typename T>
void permuteItems(std::vector<T>* v, size_t per_item, const std::vector<uint32_t>& order) {
    if (v->empty()) return;
    std::vector<T> out(v->size());
    for (size_t i = 0; i < order.size(); ++i)
        std::memcpy(&out[i * per_item], &(*v)[size_t{order[i]} * per_item], per_item * sizeof(T));
    v->swap(out);
}

}  // namespace

void buildStoredBvh(const ConvertSettings& settings, PreparedMesh* out) {
    BvhInput in;
    in.cluster_count = static_cast<uint32_t>(out->clusters.size());
    in.triangle_count = static_cast<uint32_t>(out->triangleCount());
    in.clusters = out->clusters.data();
    in.indices = out->indices.data();
    in.positions = out->positions.data();
    in.triangle_flags = out->triangle_flags.data();
    (void)settings;
    WideBvh bvh = buildWideBvh(in, WideBvhSettings{});

    // Vertices move with their cluster, as whole runs; indices are rebased to the new runs.
    std::vector<std::pair<uint64_t, uint64_t>> vertex_runs;
    std::vector<ivm_cluster> clusters;
    std::vector<uint32_t> vertex_shift(out->clusters.size());  // by old cluster: new first - old first
    uint32_t next_triangle = 0, next_vertex = 0;
    for (const uint32_t c : bvh.cluster_order) {
        ivm_cluster cl = out->clusters[c];
        vertex_runs.emplace_back(cl.first_vertex, cl.vertex_count);
        vertex_shift[c] = next_vertex - cl.first_vertex;  // modulo 2^32, undone below
        cl.first_triangle = next_triangle;
        cl.first_vertex = next_vertex;
        next_triangle += cl.triangle_count;
        next_vertex += cl.vertex_count;
        clusters.push_back(cl);
    }
    // Old triangle -> old cluster, for rebasing its indices.
    std::vector<uint32_t> cluster_of(out->triangleCount());
    for (uint32_t c = 0; c < out->clusters.size(); ++c)
        for (uint32_t t = out->clusters[c].first_triangle; t < out->clusters[c].first_triangle + out->clusters[c].triangle_count; ++t)
            cluster_of[t] = c;
    std::vector<uint32_t> indices(out->indices.size());
    for (size_t i = 0; i < bvh.triangle_order.size(); ++i) {
        const uint32_t t = bvh.triangle_order[i];
        for (int k = 0; k < 3; ++k) indices[3 * i + k] = out->indices[3ull * t + k] + vertex_shift[cluster_of[t]];
    }
    out->indices.swap(indices);
    out->clusters.swap(clusters);
    const uint32_t floats = out->recordFloats();
    permuteItems(&out->records, floats, bvh.triangle_order);
    permuteItems(&out->triangle_flags, 1, bvh.triangle_order);
    permuteItems(&out->source_triangles, 1, bvh.triangle_order);
    permuteItems(&out->error_bounds, 1, bvh.triangle_order);
    permuteRuns(&out->positions, 3, vertex_runs);
    permuteRuns(&out->source_vertices, 1, vertex_runs);
    permuteRuns(&out->normals, 3, vertex_runs);
    permuteRuns(&out->texcoords, 2, vertex_runs);
    out->bvh.swap(bvh.elements);
}

}  // namespace ivm
