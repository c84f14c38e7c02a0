// reorigin.cpp and exact_check.cpp: planes through the origin in both modes, the exact predicate,
// forced retries, and conditioning of tiny triangles far from the world origin.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "convert.h"
#include "stages/stages.h"
#include "writer.h"

namespace {

// n triangles whose planes all contain the z axis (so all pass through the world origin), plus
// the 12 triangles of a cube centred on the origin (planes x, y, z = +-1, not through it).
ivm::SourceMesh planesThroughOrigin(int n) {
    ivm::SourceMesh m;
    m.positions = {0, 0, -1, 0, 0, 1};
    for (int k = 0; k < n; ++k) {
        const double a = 2 * M_PI * k / n;
        m.positions.insert(m.positions.end(), {2 * std::cos(a), 2 * std::sin(a), 0.25});
        m.indices.insert(m.indices.end(), {0, 1, static_cast<uint32_t>(2 + k)});
    }
    const uint32_t base = static_cast<uint32_t>(m.vertexCount());
    for (int i = 0; i < 8; ++i)
        m.positions.insert(m.positions.end(), {i & 1 ? 1.0 : -1.0, i & 2 ? 1.0 : -1.0, i & 4 ? 1.0 : -1.0});
    const uint32_t quads[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
    for (const auto& q : quads) {
        m.indices.insert(m.indices.end(), {base + q[0], base + q[1], base + q[2]});
        m.indices.insert(m.indices.end(), {base + q[0], base + q[2], base + q[3]});
    }
    return m;
}

ivm::SourceMesh farTorus(double size, double distance) {
    ivm::SourceMesh m;
    const int n = 48, k = 24;
    const double R = 8 * size, r = 3 * size;
    const double c[3] = {distance / std::sqrt(3.0), -distance / std::sqrt(3.0), distance / std::sqrt(3.0)};
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < k; ++j) {
            const double u = 2 * M_PI * i / n, v = 2 * M_PI * j / k;
            m.positions.insert(m.positions.end(), {c[0] + (R + r * std::cos(v)) * std::cos(u),
                                                   c[1] + (R + r * std::cos(v)) * std::sin(u), c[2] + r * std::sin(v)});
        }
    const auto at = [&](int i, int j) { return static_cast<uint32_t>(((i + n) % n) * k + (j + k) % k); };
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < k; ++j) {
            m.indices.insert(m.indices.end(), {at(i, j), at(i + 1, j), at(i + 1, j + 1)});
            m.indices.insert(m.indices.end(), {at(i, j), at(i + 1, j + 1), at(i, j + 1)});
        }
    return m;
}

// The proof, re-done here on the finished mesh: no non-degenerate stored triangle has a plane
// through its cluster's origin, and none is exactly collinear.
void expectProofHolds(const ivm::PreparedMesh& p) {
    for (size_t i = 0; i < p.triangleCount(); ++i) {
        if (p.triangle_flags[i] & IVM_TRI_DEGENERATE) continue;
        const float* a = &p.positions[3ull * p.indices[3 * i]];
        const float* b = &p.positions[3ull * p.indices[3 * i + 1]];
        const float* c = &p.positions[3ull * p.indices[3 * i + 2]];
        EXPECT_FALSE(ivm::exactlyCollinear(a, b, c)) << i;
        EXPECT_FALSE(ivm::planeThroughOrigin(a, b, c)) << i;
    }
}

void expectValid(const ivm::PreparedMesh& p) {
    std::string error;
    const std::vector<uint8_t> bytes = ivm::serializeIvm(p, &error);
    ASSERT_FALSE(bytes.empty()) << error;
    ivm_file file;
    ASSERT_EQ(ivm_parse(bytes.data(), bytes.size(), &file, nullptr), IVM_OK);
    ASSERT_EQ(ivm_validate(&file, IVM_CHECK_ALL, nullptr), IVM_OK);
}

}  // namespace

