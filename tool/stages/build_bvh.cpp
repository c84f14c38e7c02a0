// BVH stage: the 8-wide BVH (wide_bvh.h) of the finished file, stored as BVHN (format 1, two levels,
// or format 2, one level, as ConvertSettings::bvh_format says), and the triangle and cluster order
// the format asks of it (format/SPEC.md 6.9, 6.9.1): each cluster's triangles in leaf order, so that
// a leaf is a contiguous run of IVMR records, and the clusters in the order the tree meets them. Runs last, on final records: moving a whole cluster or a triangle within
// its cluster changes no local coordinate, so every record, bound and flag moves unchanged, and
// TSRC/VSRC keep the source numbering.
//
// The move is pure data movement over arrays of tens of megabytes (the records alone are 48 bytes a
// triangle), so it is done in place and in parallel: each array is copied once into one scratch
// buffer (uninitialised, huge pages, reused for every array) and gathered back cluster by cluster.
// No array is reallocated, so no zero fill and no fresh page faults beyond the scratch's own, and
// every output slot is written by exactly one task from inputs nobody writes: same bytes for any
// thread count.
#include <algorithm>
#include <cstring>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "large_buffer.h"
#include "stages/stages.h"
#include "wide_bvh.h"

namespace ivm {
namespace {

// Clusters per task: a cluster is a few kilobytes of records, too little to schedule on its own.
constexpr uint32_t kClustersPerTask = 256;

// Where new cluster j's triangles and vertices come from and go to.
struct ClusterMove {
    uint32_t old_first_triangle, new_first_triangle, triangle_count;
    uint32_t old_first_vertex, new_first_vertex, vertex_count;
};

class Reorder {
public:
    Reorder(const std::vector<ClusterMove>& moves, const std::vector<uint32_t>& triangle_order)
        : moves_(moves), triangle_order_(triangle_order) {}

    // Triangle arrays, `per` elements per triangle: new slot i takes old triangle triangle_order[i].
    template <typename T>
    void triangles(std::vector<T>* v, size_t per) {
        if (v->empty()) return;
        const T* old = stash(*v);
        T* dst = v->data();
        forEachCluster([&](const ClusterMove& m) {
            for (uint32_t i = m.new_first_triangle; i < m.new_first_triangle + m.triangle_count; ++i)
                std::memcpy(dst + i * per, old + size_t{triangle_order_[i]} * per, per * sizeof(T));
        });
    }

    // TRIS: as triangles(), each index rebased from its cluster's old vertex run to the new one.
    void indices(std::vector<uint32_t>* v) {
        const uint32_t* old = stash(*v);
        uint32_t* dst = v->data();
        forEachCluster([&](const ClusterMove& m) {
            const uint32_t shift = m.new_first_vertex - m.old_first_vertex;  // modulo 2^32, exact after the add
            for (uint32_t i = m.new_first_triangle; i < m.new_first_triangle + m.triangle_count; ++i) {
                const uint32_t* from = old + 3 * size_t{triangle_order_[i]};
                for (int k = 0; k < 3; ++k) dst[3 * size_t{i} + k] = from[k] + shift;
            }
        });
    }

    // Vertex arrays, `per` elements per vertex: each cluster's run moves whole.
    template <typename T>
    void vertices(std::vector<T>* v, size_t per) {
        if (v->empty()) return;
        const T* old = stash(*v);
        T* dst = v->data();
        forEachCluster([&](const ClusterMove& m) {
            std::memcpy(dst + size_t{m.new_first_vertex} * per, old + size_t{m.old_first_vertex} * per,
                        size_t{m.vertex_count} * per * sizeof(T));
        });
    }

private:
    template <typename F>
    void forEachCluster(const F& f) const {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, moves_.size(), kClustersPerTask),
                          [&](const tbb::blocked_range<size_t>& r) {
                              for (size_t j = r.begin(); j != r.end(); ++j) f(moves_[j]);
                          });
    }

    // A copy of v's contents in the scratch buffer (grown when v is larger than any before).
    template <typename T>
    const T* stash(const std::vector<T>& v) {
        const size_t bytes = v.size() * sizeof(T);
        scratch_.reserve(bytes);
        unsigned char* dst = scratch_.data();
        const unsigned char* src = reinterpret_cast<const unsigned char*>(v.data());
        constexpr size_t kChunk = size_t{1} << 20;
        tbb::parallel_for(tbb::blocked_range<size_t>(0, (bytes + kChunk - 1) / kChunk),
                          [&](const tbb::blocked_range<size_t>& r) {
                              const size_t begin = r.begin() * kChunk, end = std::min(bytes, r.end() * kChunk);
                              std::memcpy(dst + begin, src + begin, end - begin);
                          });
        return reinterpret_cast<const T*>(dst);
    }

    const std::vector<ClusterMove>& moves_;
    const std::vector<uint32_t>& triangle_order_;
    UninitBuffer scratch_;
};

}  // namespace

void buildStoredBvh(const ConvertSettings& settings, PreparedMesh* out) {
    BvhInput in;
    in.cluster_count = static_cast<uint32_t>(out->clusters.size());
    in.triangle_count = static_cast<uint32_t>(out->triangleCount());
    in.clusters = out->clusters.data();
    in.indices = out->indices.data();
    in.positions = out->positions.data();
    in.triangle_flags = out->triangle_flags.data();
    WideBvhSettings ws;
    const bool one_level = settings.bvh_format == IVM_BVH_FORMAT_WIDE8_FLAT && oneLevelFits(in.cluster_count);
    ws.layout = one_level ? BvhLayout::kOneLevel : BvhLayout::kTwoLevel;
    WideBvh bvh = buildWideBvh(in, ws);
    out->bvh_format = one_level ? IVM_BVH_FORMAT_WIDE8_FLAT : IVM_BVH_FORMAT_WIDE8;

    // New cluster j is old cluster cluster_order[j]: its triangles and vertices move as one run each
    // (the triangles also reordered within the run by triangle_order).
    std::vector<ClusterMove> moves(out->clusters.size());
    std::vector<ivm_cluster> clusters(out->clusters.size());
    uint32_t next_triangle = 0, next_vertex = 0;
    for (size_t j = 0; j < bvh.cluster_order.size(); ++j) {
        ivm_cluster cl = out->clusters[bvh.cluster_order[j]];
        moves[j] = ClusterMove{cl.first_triangle, next_triangle, cl.triangle_count,
                               cl.first_vertex,   next_vertex,   cl.vertex_count};
        cl.first_triangle = next_triangle;
        cl.first_vertex = next_vertex;
        next_triangle += cl.triangle_count;
        next_vertex += cl.vertex_count;
        clusters[j] = cl;
    }
    out->clusters.swap(clusters);

    Reorder reorder(moves, bvh.triangle_order);
    reorder.triangles(&out->records, out->recordFloats());
    reorder.indices(&out->indices);
    reorder.triangles(&out->triangle_flags, 1);
    reorder.triangles(&out->source_triangles, 1);
    reorder.triangles(&out->error_bounds, 1);
    reorder.vertices(&out->positions, 3);
    reorder.vertices(&out->source_vertices, 1);
    reorder.vertices(&out->normals, 3);
    reorder.vertices(&out->texcoords, 2);
    out->bvh.swap(bvh.elements);
}

}  // namespace ivm
