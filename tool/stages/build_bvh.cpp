// BVH stage: the 8-wide BVH (wide_bvh.h) of the finished file, stored as BVHN (format 1, two levels,
// or format 2, one level, as ConvertSettings::bvh_format says), and the triangle and cluster order
// the format asks of it (format/SPEC.md 6.9, 6.9.1): each cluster's triangles in leaf order, so that
// a leaf is a contiguous run of IVMR records, and the clusters in the order the tree meets them. Runs last, on final records: moving a whole cluster or a triangle within
// its cluster changes no local coordinate, so every record, bound and flag moves unchanged, and
// TSRC/VSRC keep the source numbering.
//
// The move is pure data movement over arrays of tens of megabytes (the records alone are 48 bytes a
// triangle), so it is done in place and in parallel: each array is copied once into one scratch
// buffer (uninitialised, huge pages, reused, the size of the largest array) and gathered back
// cluster by cluster, the arrays that fit the buffer together (all but the records) in one pass.
// No array is reallocated, so no zero fill and no fresh page faults beyond the scratch's own, and
// every output slot is written by exactly one task from inputs nobody writes: same bytes for any
// thread count.
#include <algorithm>
#include <cstring>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "large_buffer.h"
#include "parallel_scan.h"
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

// One array that moves, as bytes: `element` bytes per triangle or per vertex.
struct Column {
    enum Kind { kTriangles, kIndices, kVertices } kind;
    unsigned char* data;
    size_t element;
    size_t count;  // elements
    const unsigned char* old = nullptr;  // its stash, while its group moves

    size_t bytes() const { return element * count; }
};

template <typename T>
Column column(Column::Kind kind, std::vector<T>* v, size_t per) {
    return Column{kind, reinterpret_cast<unsigned char*>(v->data()), per * sizeof(T), v->size() / per};
}

// New slot i of a triangle column takes old triangle order[i]; a fixed element size makes the copy
// a few moves instead of a call.
template <size_t kBytes>
void gatherFixed(unsigned char* dst, const unsigned char* old, const uint32_t* order, uint32_t first, uint32_t count) {
    for (uint32_t i = first; i < first + count; ++i)
        std::memcpy(dst + size_t{i} * kBytes, old + size_t{order[i]} * kBytes, kBytes);
}

void gatherTriangles(const Column& c, const uint32_t* order, uint32_t first, uint32_t count) {
    switch (c.element) {
        case 1: return gatherFixed<1>(c.data, c.old, order, first, count);
        case 4: return gatherFixed<4>(c.data, c.old, order, first, count);
        case 36: return gatherFixed<36>(c.data, c.old, order, first, count);
        case 48: return gatherFixed<48>(c.data, c.old, order, first, count);
        default:
            for (uint32_t i = first; i < first + count; ++i)
                std::memcpy(c.data + i * c.element, c.old + size_t{order[i]} * c.element, c.element);
    }
}

// The arrays moved into the tree's order, in place and in parallel: the columns go in groups whose
// stashes fit the scratch buffer together (sized for the largest column, so it needs no more memory
// than one column at a time did), and each group moves in one pass over the clusters. A pass per
// array read the moves and the triangle order again for each and paid the start of every
// cluster's scattered reads once per array: the six smaller arrays of the dragon took 15 ms of one
// thread's CPU one by one, 10 ms in one pass (docs/BENCHMARKS.md).
class Reorder {
public:
    Reorder(const std::vector<ClusterMove>& moves, const std::vector<uint32_t>& triangle_order)
        : moves_(moves), triangle_order_(triangle_order) {}

    void run(std::vector<Column> columns) {
        columns.erase(std::remove_if(columns.begin(), columns.end(), [](const Column& c) { return c.count == 0; }),
                      columns.end());
        size_t budget = 0;
        for (const Column& c : columns) budget = std::max(budget, align(c.bytes()));
        scratch_.reserve(budget);
        for (size_t first = 0; first < columns.size();) {
            size_t last = first, used = 0;
            while (last < columns.size() && used + align(columns[last].bytes()) <= budget)
                used += align(columns[last++].bytes());
            moveGroup(columns.data() + first, last - first);
            first = last;
        }
    }

private:
    static size_t align(size_t bytes) { return (bytes + 63) & ~size_t{63}; }