TEST(ExactPredicate, PlaneThroughOriginAndCollinear) {
    const float a[3] = {1, 0, 0}, b[3] = {0, 1, 0}, c[3] = {-1, -1, 0};
    EXPECT_TRUE(ivm::planeThroughOrigin(a, b, c));
    const float d[3] = {-1, -1, std::ldexp(1.0f, -100)};  // off the plane by 2^-100: not through
    EXPECT_FALSE(ivm::planeThroughOrigin(a, b, d));
    const float e[3] = {1, 0, 1}, f[3] = {0, 1, 1}, g[3] = {0, 0, 1};
    EXPECT_FALSE(ivm::planeThroughOrigin(e, f, g));
    const float p[3] = {0.1f, 0.2f, 0.3f}, q[3] = {0.2f, 0.4f, 0.6f}, r[3] = {0.4f, 0.8f, 1.2f};
    // 0.1f, 0.2f, 0.4f are exact multiples of each other in float32 (same mantissa): collinear.
    EXPECT_TRUE(ivm::exactlyCollinear(p, q, r));
    EXPECT_FALSE(ivm::exactlyCollinear(a, b, c));
}

// The static filters may only ever say "certain" where CGAL agrees, and must say "not known" on
// the exact cases: planes exactly through the origin and exactly collinear corners (small integer
// coordinates, so that d = a + b and d = a + 2 (b - a) are exact in float32), near misses one ulp
// off them, and random triangles over magnitudes 2^-60 .. 2^60 (the filters' error bounds are
// relative, so scale must not matter). A fixed seed: the same cases every run.
TEST(ExactPredicate, StaticFiltersNeverContradictCgal) {
    uint64_t state = 0x9E3779B97F4A7C15ull;
    const auto next = [&]() {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        return static_cast<uint32_t>(state >> 33);
    };
    const auto small = [&]() { return static_cast<float>(static_cast<int>(next() % 2001) - 1000); };
    int certain_off = 0, certain_not_collinear = 0, coplanar = 0, collinear = 0;
    for (int i = 0; i < 20000; ++i) {
        float a[3], b[3], d[3];
        const int kind = i % 4;
        const float scale = std::ldexp(1.0f, static_cast<int>(next() % 121) - 60);
        for (int j = 0; j < 3; ++j) {
            a[j] = small() * scale;
            b[j] = small() * scale;
            if (kind == 0) d[j] = a[j] + b[j];                    // plane through the origin
            else if (kind == 1) d[j] = a[j] + 2 * (b[j] - a[j]);  // collinear
            else d[j] = small() * scale;                          // general
        }
        if (kind < 2 && (next() & 1)) {  // a near miss: one coordinate one ulp up
            const uint32_t j = next() % 3;
            d[j] = std::nextafter(d[j], HUGE_VALF);
        }
        const bool through = ivm::planeThroughOrigin(a, b, d), flat = ivm::exactlyCollinear(a, b, d);
        coplanar += through;
        collinear += flat;
        if (ivm::certainlyOffOrigin(a, b, d)) {  // det != 0: a plane, and it misses the origin
            ++certain_off;
            EXPECT_FALSE(through) << i;
            EXPECT_FALSE(flat) << i;
        }
        if (ivm::certainlyNotCollinear(a, b, d)) {
            ++certain_not_collinear;
            EXPECT_FALSE(flat) << i;
        }
    }
    // The exact cases were exercised: by construction about 2500 each (5000 of each kind, half of
    // them moved off by an ulp; binomial sd ~35, so 2000 is far below any seed's count).
    EXPECT_GT(coplanar, 2000);
    EXPECT_GT(collinear, 2000);
    // And the filters decide nearly every other case themselves (else they would save nothing):
    // measured 14909 of 14913 planes off the origin and all 17485 non-collinear triples with this
    // seed; 99 % leaves a margin.
    const int off = 20000 - coplanar - collinear, spanning = 20000 - collinear;
    EXPECT_GE(certain_off, 0.99 * off);
    EXPECT_GE(certain_not_collinear, 0.99 * spanning);
}

