// tool/stages/cluster.cpp, orderTriangles: clusters are the topmost nodes of a binned-SAH tree over
// the triangle boxes that hold at most max_triangles, and each cluster's triangles are in
// median-split order (the order the re-origin stage's cuts into halves rely on).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <vector>

#include "convert.h"
#include "stages/stages.h"

namespace ivm {
namespace {

// An n x n grid of unit quads (two triangles each) in the y = 20 plane, its corner at (x0, z0).
SourceMesh quadGrid(uint32_t n, double x0, double z0) {
    SourceMesh m;
    for (uint32_t j = 0; j <= n; ++j)
        for (uint32_t i = 0; i <= n; ++i) m.positions.insert(m.positions.end(), {x0 + i, 20.0, z0 + j});
    for (uint32_t j = 0; j < n; ++j)
        for (uint32_t i = 0; i < n; ++i) {
            const uint32_t a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
            m.indices.insert(m.indices.end(), {a, c, b, b, c, d});
        }
    return m;
}

// Far from the world origin (the grouping works relative to the mesh's centre), so that float32
// rounding of absolute coordinates would show.
TEST(Cluster, GridSplitsIntoFullRectangles) {
    // 16 x 16 quads = 512 triangles, at most 32 per cluster. A cluster's box is flat, so its SAH
    // area is its width times its depth in quads: at least 16 for 16 quads, and exactly 16 only when
    // the 32 triangles are the two halves of every quad of a 4 x 4, 2 x 8 or 1 x 16 rectangle (the
    // SAH cannot tell these apart). The SAH's even splits reach that: 16 clusters, each such a
    // rectangle; a split off the middle would leave a cluster that is not.
    const uint32_t n = 16;
    const SourceMesh mesh = quadGrid(n, 1.0e5, -3.0e5);
    PreparedMesh out;
    std::string error;
    ASSERT_TRUE(orderTriangles(mesh, std::vector<uint8_t>(mesh.triangleCount(), 0), 32, &out, &error)) << error;
    ASSERT_EQ(out.clusters.size(), 16u);
    uint32_t next = 0;
    for (const ivm_cluster& cl : out.clusters) {
        EXPECT_EQ(cl.first_triangle, next);
        EXPECT_EQ(cl.triangle_count, 32u);
        next += cl.triangle_count;
        std::set<uint32_t> triangles;
        uint32_t i_lo = n, i_hi = 0, j_lo = n, j_hi = 0;
        for (uint32_t i = cl.first_triangle; i < cl.first_triangle + cl.triangle_count; ++i) {
            const uint32_t quad = out.source_triangles[i] / 2;
            triangles.insert(out.source_triangles[i]);
            i_lo = std::min(i_lo, quad % n);
            i_hi = std::max(i_hi, quad % n);
            j_lo = std::min(j_lo, quad / n);
            j_hi = std::max(j_hi, quad / n);
        }
        EXPECT_EQ(triangles.size(), 32u);
        EXPECT_EQ((i_hi - i_lo + 1) * (j_hi - j_lo + 1), 16u)
            << "cluster at " << cl.first_triangle << " spans quads " << i_lo << ".." << i_hi << " x " << j_lo << ".." << j_hi;
    }
    EXPECT_EQ(next, mesh.triangleCount());
}

// Centroid of source triangle t (the mean of its corners' box, as the stage computes it).
void centroidOf(const SourceMesh& m, uint32_t t, double* c) {
    for (int j = 0; j < 3; ++j) {
        double lo = INFINITY, hi = -INFINITY;
        for (int k = 0; k < 3; ++k) {
            const double x = m.positions[3 * m.indices[3 * t + k] + j];
            lo = std::min(lo, x);
            hi = std::max(hi, x);
        }
        c[j] = 0.5 * lo + 0.5 * hi;
    }
}

// [b, e) of `tris` is in median-split order: halved at (e - b) / 2, some axis has every centroid of
// the first half at or below every centroid of the second, and so on in each half.
bool medianOrdered(const SourceMesh& m, const std::vector<uint32_t>& tris, size_t b, size_t e, double tolerance) {
    if (e - b <= 2) return true;
    const size_t mid = b + (e - b) / 2;
    bool separated = false;
    for (int axis = 0; axis < 3 && !separated; ++axis) {
        double first_max = -INFINITY, second_min = INFINITY, c[3];
        for (size_t i = b; i < mid; ++i) {
            centroidOf(m, tris[i], c);
            first_max = std::max(first_max, c[axis]);
        }
        for (size_t i = mid; i < e; ++i) {
            centroidOf(m, tris[i], c);
            second_min = std::min(second_min, c[axis]);
        }
        separated = first_max <= second_min + tolerance;
    }
    return separated && medianOrdered(m, tris, b, mid, tolerance) && medianOrdered(m, tris, mid, e, tolerance);
}

TEST(Cluster, EveryTriangleOnceAndMedianOrderWithinClusters) {
    // 6000 small random triangles in a 100-unit box at (5e4, 0, 0).
    SourceMesh mesh;
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> box(0, 100), small(-1, 1);
    for (uint32_t t = 0; t < 6000; ++t) {
        const double c[3] = {5.0e4 + box(rng), box(rng), box(rng)};
        for (int k = 0; k < 3; ++k) {
            for (int j = 0; j < 3; ++j) mesh.positions.push_back(c[j] + small(rng));
            mesh.indices.push_back(3 * t + k);
        }
    }
    const uint32_t max = 64;
    PreparedMesh out;
    std::string error;
    ASSERT_TRUE(orderTriangles(mesh, std::vector<uint8_t>(mesh.triangleCount(), 0), max, &out, &error)) << error;
    std::vector<uint32_t> seen = out.source_triangles;
    std::sort(seen.begin(), seen.end());
    for (uint32_t t = 0; t < seen.size(); ++t) ASSERT_EQ(seen[t], t);
    ASSERT_EQ(seen.size(), mesh.triangleCount());
    uint32_t next = 0;
    // The stage compares float32 centroids relative to the mesh's centre (|x| <= ~60 here): two that
    // differ by less than a few float32 roundings of 64 (2^-18 each) may come in either order.
    const double tolerance = 4 * std::ldexp(64.0, -24);
    for (const ivm_cluster& cl : out.clusters) {
        ASSERT_EQ(cl.first_triangle, next);
        ASSERT_GE(cl.triangle_count, 1u);
        ASSERT_LE(cl.triangle_count, max);
        next += cl.triangle_count;
        EXPECT_TRUE(medianOrdered(mesh, out.source_triangles, cl.first_triangle, cl.first_triangle + cl.triangle_count,
                                  tolerance))
            << "cluster at " << cl.first_triangle;
    }
    EXPECT_EQ(next, mesh.triangleCount());
}

TEST(Cluster, MedianSplitPathsGiveTheSameOrder) {
    // The stage orders clusters of at most 64 triangles by ranks and larger ones by key selection
    // and stable partition; both must give the same order, ties of coordinates (broken by index),
    // -0 against +0 and repeated centroids included.
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> coordinate(-3, 3);
    std::uniform_int_distribution<int> grid(-2, 2);
    for (uint32_t count = 1; count <= 64; ++count)
        for (int kind = 0; kind < 3; ++kind) {
            std::vector<float> c(3 * count);
            for (float& x : c) {
                x = kind == 0 ? coordinate(rng) : static_cast<float>(grid(rng));
                if (kind == 2 && x == 0 && (rng() & 1)) x = -0.f;
            }
            const std::vector<uint32_t> by_ranks = medianSplitOrderOf(c.data(), count, true);
            const std::vector<uint32_t> general = medianSplitOrderOf(c.data(), count, false);
            ASSERT_EQ(by_ranks, general) << count << " triangles, kind " << kind;
            std::vector<uint32_t> seen = general;
            std::sort(seen.begin(), seen.end());
            for (uint32_t i = 0; i < count; ++i) ASSERT_EQ(seen[i], i);
        }
}

TEST(Cluster, MedianSplitKeepsEachHalfInItsOrder) {
    // Four centroids on the x axis, x = 3, 1, 2, 0 for triangles 0 to 3: the split puts the two
    // smallest x first, each half in the order its triangles had (1 before 3, 0 before 2), not in
    // an arrangement a library's selection left; a range of two stays as it is.
    const float c[] = {3, 0, 0, 1, 0, 0, 2, 0, 0, 0, 0, 0};
    const std::vector<uint32_t> expected = {1, 3, 0, 2};
    EXPECT_EQ(medianSplitOrderOf(c, 4, false), expected);
    EXPECT_EQ(medianSplitOrderOf(c, 4, true), expected);
}

TEST(Cluster, LargeClustersAreInMedianOrderToo) {
    // Clusters of up to 256 triangles take the general path.
    SourceMesh mesh;
    std::mt19937 rng(12);
    std::uniform_real_distribution<double> box(0, 100), small(-1, 1);
    for (uint32_t t = 0; t < 3000; ++t) {
        const double c[3] = {box(rng), box(rng), 2e3 + box(rng)};
        for (int k = 0; k < 3; ++k) {
            for (int j = 0; j < 3; ++j) mesh.positions.push_back(c[j] + small(rng));
            mesh.indices.push_back(3 * t + k);
        }
    }
    PreparedMesh out;
    std::string error;
    ASSERT_TRUE(orderTriangles(mesh, std::vector<uint8_t>(mesh.triangleCount(), 0), 256, &out, &error)) << error;
    const double tolerance = 4 * std::ldexp(64.0, -24);
    uint32_t large = 0;
    for (const ivm_cluster& cl : out.clusters) {
        large += cl.triangle_count > 64;
        EXPECT_TRUE(medianOrdered(mesh, out.source_triangles, cl.first_triangle, cl.first_triangle + cl.triangle_count,
                                  tolerance))
            << "cluster at " << cl.first_triangle;
    }
    EXPECT_GT(large, 0u);
}

}  // namespace
}  // namespace ivm
