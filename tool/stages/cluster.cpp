// Cluster stage: group triangles into spatially compact clusters of at most `max_triangles`.
//
// Why clusters: each cluster gets an origin of its own close to its triangles (reorigin.cpp), so
// that the stored float32 local coordinates are small relative to the triangles and the inverse
// matrices stay well conditioned however far the mesh is from the world origin. Compactness is what
// matters; perfect balance does not.
//
// How: triangles are sorted by the 63-bit Morton code of their centroid (ties by source index, so
// the order is unique and any sort gives the same result), then ranges are split recursively at the
// highest Morton bit in which their first and last codes differ: the split follows the octree cell
// boundaries, so a cluster never straddles two far-apart regions that happen to be adjacent in the
// curve. Ranges of one code are cut in the middle. Neighbouring leaves that are small are merged
// afterwards when together they still fit and their box stays small.
//
// Vertices: each cluster stores its own copy of the vertices its triangles use (VPOS is local to the
// cluster's origin), sorted by source vertex index; a vertex used by two clusters is stored twice.
#include <algorithm>
#include <cmath>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/task_arena.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_sort.h>

#include "stages/stages.h"
#include "large_buffer.h"

namespace ivm {
namespace {

struct Key {
    uint64_t code;
    uint32_t triangle;
    bool operator<(const Key& o) const { return code != o.code ? code < o.code : triangle < o.triangle; }
};

// Spreads the low 21 bits of v so that two zero bits follow each.
uint64_t spread3(uint64_t v) {
    v &= 0x1fffff;
    v = (v | v << 32) & 0x1f00000000ffffull;
    v = (v | v << 16) & 0x1f0000ff0000ffull;
    v = (v | v << 8) & 0x100f00f00f00f00full;
    v = (v | v << 4) & 0x10c30c30c30c30c3ull;
    v = (v | v << 2) & 0x1249249249249249ull;
    return v;
}

struct Range {
    uint32_t begin, end;
};

// Splits [begin, end) of sorted keys into leaves of at most max elements, in order.
void split(const std::vector<Key>& keys, uint32_t begin, uint32_t end, uint32_t max, std::vector<Range>* leaves) {
    // Explicit stack (depth is at most 63 bit levels plus log2(n) middle cuts, but keep it off the
    // call stack anyway); ranges are pushed right first so leaves come out in order.
    std::vector<Range> stack{{begin, end}};
    while (!stack.empty()) {
        const Range r = stack.back();
        stack.pop_back();
        if (r.end - r.begin <= max) {
            leaves->push_back(r);
            continue;
        }
        const uint64_t first = keys[r.begin].code, last = keys[r.end - 1].code;
        uint32_t mid;
        if (first == last) {
            // One cell: cut so that the left part is a whole number of full clusters.
            const uint32_t n = r.end - r.begin;
            const uint32_t full = (n / max + 1) / 2;
            mid = r.begin + std::max<uint32_t>(1, full) * max;
            if (mid >= r.end) mid = r.begin + n / 2;
        } else {
            const int bit = 63 - __builtin_clzll(first ^ last);
            const uint64_t mask = uint64_t{1} << bit;
            // First key in the range whose code has that bit set (codes share all higher bits).
            mid = static_cast<uint32_t>(
                std::partition_point(keys.begin() + r.begin, keys.begin() + r.end,
                                     [&](const Key& k) { return (k.code & mask) == 0; }) -
                keys.begin());
        }
        stack.push_back({mid, r.end});
        stack.push_back({r.begin, mid});
    }
}

}  // namespace

bool orderTriangles(const SourceMesh& mesh, const std::vector<uint8_t>& source_flags, uint32_t max_triangles,
                    PreparedMesh* out, std::string* error) {
    const size_t n = mesh.triangleCount();
    if (n >= std::numeric_limits<uint32_t>::max() / 3) {
        *error = "too many triangles for 32-bit indices";
        return false;
    }
    const uint32_t max = std::max<uint32_t>(1, max_triangles);
    const double* pos = mesh.positions.data();
    const uint32_t* idx = mesh.indices.data();
    const size_t vertex_count = mesh.vertexCount();

    // Centroids from the finite corners only (a degenerate triangle still needs a place). They are
    // recomputed where needed rather than stored: three doubles per triangle are more memory traffic
    // (and page faults) than the few additions they save.
    const auto centroidOf = [&](size_t t, double* c) {
        double s[3] = {0, 0, 0};
        int count = 0;
        for (int k = 0; k < 3; ++k) {
            const uint32_t v = idx[3 * t + k];
            if (v >= vertex_count) continue;
            const double* p = pos + 3ull * v;
            if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) continue;
            for (int j = 0; j < 3; ++j) s[j] += p[j];
            ++count;
        }
        for (int j = 0; j < 3; ++j) c[j] = count ? s[j] / count : 0.0;
        return count > 0 && std::isfinite(c[0]) && std::isfinite(c[1]) && std::isfinite(c[2]);
    };
    struct Box {
        double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
    };
    // min/max are exact, so the parallel reduction gives the same box for any split.
    const Box all = tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, n, 8192), Box{},
        [&](const tbb::blocked_range<size_t>& r, Box b) {
            double c[3];
            for (size_t t = r.begin(); t < r.end(); ++t)
                if (centroidOf(t, c))
                    for (int j = 0; j < 3; ++j) {
                        b.lo[j] = std::min(b.lo[j], c[j]);
                        b.hi[j] = std::max(b.hi[j], c[j]);
                    }
            return b;
        },
        [](Box a, const Box& b) {
            for (int j = 0; j < 3; ++j) {
                a.lo[j] = std::min(a.lo[j], b.lo[j]);
                a.hi[j] = std::max(a.hi[j], b.hi[j]);
            }
            return a;
        });
    const double* lo = all.lo;
    const double* hi = all.hi;
    // One scale for all axes keeps the cells cubes, so clusters are compact in space.
    double extent = 0;
    for (int j = 0; j < 3; ++j)
        if (hi[j] >= lo[j]) extent = std::max(extent, hi[j] - lo[j]);
    const double scale = extent > 0 && std::isfinite(extent) ? 2097151.0 / extent : 0.0;

    std::vector<Key> keys;
    resizeLarge(&keys, n);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t t = r.begin(); t < r.end(); ++t) {
            uint64_t code = 0;
            double c[3];
            if (centroidOf(t, c)) {
                uint64_t q[3];
                for (int j = 0; j < 3; ++j) {
                    const double x = (c[j] - lo[j]) * scale;
                    q[j] = static_cast<uint64_t>(std::min(2097151.0, std::max(0.0, x)));
                }
                code = spread3(q[0]) << 2 | spread3(q[1]) << 1 | spread3(q[2]);
            }
            keys[t] = Key{code, static_cast<uint32_t>(t)};
        }
    });
    tbb::parallel_sort(keys.begin(), keys.end());

    std::vector<Range> leaves;
    if (n) split(keys, 0, static_cast<uint32_t>(n), max, &leaves);

    // Merge neighbouring small leaves whose union still fits and whose centroid box is not much
    // bigger than the larger of the two: fewer, fuller clusters without giving up compactness.
    const auto box = [&](Range r, double* bl, double* bh) {
        for (int j = 0; j < 3; ++j) bl[j] = HUGE_VAL, bh[j] = -HUGE_VAL;
        double c[3];
        for (uint32_t i = r.begin; i < r.end; ++i) {
            if (!centroidOf(keys[i].triangle, c)) continue;
            for (int j = 0; j < 3; ++j) {
                bl[j] = std::min(bl[j], c[j]);
                bh[j] = std::max(bh[j], c[j]);
            }
        }
    };
    const auto diagonal = [](const double* bl, const double* bh) {
        double d = 0;
        for (int j = 0; j < 3; ++j)
            if (bh[j] >= bl[j]) d += (bh[j] - bl[j]) * (bh[j] - bl[j]);
        return std::sqrt(d);
    };
    // The leaves' boxes first, in parallel (each is an exact min/max, the same however computed);
    // the merge decisions then run in order over them.
    std::vector<double> leaf_boxes(6 * leaves.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size(), 256), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i) box(leaves[i], &leaf_boxes[6 * i], &leaf_boxes[6 * i + 3]);
    });
    std::vector<Range> merged;
    merged.reserve(leaves.size());
    double cur_lo[3] = {0, 0, 0}, cur_hi[3] = {0, 0, 0};
    for (size_t li = 0; li < leaves.size(); ++li) {
        const Range& leaf = leaves[li];
        const double* l_lo = &leaf_boxes[6 * li];
        const double* l_hi = &leaf_boxes[6 * li + 3];
        if (!merged.empty() && merged.back().end - merged.back().begin + (leaf.end - leaf.begin) <= max) {
            double u_lo[3], u_hi[3];
            for (int j = 0; j < 3; ++j) {
                u_lo[j] = std::min(cur_lo[j], l_lo[j]);
                u_hi[j] = std::max(cur_hi[j], l_hi[j]);
            }
            const double bigger = std::max(diagonal(cur_lo, cur_hi), diagonal(l_lo, l_hi));
            if (diagonal(u_lo, u_hi) <= 1.5 * bigger) {
                merged.back().end = leaf.end;
                std::copy(u_lo, u_lo + 3, cur_lo);
                std::copy(u_hi, u_hi + 3, cur_hi);
                continue;
            }
        }
        merged.push_back(leaf);
        std::copy(l_lo, l_lo + 3, cur_lo);
        std::copy(l_hi, l_hi + 3, cur_hi);
    }

    // Triangle order, flags and sources.
    const size_t cluster_count = merged.size();
    out->clusters.assign(cluster_count, ivm_cluster{});
    resizeLarge(&out->source_triangles, n);
    resizeLarge(&out->triangle_flags, n);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 16384), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i) {
            out->source_triangles[i] = keys[i].triangle;
            out->triangle_flags[i] = source_flags[keys[i].triangle];
        }
    });

    for (size_t c = 0; c < cluster_count; ++c) {
        out->clusters[c].first_triangle = merged[c].begin;
        out->clusters[c].triangle_count = merged[c].end - merged[c].begin;
    }
    return true;
}