TEST(Reorigin, PlanesThroughWorldOriginBothModes) {
    const ivm::SourceMesh mesh = planesThroughOrigin(36);
    for (ivm::OriginMode mode : {ivm::OriginMode::kLocal, ivm::OriginMode::kGlobal}) {
        ivm::ConvertSettings s;
        s.origin = mode;
        ivm::PreparedMesh p;
        ivm::ConvertStats st;
        std::string error;
        ASSERT_TRUE(ivm::prepareMesh(mesh, s, &p, &st, &error)) << error;
        EXPECT_EQ(st.degenerate, 0u);
        expectProofHolds(p);
        expectValid(p);
    }
}

TEST(Reorigin, ExactCheckMovesAClusterOriginOffAPlane) {
    const ivm::SourceMesh mesh = farTorus(1.0, 100.0);
    ivm::ConvertSettings s;
    ivm::PreparedMesh p;
    ivm::ConvertStats st;
    std::string error;
    ASSERT_TRUE(ivm::prepareMesh(mesh, s, &p, &st, &error)) << error;
    EXPECT_EQ(st.origin_retries, 0u);
    // Put cluster 3's origin exactly on a corner of its first triangle: that corner is stored as
    // (0,0,0), so the triangle's plane passes through the origin; the check must notice and move it.
    ivm_cluster& cl = p.clusters[3];
    const uint32_t v = p.indices[3ull * cl.first_triangle];
    for (int j = 0; j < 3; ++j) cl.origin[j] = mesh.positions[3ull * p.source_vertices[v] + j] - p.frame.translation[j];
    ivm::storeAllLocalPositions(mesh, &p);
    ASSERT_EQ(p.positions[3ull * v], 0.f);
    ASSERT_TRUE(ivm::planeThroughOrigin(&p.positions[3ull * p.indices[3ull * cl.first_triangle]],
                                        &p.positions[3ull * p.indices[3ull * cl.first_triangle + 1]],
                                        &p.positions[3ull * p.indices[3ull * cl.first_triangle + 2]]));
    ivm::ConvertStats st2;
    ASSERT_TRUE(ivm::exactCheck(mesh, s, &p, &st2, &error)) << error;
    EXPECT_GE(st2.origin_retries, 1u);
    expectProofHolds(p);
    ivm::computeIvms(&p, &st2);
    ivm::buildStoredBvh(s, &p);  // the BVH stage runs last, on the moved positions
    expectValid(p);
}

TEST(Reorigin, ExactCheckMovesTheGlobalOrigin) {
    const ivm::SourceMesh mesh = farTorus(1.0, 100.0);
    ivm::ConvertSettings s;
    s.origin = ivm::OriginMode::kGlobal;
    ivm::PreparedMesh p;
    ivm::ConvertStats st;
    std::string error;
    ASSERT_TRUE(ivm::prepareMesh(mesh, s, &p, &st, &error)) << error;
    for (int j = 0; j < 3; ++j) p.frame.translation[j] = mesh.positions[j];  // on vertex 0: its planes hit the origin
    ivm::storeAllLocalPositions(mesh, &p);
    ivm::ConvertStats st2;
    ASSERT_TRUE(ivm::exactCheck(mesh, s, &p, &st2, &error)) << error;
    EXPECT_GE(st2.origin_retries, 1u);
    expectProofHolds(p);
}

// Tiny triangles far away: local mode keeps every error bound below 1e-5 whatever the distance
// ratio R/s; global mode (one origin near the mesh centre) is shown for contrast only.
TEST(Reorigin, TinyTrianglesFarAwayStayWellConditioned) {
    for (double ratio : {1e5, 1e6, 1e7}) {
        const double size = 1e-3;
        const ivm::SourceMesh mesh = farTorus(size, ratio * size);
        ivm::ConvertSettings s;
        ivm::PreparedMesh p;
        ivm::ConvertStats st;
        std::string error;
        ASSERT_TRUE(ivm::prepareMesh(mesh, s, &p, &st, &error)) << error;
        EXPECT_EQ(st.degenerate, 0u) << ratio;
        EXPECT_LT(st.error_bound_max, 1e-5) << "R/s = " << ratio;
        EXPECT_EQ(st.ill_conditioned, 0u) << ratio;
        for (float b : p.error_bounds) EXPECT_LT(b, 1e-5f);
        expectProofHolds(p);
        expectValid(p);
        RecordProperty("max_bound_" + std::to_string(static_cast<int>(std::log10(ratio))), std::to_string(st.error_bound_max));
    }
}

