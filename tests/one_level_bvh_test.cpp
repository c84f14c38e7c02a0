// BVHN format 2 (format/SPEC.md 6.9.1, one tree in the mesh frame whose leaves name their cluster):
// the writer's trees follow every rule of the section, the same bytes for any thread count, and the
// tracer finds the same closest hits on them as on format 1's two levels.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "convert.h"
#include "stages/stages.h"
#include "support/random_rays.h"
#include "support/tracer_meshes.h"
#include "tracer.h"
#include "wide_bvh.h"
#include "writer.h"

namespace ivm {
namespace {

using test::BuildOptions;
using test::LoadedFile;

const double kZero[3] = {0, 0, 0};

// Every rule SPEC 6.9.1 states, checked independently of the builder on a PreparedMesh whose bvh
// is format 2 (the file as the writer writes it): header fields, breadth-first links, slot kinds,
// leaves met in ascending triangle order by the depth-first walk and inside their cluster, every
// non-degenerate triangle in a leaf, and every box holding what the section says it holds.
void expectFormat2(const PreparedMesh& m) {
    ASSERT_EQ(m.bvh_format, IVM_BVH_FORMAT_WIDE8_FLAT);
    ASSERT_FALSE(m.bvh.empty());
    ivm_bvh_header h;
    std::memcpy(&h, m.bvh.data(), sizeof h);
    const uint32_t count = static_cast<uint32_t>(m.bvh.size());
    EXPECT_EQ(h.width, IVM_BVH_WIDTH);
    EXPECT_EQ(h.cluster_refs, 0u);
    EXPECT_EQ(h.bottom_depth, 0u);
    EXPECT_EQ(h.reserved0[0] | h.reserved0[1], 0u);
    for (uint32_t r : h.reserved1) EXPECT_EQ(r, 0u);
    const uint32_t triangles = static_cast<uint32_t>(m.triangleCount());
    if (count == 1) {  // nothing to hit
        EXPECT_EQ(h.top_node_count | h.max_leaf_triangles | h.top_depth, 0u);
        for (uint32_t t = 0; t < triangles; ++t) EXPECT_TRUE(m.triangle_flags[t] & IVM_TRI_DEGENERATE);
        return;
    }
    ASSERT_EQ(h.top_node_count, count - 1);
    ASSERT_GE(h.max_leaf_triangles, 1u);
    ASSERT_LE(h.max_leaf_triangles, IVM_BVH_MAX_LEAF_TRIANGLES);
    ASSERT_LE(h.top_depth, IVM_BVH_MAX_DEPTH);

    // Breadth-first: the j-th inner link met scanning nodes and slots in order is node j + 2.
    uint32_t next_link = 2, largest_leaf = 0;
    for (uint32_t i = 1; i < count; ++i) {
        const ivm_bvh_node& n = m.bvh[i];
        bool empty_seen = false;
        uint32_t used = 0;
        for (uint32_t s = 0; s < IVM_BVH_WIDTH; ++s) {
            if (n.child[s] == IVM_BVH_EMPTY) {
                empty_seen = true;
                EXPECT_EQ(n.meta[s], 0u) << "node " << i << " slot " << s;
                for (int k = 0; k < 3; ++k) {
                    EXPECT_EQ(n.bounds_lo[k][s], 0.0f);
                    EXPECT_EQ(n.bounds_hi[k][s], 0.0f);
                    EXPECT_FALSE(std::signbit(n.bounds_lo[k][s]) || std::signbit(n.bounds_hi[k][s]));
                }
                continue;
            }
            ASSERT_FALSE(empty_seen) << "node " << i << ": a used slot after an empty one";
            ++used;
            for (int k = 0; k < 3; ++k) {
                ASSERT_TRUE(std::isfinite(n.bounds_lo[k][s]) && std::isfinite(n.bounds_hi[k][s]));
                ASSERT_LE(n.bounds_lo[k][s], n.bounds_hi[k][s]);
            }
            if (n.meta[s] == IVM_BVH_META_INNER) {
                ASSERT_EQ(n.child[s], next_link) << "node " << i << " slot " << s;
                ++next_link;
                const ivm_bvh_node& c = m.bvh[n.child[s]];
                for (uint32_t cs = 0; cs < IVM_BVH_WIDTH && c.child[cs] != IVM_BVH_EMPTY; ++cs)
                    for (int k = 0; k < 3; ++k) {
                        EXPECT_LE(n.bounds_lo[k][s], c.bounds_lo[k][cs]);
                        EXPECT_GE(n.bounds_hi[k][s], c.bounds_hi[k][cs]);
                    }
                continue;
            }
            ASSERT_TRUE(n.meta[s] & IVM_BVH_META_LEAF) << "node " << i << " slot " << s << " meta " << n.meta[s];
            const uint32_t leaf_n = (n.meta[s] & IVM_BVH_LEAF_COUNT_MASK) + 1;
            const uint32_t c = (n.meta[s] & ~IVM_BVH_META_LEAF) >> IVM_BVH_LEAF_CLUSTER_SHIFT;
            ASSERT_LT(c, m.clusters.size());
            largest_leaf = std::max(largest_leaf, leaf_n);
            // The leaf box holds origin_c + VPOS (float64) of every vertex of its non-degenerate triangles.
            for (uint32_t t = n.child[s]; t < n.child[s] + leaf_n; ++t) {
                if (m.triangle_flags[t] & IVM_TRI_DEGENERATE) continue;
                for (int v = 0; v < 3; ++v) {
                    const float* p = &m.positions[3ull * m.indices[3ull * t + v]];
                    for (int k = 0; k < 3; ++k) {
                        const double x = m.clusters[c].origin[k] + double(p[k]);
                        ASSERT_LE(double(n.bounds_lo[k][s]), x) << "triangle " << t;
                        ASSERT_GE(double(n.bounds_hi[k][s]), x) << "triangle " << t;
                    }
                }
            }
        }
        ASSERT_GE(used, 1u) << "node " << i;
    }
    EXPECT_EQ(next_link, count) << "nodes left over after the last linked one";
    EXPECT_EQ(h.max_leaf_triangles, largest_leaf);
    for (uint32_t s = 0; s < IVM_BVH_WIDTH && m.bvh[1].child[s] != IVM_BVH_EMPTY; ++s)
        for (int k = 0; k < 3; ++k) {
            EXPECT_LE(h.bounds_lo[k], m.bvh[1].bounds_lo[k][s]);
            EXPECT_GE(h.bounds_hi[k], m.bvh[1].bounds_hi[k][s]);
        }

    // The depth-first walk, slots in slot order: leaves ascending, each inside its cluster, and every
    // triangle no leaf holds degenerate. Also the depth.
    std::vector<uint8_t> covered(triangles, 0);
    uint32_t next_triangle = 0, depth = 0;
    bool ok = true;
    auto walk = [&](auto&& self, uint32_t node, uint32_t level) -> void {
        depth = std::max(depth, level);
        const ivm_bvh_node& n = m.bvh[node];
        for (uint32_t s = 0; ok && s < IVM_BVH_WIDTH && n.child[s] != IVM_BVH_EMPTY; ++s) {
            if (n.meta[s] == IVM_BVH_META_INNER) {
                self(self, n.child[s], level + 1);
                continue;
            }
            const uint32_t first = n.child[s];
            const uint32_t leaf_n = (n.meta[s] & IVM_BVH_LEAF_COUNT_MASK) + 1;
            const ivm_cluster& cl = m.clusters[(n.meta[s] & ~IVM_BVH_META_LEAF) >> IVM_BVH_LEAF_CLUSTER_SHIFT];
            ok = first >= next_triangle && first >= cl.first_triangle &&
                 first + leaf_n <= cl.first_triangle + cl.triangle_count;
            EXPECT_GE(first, next_triangle) << "a leaf starts before the previous one ended";
            EXPECT_GE(first, cl.first_triangle) << "a leaf leaves its cluster";
            EXPECT_LE(first + leaf_n, cl.first_triangle + cl.triangle_count) << "a leaf leaves its cluster";
            for (uint32_t t = first; ok && t < first + leaf_n; ++t) covered[t] = 1;
            next_triangle = first + leaf_n;
        }
    };
    walk(walk, 1, 1);
    ASSERT_TRUE(ok);
    EXPECT_EQ(depth, h.top_depth);
    for (uint32_t t = 0; t < triangles; ++t)
        if (!covered[t]) ASSERT_TRUE(m.triangle_flags[t] & IVM_TRI_DEGENERATE) << "triangle " << t << " is in no leaf";
}

// A generated mesh with its stored BVHN built as the converter's BVH stage builds it.
PreparedMesh withStoredBvh(const std::vector<test::Triangle>& tris, const BuildOptions& opt, uint32_t bvh_format) {
    PreparedMesh m = test::buildMesh(tris, opt);
    ConvertSettings settings;
    settings.bvh_format = bvh_format;
    buildStoredBvh(settings, &m);
    return m;
}

struct Generated {
    const char* name;
    std::vector<test::Triangle> tris;
    BuildOptions opt;
};

std::vector<Generated> generatedMeshes() {
    std::vector<Generated> out;
    out.push_back({"sphere", test::icosphere(4, kZero, 1.0), BuildOptions{}});
    const double c[3] = {0.25, -0.5, 2.0};
    Generated cube{"cube with degenerates, clusters of 50", test::tessellatedCube(12, c, 0.75), BuildOptions{}};
    test::insertDegenerates(&cube.tris, 7);
    cube.opt.cluster_triangles = 50;
    out.push_back(cube);
    Generated far{"far sphere, IVM9, clusters of 16", test::icosphere(3, kZero, 3.0), BuildOptions{}};
    far.opt.translation[0] = 4e5;
    far.opt.translation[1] = 120;
    far.opt.translation[2] = -6e5;
    far.opt.cluster_triangles = 16;
    far.opt.record_format = IVM_RECORD_IVM9;
    out.push_back(far);
    Generated one{"one triangle", {test::Triangle{0, 0, 0, 1, 0, 0, 0, 1, 0}}, BuildOptions{}};
    out.push_back(one);
    return out;
}

TEST(OneLevelBvh, GeneratedMeshesFollowEveryRuleOfTheFormat) {
    for (const Generated& g : generatedMeshes()) {
        SCOPED_TRACE(g.name);
        const PreparedMesh m = withStoredBvh(g.tris, g.opt, IVM_BVH_FORMAT_WIDE8_FLAT);
        expectFormat2(m);
        // The same triangles as format 1 orders them, cluster by cluster (a permutation within each).
        const PreparedMesh two = withStoredBvh(g.tris, g.opt, IVM_BVH_FORMAT_WIDE8);
        EXPECT_EQ(two.bvh_format, IVM_BVH_FORMAT_WIDE8);
        EXPECT_EQ(m.triangleCount(), two.triangleCount());
        std::vector<uint32_t> a = m.source_triangles, b = two.source_triangles;
        std::sort(a.begin(), a.end());
        std::sort(b.begin(), b.end());
        EXPECT_EQ(a, b);
    }
}

// Format 2's collapse is planned by cost: of all ways to cut a binary tree into 8-wide nodes (each
// wide node's slots a cut of its binary node's subtree, 2 to 8 of them, left to right), it takes one
// whose wide nodes have the least total surface, the SAH's expected node visits (the leaves are one
// slot each in every collapse). Checked against an exhaustive enumeration of every cut, in float64,
// on small random trees; the plan sums in float32, so it may lose a near tie by float32 rounding:
// 1e-5 relative (about 80 float32 roundings of a sum, far more than 16 leaves' sums take).
double halfAreaOf(const Box& b) {
    const double x = double(b.hi[0]) - b.lo[0], y = double(b.hi[1]) - b.lo[1], z = double(b.hi[2]) - b.lo[2];
    return x * y + y * z + z * x;
}

TEST(OneLevelBvh, CollapseHasTheLeastNodeSurfaceOfAllCollapses) {
    std::mt19937 rng(17);
    std::uniform_real_distribution<float> at(0.0f, 10.0f), size(0.01f, 3.0f);
    size_t planned_better_than_greedy = 0;
    for (int trial = 0; trial < 40; ++trial) {
        SCOPED_TRACE(trial);
        std::vector<Box> boxes(4 + trial % 13);
        for (Box& b : boxes)
            for (int k = 0; k < 3; ++k) {
                b.lo[k] = at(rng);
                b.hi[k] = b.lo[k] + size(rng);
            }
        BvhSettings settings;
        settings.max_leaf_size = 1;
        const BvhBuild bin = buildBvh(boxes, settings);
        const std::vector<WideNodeSlots> wide = collapseByCost(bin);

        // Every cut of each subtree (lists of binary nodes, left to right, at most 8), and the least
        // total surface of the wide nodes below and at n when n is a wide node.
        const size_t count = bin.nodes.size();
        std::vector<std::vector<std::vector<uint32_t>>> cuts(count);
        std::vector<double> least(count, 0);
        for (size_t n = count; n-- > 0;) {
            cuts[n].push_back({static_cast<uint32_t>(n)});
            if (bin.nodes[n].isLeaf()) continue;
            double best = INFINITY;
            for (const auto& a : cuts[n + 1])
                for (const auto& b : cuts[bin.nodes[n].first_or_second]) {
                    if (a.size() + b.size() > IVM_BVH_WIDTH) continue;
                    std::vector<uint32_t> cut = a;
                    cut.insert(cut.end(), b.begin(), b.end());
                    double sum = 0;
                    for (const uint32_t s : cut) sum += bin.nodes[s].isLeaf() ? 0.0 : least[s];
                    best = std::min(best, sum);
                    cuts[n].push_back(cut);
                }
            least[n] = halfAreaOf(bin.nodes[n].box) + best;
        }

        // The plan's collapse: a tree of wide nodes whose slots are cuts, reaching every binary leaf
        // once, in the binary tree's leaf order; and its surface.
        ASSERT_FALSE(wide.empty());
        EXPECT_EQ(wide[0].node, 0u);
        double surface = 0;
        std::vector<uint32_t> leaf_order;
        std::vector<size_t> wide_of(count, SIZE_MAX);
        for (size_t i = 0; i < wide.size(); ++i) wide_of[wide[i].node] = i;
        auto walk = [&](auto&& self, size_t i) -> void {
            const WideNodeSlots& w = wide[i];
            ASSERT_GE(w.slots.size(), 2u);
            ASSERT_LE(w.slots.size(), size_t{IVM_BVH_WIDTH});
            ASSERT_TRUE(std::find(cuts[w.node].begin() + 1, cuts[w.node].end(), w.slots) != cuts[w.node].end())
                << "the slots are not a cut of the node's subtree";
            surface += halfAreaOf(bin.nodes[w.node].box);
            for (const uint32_t s : w.slots) {
                if (bin.nodes[s].isLeaf()) {
                    leaf_order.push_back(s);
                } else {
                    ASSERT_NE(wide_of[s], SIZE_MAX);
                    self(self, wide_of[s]);
                }
            }
        };
        walk(walk, 0);
        std::vector<uint32_t> binary_leaves;
        for (uint32_t n = 0; n < count; ++n)
            if (bin.nodes[n].isLeaf()) binary_leaves.push_back(n);  // depth-first order is leaf order
        EXPECT_EQ(leaf_order, binary_leaves);
        EXPECT_LE(surface, least[0] * (1 + 1e-5));
        EXPECT_GE(surface, least[0] * (1 - 1e-12));

        // The greedy rule the plan replaced, opening the largest inner slot while there is room: never
        // cheaper, and dearer on some trees (else the plan would be pointless).
        double greedy = 0;
        std::vector<uint32_t> queue{0};
        for (size_t q = 0; q < queue.size(); ++q) {
            greedy += halfAreaOf(bin.nodes[queue[q]].box);
            std::vector<uint32_t> slots{queue[q] + 1, bin.nodes[queue[q]].first_or_second};
            while (slots.size() < IVM_BVH_WIDTH) {
                int open = -1;
                for (size_t s = 0; s < slots.size(); ++s)
                    if (!bin.nodes[slots[s]].isLeaf() &&
                        (open < 0 || halfAreaOf(bin.nodes[slots[s]].box) > halfAreaOf(bin.nodes[slots[open]].box)))
                        open = static_cast<int>(s);
                if (open < 0) break;
                const uint32_t o = slots[open];
                slots[open] = o + 1;
                slots.insert(slots.begin() + open + 1, bin.nodes[o].first_or_second);
            }
            for (const uint32_t s : slots)
                if (!bin.nodes[s].isLeaf()) queue.push_back(s);
        }
        EXPECT_LE(surface, greedy * (1 + 1e-5));
        planned_better_than_greedy += surface < greedy * (1 - 1e-6);
    }
    EXPECT_GT(planned_better_than_greedy, 0u);
}

TEST(OneLevelBvh, AllDegenerateMeshHasAnEmptyTree) {
    std::vector<test::Triangle> tris = {test::Triangle{0, 0, 0, 1, 0, 0, 2, 0, 0}, test::Triangle{0, 0, 0, 0, 0, 0, 0, 1, 0}};
    const PreparedMesh m = withStoredBvh(tris, BuildOptions{}, IVM_BVH_FORMAT_WIDE8_FLAT);
    ASSERT_EQ(m.bvh.size(), 1u);
    expectFormat2(m);
}

TEST(OneLevelBvh, SameBytesForAnyThreadCount) {
    auto tris = test::icosphere(5, kZero, 1.0);  // 20480 triangles, 320 clusters
    PreparedMesh m = test::buildMesh(tris, BuildOptions{});
    WideBvhSettings one, two;
    one.layout = two.layout = BvhLayout::kOneLevel;
    one.threads = 1;
    two.threads = 2;
    BvhInput in;
    in.cluster_count = static_cast<uint32_t>(m.clusters.size());
    in.triangle_count = static_cast<uint32_t>(m.triangleCount());
    in.clusters = m.clusters.data();
    in.indices = m.indices.data();
    in.positions = m.positions.data();
    in.triangle_flags = m.triangle_flags.data();
    const WideBvh a = buildWideBvh(in, one), b = buildWideBvh(in, two);
    ASSERT_EQ(a.elements.size(), b.elements.size());
    EXPECT_EQ(std::memcmp(a.elements.data(), b.elements.data(), a.elements.size() * sizeof(ivm_bvh_node)), 0);
    EXPECT_EQ(a.triangle_order, b.triangle_order);
    EXPECT_EQ(a.cluster_order, b.cluster_order);
}

// The converter with --bvh one-level: a format 2 BVHN following every rule, in a 1.2 file.
TEST(OneLevelBvh, ConverterWritesFormat2InAVersion12File) {
    const std::string path = std::string(IVM_SOURCE_DIR) + "/samples/knot.obj";
    SourceMesh source;
    std::string error;
    ASSERT_TRUE(importMesh(path, &source, &error)) << error;
    ConvertSettings settings;
    settings.bvh_format = IVM_BVH_FORMAT_WIDE8_FLAT;
    PreparedMesh m;
    ConvertStats stats;
    ASSERT_TRUE(prepareMesh(source, settings, &m, &stats, &error)) << error;
    expectFormat2(m);
    const std::vector<uint8_t> bytes = serializeIvm(m, &error);
    ASSERT_FALSE(bytes.empty()) << error;
    uint16_t minor;
    std::memcpy(&minor, &bytes[10], 2);
    EXPECT_EQ(minor, 2u);
    uint32_t sections;
    std::memcpy(&sections, &bytes[32], 4);
    bool found = false;
    for (uint32_t i = 0; i < sections; ++i) {
        uint32_t type, format;
        std::memcpy(&type, &bytes[IVM_HEADER_SIZE + i * IVM_SECTION_ENTRY_SIZE], 4);
        std::memcpy(&format, &bytes[IVM_HEADER_SIZE + i * IVM_SECTION_ENTRY_SIZE + 36], 4);
        if (type != IVM_SECTION_BVHN) continue;
        found = true;
        EXPECT_EQ(format, IVM_BVH_FORMAT_WIDE8_FLAT);
    }
    EXPECT_TRUE(found);
}

// The same rays through a format 1 and a format 2 tracer on one file: the same hit or miss with the
// same t, bit for bit (a hit's t is t0 + t_local in its cluster's frame, the same operations in both),
// and the same triangle except where two triangles give that same t (an edge or a vertex both share),
// where the traversal order picks. Any-hit queries give the same answer.
struct Comparison {
    size_t rays = 0, hits = 0, other_triangle_same_t = 0;
    TraceCounters two, one;
};

Comparison compareLayouts(const Tracer& two, const Tracer& one, const std::vector<Ray>& rays) {
    Comparison c;
    for (size_t i = 0; i < rays.size(); ++i) {
        ++c.rays;
        const Hit a = two.intersect(rays[i], &c.two), b = one.intersect(rays[i], &c.one);
        EXPECT_EQ(a.valid(), b.valid()) << "ray " << i;
        if (!a.valid() || !b.valid()) continue;
        ++c.hits;
        EXPECT_EQ(std::memcmp(&a.t, &b.t, sizeof a.t), 0) << "ray " << i << ": t " << a.t << " vs " << b.t;
        if (a.triangle != b.triangle) ++c.other_triangle_same_t;
        EXPECT_EQ(two.occluded(rays[i]), one.occluded(rays[i])) << "ray " << i;
    }
    return c;
}

void printComparison(const std::string& name, const Comparison& c) {
    const double n = c.rays ? double(c.rays) : 1;
    std::printf("[ one-level %s ] %zu rays, %zu hits, %zu on another triangle at the same t; per ray nodes / cluster "
                "entries / tests: two-level %.2f / %.2f / %.2f, one-level %.2f / %.2f / %.2f\n",
                name.c_str(), c.rays, c.hits, c.other_triangle_same_t, c.two.node_visits / n, c.two.cluster_visits / n,
                c.two.triangle_tests / n, c.one.node_visits / n, c.one.cluster_visits / n, c.one.triangle_tests / n);
}

TEST(OneLevelBvh, TracerFindsTheSameHitsAsTwoLevelOnGeneratedMeshes) {
    for (const Generated& g : generatedMeshes()) {
        SCOPED_TRACE(g.name);
        LoadedFile lf;
        ASSERT_TRUE(test::load(test::buildMesh(g.tris, g.opt), &lf));
        Tracer::Settings s1, s2;
        s1.build_one_level = false;
        s2.build_one_level = true;
        const Tracer two(lf.file, s1), one(lf.file, s2);
        EXPECT_EQ(one.bottomNodeCount(), 0u);
        double lo[3], hi[3], c[3], radius = 0;
        ASSERT_TRUE(two.worldBounds(lo, hi));
        test::boxSphere(lo, hi, c, &radius);
        radius = std::max(radius, 1e-3);
        std::vector<Ray> rays = test::randomRays(c, radius, 5000, 11);
        const std::vector<Ray> aimed = test::raysAtTriangles(lf.file, c, radius, 5000, 12);
        rays.insert(rays.end(), aimed.begin(), aimed.end());
        const Comparison cmp = compareLayouts(two, one, rays);
        printComparison(g.name, cmp);
        EXPECT_GT(cmp.hits, rays.size() / 3);
        // Ties need an exactly equal t from two triangles: edge and vertex hits of aimed rays, rare.
        EXPECT_LE(cmp.other_triangle_same_t, cmp.hits / 100);
    }
}

// The converter's two files of one mesh, each traced on its stored BVHN (fully validated by the
// loader, IVM_CHECK_ALL): the same t bits, the same source triangle but for exact-t ties.
void storedFormatsAgree(const std::string& path, size_t ray_count) {
    SourceMesh source;
    std::string error;
    ASSERT_TRUE(importMesh(path, &source, &error)) << error;
    LoadedFile files[2];
    for (int f = 0; f < 2; ++f) {
        ConvertSettings settings;
        settings.bvh_format = f ? IVM_BVH_FORMAT_WIDE8_FLAT : IVM_BVH_FORMAT_WIDE8;
        PreparedMesh m;
        ConvertStats stats;
        ASSERT_TRUE(prepareMesh(source, settings, &m, &stats, &error)) << error;
        ASSERT_TRUE(test::load(m, &files[f]));
        ASSERT_EQ(files[f].file.bvh_format, settings.bvh_format);
    }
    const Tracer two(files[0].file), one(files[1].file);
    ASSERT_TRUE(two.usesFileBvh());
    ASSERT_TRUE(one.usesFileBvh());
    EXPECT_EQ(one.bottomNodeCount(), 0u);
    double lo[3], hi[3], c[3], radius = 0;
    ASSERT_TRUE(two.worldBounds(lo, hi));
    test::boxSphere(lo, hi, c, &radius);
    std::vector<Ray> rays = test::randomRays(c, radius, ray_count, 41);
    const std::vector<Ray> aimed = test::raysAtTriangles(files[0].file, c, radius, ray_count, 42);
    rays.insert(rays.end(), aimed.begin(), aimed.end());
    Comparison cmp;
    for (size_t i = 0; i < rays.size(); ++i) {
        ++cmp.rays;
        const Hit a = two.intersect(rays[i], &cmp.two), b = one.intersect(rays[i], &cmp.one);
        ASSERT_EQ(a.valid(), b.valid()) << "ray " << i;
        if (!a.valid()) continue;
        ++cmp.hits;
        ASSERT_EQ(std::memcmp(&a.t, &b.t, sizeof a.t), 0) << "ray " << i << ": t " << a.t << " vs " << b.t;
        if (a.source_triangle != b.source_triangle) ++cmp.other_triangle_same_t;
        ASSERT_EQ(two.occluded(rays[i]), one.occluded(rays[i])) << "ray " << i;
    }
    printComparison(path.substr(path.find_last_of('/') + 1) + " stored", cmp);
    EXPECT_GT(cmp.hits, rays.size() / 3);
    EXPECT_LE(cmp.other_triangle_same_t, cmp.hits / 100);
}

TEST(OneLevelBvh, StoredFormat2TracesAsFormat1OnTheKnot) {
    storedFormatsAgree(std::string(IVM_SOURCE_DIR) + "/samples/knot.obj", 10000);
}

TEST(OneLevelBvh, StoredFormat2TracesAsFormat1On2CylinderEngine) {
    const std::string path = std::string(IVM_SHARED_MESHES_DIR) + "/gltf/2CylinderEngine.glb";
    if (!std::ifstream(path)) GTEST_SKIP() << "no " << path;
    storedFormatsAgree(path, 10000);
}

// A corpus mesh through the converter (format 1 stored) against format 2 built at load from the same
// file. Skipped when the shared meshes are not there.
TEST(OneLevelBvh, TracerFindsTheSameHitsAsTwoLevelOnTheBunny) {
    const std::string path = std::string(IVM_SHARED_MESHES_DIR) + "/scan/bun_zipper.ply";
    if (!std::ifstream(path)) GTEST_SKIP() << "no " << path;
    SourceMesh source;
    std::string error;
    ASSERT_TRUE(importMesh(path, &source, &error)) << error;
    PreparedMesh m;
    ConvertStats stats;
    ConvertSettings two_level;
    two_level.bvh_format = IVM_BVH_FORMAT_WIDE8;
    ASSERT_TRUE(prepareMesh(source, two_level, &m, &stats, &error)) << error;
    LoadedFile lf;
    ASSERT_TRUE(test::load(m, &lf));
    Tracer::Settings s2;
    s2.use_file_bvh = false;
    s2.build_one_level = true;
    const Tracer two(lf.file), one(lf.file, s2);
    ASSERT_TRUE(two.usesFileBvh());
    double lo[3], hi[3], c[3], radius = 0;
    ASSERT_TRUE(two.worldBounds(lo, hi));
    test::boxSphere(lo, hi, c, &radius);
    std::vector<Ray> rays = test::randomRays(c, radius, 10000, 21);
    const std::vector<Ray> aimed = test::raysAtTriangles(lf.file, c, radius, 10000, 22);
    rays.insert(rays.end(), aimed.begin(), aimed.end());
    const Comparison cmp = compareLayouts(two, one, rays);
    printComparison("bunny", cmp);
    EXPECT_GT(cmp.hits, rays.size() / 3);
    EXPECT_LE(cmp.other_triangle_same_t, cmp.hits / 100);
}

}  // namespace
}  // namespace ivm