bool buildClusterVertices(const SourceMesh& mesh, PreparedMesh* out, std::string* error) {
    const size_t n = out->source_triangles.size();
    const size_t cluster_count = out->clusters.size();
    const uint32_t* idx = mesh.indices.data();
    const size_t vertex_count = mesh.vertexCount();
    const uint32_t* order = out->source_triangles.data();
    // Per cluster: its distinct source vertices, sorted. Pass 1 sorts each cluster's corner list in
    // place (in a buffer laid out like the triangles) and counts; pass 2 writes VSRC and TRIS.
    std::vector<uint32_t> corners;
    assignLarge(&corners, 3 * n, 0u);
    std::vector<uint32_t> distinct(cluster_count);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, cluster_count, 16), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t c = r.begin(); c < r.end(); ++c) {
            const uint32_t begin = out->clusters[c].first_triangle;
            const uint32_t end = begin + out->clusters[c].triangle_count;
            uint32_t* b = corners.data() + 3ull * begin;
            uint32_t* e = corners.data() + 3ull * end;
            for (uint32_t i = begin; i < end; ++i)
                for (int k = 0; k < 3; ++k) {
                    const uint32_t v = idx[3ull * order[i] + k];
                    // An out-of-range index (hand-built mesh; the triangle is flagged) maps to vertex 0.
                    b[3ull * (i - begin) + k] = v < vertex_count ? v : 0;
                }
            std::sort(b, e);
            distinct[c] = static_cast<uint32_t>(std::unique(b, e) - b);
        }
    });
    uint64_t total = 0;
    for (size_t c = 0; c < cluster_count; ++c) {
        ivm_cluster& cl = out->clusters[c];
        cl.first_vertex = static_cast<uint32_t>(total);
        cl.vertex_count = distinct[c];
        total += distinct[c];
        if (total > std::numeric_limits<uint32_t>::max()) {
            *error = "too many vertices for 32-bit indices after giving each cluster its own copies";
            return false;
        }
    }
    resizeLarge(&out->source_vertices, total);
    resizeLarge(&out->indices, 3 * n);
    const bool normals = mesh.normals.size() == 3 * vertex_count && vertex_count;
    const bool texcoords = mesh.texcoords.size() == 2 * vertex_count && vertex_count;
    assignLarge(&out->normals, normals ? 3 * total : 0, 0.f);
    assignLarge(&out->texcoords, texcoords ? 2 * total : 0, 0.f);
    // Per thread, the position of each source vertex in the current cluster's sorted list: written
    // for the cluster's vertices just before its corners read it, so stale entries are never read.
    // It replaces a binary search per corner, where its memory (4 bytes per source vertex and thread)
    // stays below half of what the source positions take (plus 64 MiB); otherwise the search stays.
    // Both give the same index.
    const uint64_t map_bytes = uint64_t{4} * std::max<size_t>(vertex_count, 1) * tbb::this_task_arena::max_concurrency();
    const bool direct_map = map_bytes <= mesh.positions.size() * sizeof(double) / 2 + (uint64_t{64} << 20);
    tbb::enumerable_thread_specific<std::vector<uint32_t>> local_of_source;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, cluster_count, 16), [&](const tbb::blocked_range<size_t>& r) {
        std::vector<uint32_t>& local_of = local_of_source.local();
        if (direct_map && local_of.size() < std::max<size_t>(vertex_count, 1))
            local_of.resize(std::max<size_t>(vertex_count, 1));
        for (size_t c = r.begin(); c < r.end(); ++c) {
            const ivm_cluster& cl = out->clusters[c];
            const uint32_t* list = corners.data() + 3ull * cl.first_triangle;
            for (uint32_t v = 0; v < cl.vertex_count; ++v) {
                const uint32_t s = list[v], d = cl.first_vertex + v;
                if (direct_map) local_of[s] = v;
                out->source_vertices[d] = s;
                if (normals)
                    for (int j = 0; j < 3; ++j) out->normals[3ull * d + j] = mesh.normals[3ull * s + j];
                if (texcoords)
                    for (int j = 0; j < 2; ++j) out->texcoords[2ull * d + j] = mesh.texcoords[2ull * s + j];
            }
            for (uint32_t i = cl.first_triangle; i < cl.first_triangle + cl.triangle_count; ++i)
                for (int k = 0; k < 3; ++k) {
                    uint32_t v = idx[3ull * order[i] + k];
                    if (v >= vertex_count) v = 0;
                    const uint32_t local =
                        direct_map ? local_of[v]
                                   : static_cast<uint32_t>(std::lower_bound(list, list + cl.vertex_count, v) - list);
                    out->indices[3ull * i + k] = cl.first_vertex + local;
                }
        }
    });
    // Non-finite normals cannot be stored (the loader refuses them); such a vertex gets none (zero).
    for (float& x : out->normals)
        if (!std::isfinite(x)) x = 0.f;
    for (float& x : out->texcoords)
        if (!std::isfinite(x)) x = 0.f;
    return true;
}

}  // namespace ivm