// Local mode's frame translation is the box centre rounded to float32 (reorigin.cpp): a number a
// float32 holds exactly. The centres here (1e4 / sqrt 3 and the like) are not float32 numbers, so a
// dropped rounding (GCC 12.2 -O3 was seen dropping in-place double -> float -> double roundings in
// loops) fails this. Checked through a volatile float, so the check's own rounding cannot be dropped.
TEST(Reorigin, LocalTranslationIsAFloat32) {
    size_t not_float_centres = 0;
    for (double ratio : {1e5, 1e6, 1e7}) {
        const double size = 1e-3;
        const ivm::SourceMesh mesh = farTorus(size, ratio * size);
        ivm::PreparedMesh p;
        ivm::ConvertStats st;
        std::string error;
        ASSERT_TRUE(ivm::prepareMesh(mesh, ivm::ConvertSettings(), &p, &st, &error)) << error;
        ASSERT_EQ(p.frame.origin_mode, IVM_ORIGIN_LOCAL);
        double lo[3], hi[3];
        for (int j = 0; j < 3; ++j) lo[j] = hi[j] = mesh.positions[j];
        for (size_t v = 0; v < mesh.vertexCount(); ++v)
            for (int j = 0; j < 3; ++j) {
                lo[j] = std::min(lo[j], mesh.positions[3 * v + j]);
                hi[j] = std::max(hi[j], mesh.positions[3 * v + j]);
            }
        for (int j = 0; j < 3; ++j) {
            volatile float rounded = static_cast<float>(p.frame.translation[j]);
            EXPECT_EQ(p.frame.translation[j], static_cast<double>(rounded)) << ratio << " axis " << j;
            const double centre = 0.5 * lo[j] + 0.5 * hi[j];
            volatile float centre32 = static_cast<float>(centre);
            not_float_centres += static_cast<double>(centre32) != centre;
        }
    }
    EXPECT_GT(not_float_centres, 0u);  // the test has teeth: an unrounded centre would fail it
}