    void moveGroup(Column* group, size_t n) {
        size_t at = 0;
        for (size_t g = 0; g < n; ++g) {
            stash(group[g].data, group[g].bytes(), scratch_.data() + at);
            group[g].old = scratch_.data() + at;
            at += align(group[g].bytes());
        }
        const uint32_t* const order = triangle_order_.data();
        tbb::parallel_for(tbb::blocked_range<size_t>(0, moves_.size(), kClustersPerTask),
                          [&](const tbb::blocked_range<size_t>& r) {
                              for (size_t j = r.begin(); j != r.end(); ++j) {
                                  const ClusterMove& m = moves_[j];
                                  for (size_t g = 0; g < n; ++g) moveCluster(group[g], order, m);
                              }
                          });
    }

    static void moveCluster(const Column& c, const uint32_t* order, const ClusterMove& m) {
        switch (c.kind) {
            case Column::kTriangles:
                gatherTriangles(c, order, m.new_first_triangle, m.triangle_count);
                break;
            case Column::kIndices: {
                // TRIS: each index rebased from its cluster's old vertex run to the new one.
                const uint32_t shift = m.new_first_vertex - m.old_first_vertex;  // modulo 2^32, exact after the add
                const uint32_t* const old = reinterpret_cast<const uint32_t*>(c.old);
                uint32_t* const dst = reinterpret_cast<uint32_t*>(c.data);
                for (uint32_t i = m.new_first_triangle; i < m.new_first_triangle + m.triangle_count; ++i) {
                    const uint32_t* from = old + 3 * size_t{order[i]};
                    for (int k = 0; k < 3; ++k) dst[3 * size_t{i} + k] = from[k] + shift;
                }
                break;
            }
            case Column::kVertices:
                // Each cluster's vertex run moves whole.
                std::memcpy(c.data + size_t{m.new_first_vertex} * c.element, c.old + size_t{m.old_first_vertex} * c.element,
                            size_t{m.vertex_count} * c.element);
                break;
        }
    }

    // A copy of [src, src + bytes) at dst, in parallel.
    static void stash(const unsigned char* src, size_t bytes, unsigned char* dst) {
        constexpr size_t kChunk = size_t{1} << 20;
        tbb::parallel_for(tbb::blocked_range<size_t>(0, (bytes + kChunk - 1) / kChunk),
                          [&](const tbb::blocked_range<size_t>& r) {
                              const size_t begin = r.begin() * kChunk, end = std::min(bytes, r.end() * kChunk);
                              std::memcpy(dst + begin, src + begin, end - begin);
                          });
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
    // The new first triangle and vertex of each are the sums of the counts before it (a prefix sum
    // in parallel: on one thread it was a serial millisecond of random reads).
    struct Firsts {
        uint32_t triangle = 0, vertex = 0;  // within 32 bits: the totals are the mesh's counts
        Firsts& operator+=(const Firsts& o) {
            triangle += o.triangle;
            vertex += o.vertex;
            return *this;
        }
    };
    std::vector<ClusterMove> moves(out->clusters.size());
    std::vector<ivm_cluster> clusters(out->clusters.size());
    const std::vector<ivm_cluster>& old_clusters = out->clusters;
    exclusiveScan<Firsts>(
        bvh.cluster_order.size(),
        [&](size_t j) {
            const ivm_cluster& cl = old_clusters[bvh.cluster_order[j]];
            return Firsts{cl.triangle_count, cl.vertex_count};
        },
        [](const Firsts&) {},
        [&](size_t j, const Firsts& before) {
            ivm_cluster cl = old_clusters[bvh.cluster_order[j]];
            moves[j] = ClusterMove{cl.first_triangle, before.triangle, cl.triangle_count,
                                   cl.first_vertex,   before.vertex,   cl.vertex_count};
            cl.first_triangle = before.triangle;
            cl.first_vertex = before.vertex;
            clusters[j] = cl;
        });
    out->clusters.swap(clusters);

    Reorder reorder(moves, bvh.triangle_order);
    reorder.run({column(Column::kTriangles, &out->records, out->recordFloats()),
                 column(Column::kIndices, &out->indices, 3),
                 column(Column::kTriangles, &out->triangle_flags, 1),
                 column(Column::kTriangles, &out->source_triangles, 1),
                 column(Column::kTriangles, &out->error_bounds, 1),
                 column(Column::kVertices, &out->positions, 3),
                 column(Column::kVertices, &out->source_vertices, 1),
                 column(Column::kVertices, &out->normals, 3),
                 column(Column::kVertices, &out->texcoords, 2)});
    out->bvh.swap(bvh.elements);
}

}  // namespace ivm