// A flat grid of 62 triangles and one triangle 1e-4 across hovering over it: one cluster of 63
// (cluster.cpp keeps up to 64 together). No origin serves both the grid and the tiny triangle (its
// kappa grows with its distance from the origin), so the cut halves the range down to a sixteenth;
// with main's halving alone that left 5 clusters (32 + 16 + 8 + 4 + 4 triangles, measured with
// `ivm convert` of the same mesh). The regrouping (reorigin.cpp groupPieces) gives the grid back one
// origin, since one of the pieces' origins serves all of it under the threshold, and leaves the tiny
// triangle with the origin the cut found for it: 2 clusters, the same triangles over 1e-5 (the tiny
// one alone) and the grid under it.
TEST(Reorigin, RegroupingFoldsTheCutBackWhereOneOriginServes) {
    ivm::SourceMesh m;
    for (int j = 0; j <= 4; ++j)
        for (int i = 0; i <= 8; ++i) m.positions.insert(m.positions.end(), {i / 8.0, j * 0.125, 0.0});
    const auto at = [](uint32_t i, uint32_t j) { return j * 9 + i; };
    for (uint32_t j = 0; j < 4; ++j)
        for (uint32_t i = 0; i < 8; ++i) {
            if (i == 7 && j == 3) continue;  // 62 grid triangles: the cluster stays under 64
            m.indices.insert(m.indices.end(), {at(i, j), at(i + 1, j), at(i + 1, j + 1)});
            m.indices.insert(m.indices.end(), {at(i, j), at(i + 1, j + 1), at(i, j + 1)});
        }
    const uint32_t tiny = static_cast<uint32_t>(m.indices.size() / 3);
    const uint32_t base = static_cast<uint32_t>(m.vertexCount());
    const double s = 1e-4, x = 0.3, y = 0.1, z = 0.1;
    m.positions.insert(m.positions.end(), {x, y, z, x + s, y + 0.3 * s, z + 0.2 * s, x + 0.2 * s, y + s, z - 0.3 * s});
    m.indices.insert(m.indices.end(), {base, base + 1, base + 2});

    ivm::PreparedMesh p;
    ivm::ConvertStats st;
    std::string error;
    ASSERT_TRUE(ivm::prepareMesh(m, ivm::ConvertSettings(), &p, &st, &error)) << error;
    EXPECT_EQ(p.clusters.size(), 2u);
    EXPECT_EQ(st.ill_conditioned, 1u);
    ASSERT_EQ(p.error_bounds.size(), p.triangleCount());
    for (size_t i = 0; i < p.triangleCount(); ++i) {
        if (p.source_triangles[i] == tiny) {
            EXPECT_GT(p.error_bounds[i], 1e-5f);  // the test has teeth: the tiny one needs its own origin
        } else {
            EXPECT_LT(p.error_bounds[i], 1e-5f) << "grid triangle " << p.source_triangles[i];
        }
    }
    // The clusters still tile the triangle order (the regrouping moved triangles within the range).
    uint32_t next = 0;
    for (const ivm_cluster& cl : p.clusters) {
        EXPECT_EQ(cl.first_triangle, next);
        next += cl.triangle_count;
    }
    EXPECT_EQ(next, p.triangleCount());
    expectProofHolds(p);
    expectValid(p);
}

// refineOrigin's two paths: AVX-512 tells a winning move by a mask of its 8 lanes (every lane below
// the best), the portable one by the lanes' maximum (below the best). Those are the same decision,
// so both must end on the same point with the same kappa, bit for bit, on every kind of active set:
// well-shaped triangles, slivers, sets with repeated lanes (clusters under 8 triangles), and sets
// with a plane through the start point (infinite kappa), and sets whose formula overflows to NaN
// (where the formula's clamp to HUGE_VAL must agree with the mask's unordered compare).
TEST(Reorigin, PatternSearchPathsTakeTheSameMoves) {
    if (!__builtin_cpu_supports("avx512f")) GTEST_SKIP() << "no AVX-512F: only the portable path runs here";
    uint64_t state = 0x9e3779b97f4a7c15ull;
    const auto uniform = [&state]() {  // a fixed LCG, so the cases are the same everywhere
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        return static_cast<double>(state >> 11) * (1.0 / 9007199254740992.0);
    };
    int moved = 0, infinite_start = 0;
    const int cases = 20000;
    for (int n = 0; n < cases; ++n) {
        const int kind = n % 5;
        // kind 4: coordinates so large that the formula overflows (NaN and infinite lanes).
        const double scale = kind == 4 ? 1e160 : 1.0;
        const double size = scale * std::pow(10.0, -3 + 3 * uniform());
        double centre[3];
        for (double& c : centre) c = scale * (20 * uniform() - 10);
        double corners[9][8];
        const int distinct = kind == 2 ? 1 + n % 7 : 8;
        for (int l = 0; l < 8; ++l) {
            const int src = l < distinct ? l : 0;
            if (src != l) {
                for (int i = 0; i < 9; ++i) corners[i][l] = corners[i][src];
                continue;
            }
            for (int k = 0; k < 3; ++k)
                for (int j = 0; j < 3; ++j) corners[3 * k + j][l] = centre[j] + size * (2 * uniform() - 1);
            if (kind == 1)  // a sliver: the third corner nearly on the first edge
                for (int j = 0; j < 3; ++j)
                    corners[6 + j][l] = 0.5 * (corners[j][l] + corners[3 + j][l]) + 1e-6 * size * uniform();
        }
        double o[3];
        for (int j = 0; j < 3; ++j) o[j] = centre[j] + 0.5 * size * (2 * uniform() - 1);
        if (kind == 3) {
            // Lane 3's plane through the start point, exactly: an integer start point, a power-of-two
            // size, and p - o = a, b, a + b (every value exact, so det is exactly 0).
            const double s = std::ldexp(1.0, -static_cast<int>(10 * uniform()));
            for (int j = 0; j < 3; ++j) {
                o[j] = std::round(centre[j]);
                corners[j][3] = o[j] + s;
                corners[3 + j][3] = o[j] + (j == 1 ? s : 0.0);
                corners[6 + j][3] = o[j] + s + (j == 1 ? s : 0.0);
            }
        }
        const double step = 0.25 * size;
        double o_mask[3] = {o[0], o[1], o[2]}, o_max[3] = {o[0], o[1], o[2]};
        const double k_mask = ivm::refineOriginOnPath(corners, step, o_mask, true);
        const double k_max = ivm::refineOriginOnPath(corners, step, o_max, false);
        ASSERT_EQ(std::memcmp(&k_mask, &k_max, sizeof k_mask), 0) << n << ": " << k_mask << " " << k_max;
        ASSERT_EQ(std::memcmp(o_mask, o_max, sizeof o_mask), 0) << n;
        moved += o_max[0] != o[0] || o_max[1] != o[1] || o_max[2] != o[2];
        if (kind == 3) {
            double o_start[3] = {o[0], o[1], o[2]};
            infinite_start += ivm::refineOriginOnPath(corners, 0.0, o_start, false) == HUGE_VAL;
        }
    }
    // Not a vacuous comparison: most searches move (both paths alike), and the planted planes
    // really start at infinite kappa (a zero step never moves: it scores the start point).
    EXPECT_GT(moved, cases / 2);
    EXPECT_EQ(infinite_start, cases / 5);
}

// The pattern search's active set, the 8 worst triangles of a range: both paths must give the
// order that sorting (-kappa, index) gives, on kappas with many ties (values from a small set),
// infinite ones (a plane through the origin) and zeros, for counts from 8 to a few hundred.
TEST(Reorigin, WorstEightPathsAgreeWithASort) {
    uint64_t state = 0x2545f4914f6cdd1dull;
    const auto next = [&state]() {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        return state >> 33;
    };
    const bool vector = __builtin_cpu_supports("avx512f");
    int ties_in_set = 0;
    for (int n = 0; n < 20000; ++n) {
        const size_t count = 8 + next() % (n % 4 == 0 ? 300 : 40);
        const int kind = n % 3;  // 0: distinct values, 1: a few values (ties), 2: ties, zeros and infinities
        std::vector<double> kappa(count);
        for (size_t i = 0; i < count; ++i) {
            const uint64_t r = next();
            if (kind == 0)
                kappa[i] = 1.0 + static_cast<double>(r % 1000003) * 0.37;
            else if (kind == 1)
                kappa[i] = 1.0 + static_cast<double>(r % 5);
            else
                kappa[i] = r % 7 == 0 ? HUGE_VAL : r % 7 == 1 ? 0.0 : static_cast<double>(r % 3);
        }
        std::vector<size_t> sorted(count);
        for (size_t i = 0; i < count; ++i) sorted[i] = i;
        std::stable_sort(sorted.begin(), sorted.end(), [&](size_t a, size_t b) { return kappa[a] > kappa[b]; });
        size_t scalar[8], vec[8];
        ivm::worstEightOnPath(kappa.data(), count, scalar, false);
        for (size_t l = 0; l < 8; ++l) ASSERT_EQ(scalar[l], sorted[l]) << n << " lane " << l;
        if (vector) {
            ivm::worstEightOnPath(kappa.data(), count, vec, true);
            for (size_t l = 0; l < 8; ++l) ASSERT_EQ(vec[l], sorted[l]) << n << " lane " << l;
        }
        for (size_t l = 1; l < 8; ++l) ties_in_set += kappa[sorted[l]] == kappa[sorted[l - 1]];
    }
    EXPECT_GT(ties_in_set, 10000);  // the tie rule really is exercised
}
