// convert.cpp and its stages (clean, cluster, compute_ivm): round trips through the writer and the
// loader, barycentrics from the stored records against a float64 reference, degenerate triangles,
// determinism across thread counts, metadata.
#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include <nlohmann/json.hpp>
#include <tbb/global_control.h>

#include "convert.h"
#include "stages/stages.h"
#include "writer.h"

namespace {

// A torus of n x m quads (2nm triangles), centred at `centre`, radii R and r.
ivm::SourceMesh torus(int n, int m, double R, double r, const double* centre) {
    ivm::SourceMesh mesh;
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < m; ++j) {
            const double u = 2 * M_PI * i / n, v = 2 * M_PI * j / m;
            mesh.positions.push_back(centre[0] + (R + r * std::cos(v)) * std::cos(u));
            mesh.positions.push_back(centre[1] + (R + r * std::cos(v)) * std::sin(u));
            mesh.positions.push_back(centre[2] + r * std::sin(v));
        }
    const auto at = [&](int i, int j) { return static_cast<uint32_t>(((i + n) % n) * m + (j + m) % m); };
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < m; ++j) {
            mesh.indices.insert(mesh.indices.end(), {at(i, j), at(i + 1, j), at(i + 1, j + 1)});
            mesh.indices.insert(mesh.indices.end(), {at(i, j), at(i + 1, j + 1), at(i, j + 1)});
        }
    return mesh;
}

struct Converted {
    bool ok = false;
    std::string error;
    ivm::PreparedMesh prepared;
    ivm::ConvertStats stats;
    std::vector<uint8_t> bytes;
};

Converted convert(const ivm::SourceMesh& mesh, ivm::ConvertSettings settings = {}) {
    Converted c;
    c.ok = ivm::prepareMesh(mesh, settings, &c.prepared, &c.stats, &c.error);
    if (c.ok) c.bytes = ivm::serializeIvm(c.prepared, &c.error);
    if (c.bytes.empty()) c.ok = false;
    return c;
}

void expectValid(const std::vector<uint8_t>& bytes) {
    ivm_file file;
    ivm_diagnostic diag;
    ASSERT_EQ(ivm_parse(bytes.data(), bytes.size(), &file, &diag), IVM_OK);
    ASSERT_EQ(ivm_validate(&file, IVM_CHECK_ALL, &diag), IVM_OK) << ivm_result_name(diag.result) << " at " << diag.element;
}

// Barycentrics of the hit of ray (o, d) with a record, in double, in the cluster's frame.
void traceRecord(const float* rec, uint32_t format, const double* o, const double* d, double* t, double* b) {
    const int w = format == IVM_RECORD_IVM9 ? 3 : 4;
    double q[3];
    for (int j = 0; j < 3; ++j) q[j] = rec[j] + rec[w + j] + rec[2 * w + j];
    if (w == 4)
        for (int j = 0; j < 3; ++j) q[j] = rec[4 * j + 3];
    *t = (1 - (q[0] * o[0] + q[1] * o[1] + q[2] * o[2])) / (q[0] * d[0] + q[1] * d[1] + q[2] * d[2]);
    const double p[3] = {o[0] + *t * d[0], o[1] + *t * d[1], o[2] + *t * d[2]};
    for (int k = 0; k < 3; ++k) b[k] = rec[w * k] * p[0] + rec[w * k + 1] * p[1] + rec[w * k + 2] * p[2];
}

// Reference in world float64: barycentrics of the hit with the triangle (a, b, c) (Cramer's rule).
void traceReference(const double* a, const double* b, const double* c, const double* o, const double* d, double* t,
                    double* bary) {
    const double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const double pv[3] = {d[1] * e2[2] - d[2] * e2[1], d[2] * e2[0] - d[0] * e2[2], d[0] * e2[1] - d[1] * e2[0]};
    const double det = e1[0] * pv[0] + e1[1] * pv[1] + e1[2] * pv[2];
    const double tv[3] = {o[0] - a[0], o[1] - a[1], o[2] - a[2]};
    const double u = (tv[0] * pv[0] + tv[1] * pv[1] + tv[2] * pv[2]) / det;
    const double qv[3] = {tv[1] * e1[2] - tv[2] * e1[1], tv[2] * e1[0] - tv[0] * e1[2], tv[0] * e1[1] - tv[1] * e1[0]};
    const double v = (d[0] * qv[0] + d[1] * qv[1] + d[2] * qv[2]) / det;
    *t = (e2[0] * qv[0] + e2[1] * qv[1] + e2[2] * qv[2]) / det;
    bary[0] = 1 - u - v;
    bary[1] = u;
    bary[2] = v;
}

// Random rays from points around the mesh at random interior points of non-degenerate triangles:
// returns the largest |b - b_ref| relative to the triangle's error bound plus float32 vertex rounding.
void checkRays(const ivm::SourceMesh& mesh, const Converted& c, int rays, double* worst_abs) {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> uni(0, 1);
    const ivm::PreparedMesh& p = c.prepared;
    *worst_abs = 0;
    int done = 0;
    for (int k = 0; k < rays * 4 && done < rays; ++k) {
        const size_t i = static_cast<size_t>(uni(rng) * p.triangleCount()) % p.triangleCount();
        if (p.triangle_flags[i] & IVM_TRI_DEGENERATE) continue;
        size_t cl = 0;
        while (!(p.clusters[cl].first_triangle <= i && i < p.clusters[cl].first_triangle + p.clusters[cl].triangle_count)) ++cl;
        const uint32_t src = p.source_triangles[i];
        const double* w[3];
        for (int j = 0; j < 3; ++j) w[j] = &mesh.positions[3ull * mesh.indices[3ull * src + j]];
        double bary[3] = {uni(rng), uni(rng), 0};
        if (bary[0] + bary[1] > 1) bary[0] = 1 - bary[0], bary[1] = 1 - bary[1];
        bary[2] = 1 - bary[0] - bary[1];
        double target[3], origin[3], dir[3], size = 0;
        for (int j = 0; j < 3; ++j) {
            target[j] = bary[0] * w[0][j] + bary[1] * w[1][j] + bary[2] * w[2][j];
            size = std::max(size, std::fabs(w[1][j] - w[0][j]) + std::fabs(w[2][j] - w[0][j]));
        }
        for (int j = 0; j < 3; ++j) {
            origin[j] = target[j] + (uni(rng) - 0.5) * 20 * size + 5 * size;
            dir[j] = target[j] - origin[j];
        }
        // Grazing rays amplify any error by 1/cos; the test is about the records, so keep rays that
        // meet the triangle at more than ~10 degrees.
        {
            const double e1[3] = {w[1][0] - w[0][0], w[1][1] - w[0][1], w[1][2] - w[0][2]};
            const double e2[3] = {w[2][0] - w[0][0], w[2][1] - w[0][1], w[2][2] - w[0][2]};
            const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
            const double cosine = std::fabs(n[0] * dir[0] + n[1] * dir[1] + n[2] * dir[2]) /
                                  (std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) *
                                   std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]));
            if (cosine < 0.17) continue;
        }
        double t_ref, b_ref[3], t, b[3];
        traceReference(w[0], w[1], w[2], origin, dir, &t_ref, b_ref);
        // The ray origin in the cluster frame, in double (as a tracer does).
        double lo[3];
        for (int j = 0; j < 3; ++j) lo[j] = (origin[j] - p.frame.translation[j]) - p.clusters[cl].origin[j];
        traceRecord(&p.records[p.recordFloats() * i], p.record_format, lo, dir, &t, b);
        for (int j = 0; j < 3; ++j) *worst_abs = std::max(*worst_abs, std::fabs(b[j] - b_ref[j]));
        ++done;
    }
    EXPECT_EQ(done, rays);
}

}  // namespace

TEST(Convert, RoundTripBothFormatsBothModes) {
    const double centre[3] = {1000, -250, 30};
    const ivm::SourceMesh mesh = torus(48, 24, 10, 3, centre);
    for (uint32_t format : {IVM_RECORD_IVM9, IVM_RECORD_IVM12})
        for (ivm::OriginMode mode : {ivm::OriginMode::kLocal, ivm::OriginMode::kGlobal}) {
            ivm::ConvertSettings s;
            s.record_format = format;
            s.origin = mode;
            s.source_name = "torus.obj";
            const Converted c = convert(mesh, s);
            ASSERT_TRUE(c.ok) << c.error;
            expectValid(c.bytes);
            EXPECT_EQ(c.prepared.triangleCount(), mesh.triangleCount());
            EXPECT_EQ(c.stats.degenerate, 0u);
            EXPECT_GT(c.stats.clusters, 1u);
            for (const ivm_cluster& cl : c.prepared.clusters) EXPECT_LE(cl.triangle_count, 64u);
            // TSRC is a permutation of the source triangles.
            std::vector<uint32_t> seen(mesh.triangleCount(), 0);
            for (uint32_t s_idx : c.prepared.source_triangles) ++seen[s_idx];
            EXPECT_EQ(std::count(seen.begin(), seen.end(), 1u), static_cast<long>(mesh.triangleCount()));
            // VSRC: each stored vertex is its source vertex, in world coordinates, to float32 rounding.
            const ivm::PreparedMesh& p = c.prepared;
            for (size_t ci = 0; ci < p.clusters.size(); ++ci) {
                const ivm_cluster& cl = p.clusters[ci];
                for (uint32_t v = cl.first_vertex; v < cl.first_vertex + cl.vertex_count; ++v)
                    for (int j = 0; j < 3; ++j) {
                        const double world = p.frame.translation[j] + cl.origin[j] + p.positions[3 * v + j];
                        EXPECT_NEAR(world, mesh.positions[3ull * p.source_vertices[v] + j], 1e-3);
                    }
            }
            if (mode == ivm::OriginMode::kGlobal) {
                EXPECT_EQ(p.frame.origin_mode, IVM_ORIGIN_GLOBAL);
                for (const ivm_cluster& cl : p.clusters) EXPECT_EQ(cl.origin[0] * cl.origin[0] + cl.origin[1] * cl.origin[1] + cl.origin[2] * cl.origin[2], 0.0);
            } else {
                EXPECT_EQ(p.frame.origin_mode, IVM_ORIGIN_LOCAL);
                EXPECT_LT(c.stats.error_bound_max, 1e-5);
                EXPECT_EQ(c.stats.ill_conditioned, 0u);
            }
        }
}

TEST(Convert, BarycentricsAgreeWithFloat64Reference) {
    const double centre[3] = {31250, 1200, -48000};
    const ivm::SourceMesh mesh = torus(64, 32, 10, 3, centre);
    for (uint32_t format : {IVM_RECORD_IVM9, IVM_RECORD_IVM12}) {
        ivm::ConvertSettings s;
        s.record_format = format;
        const Converted c = convert(mesh, s);
        ASSERT_TRUE(c.ok) << c.error;
        double worst = 0;
        checkRays(mesh, c, 2000, &worst);
        // Error bound (<= 1e-5 here) plus the float32 rounding of the stored corners.
        EXPECT_LT(worst, 2e-5) << "format " << format;
        RecordProperty(format == IVM_RECORD_IVM9 ? "worst_ivm9" : "worst_ivm12", std::to_string(worst));
    }
}

TEST(Convert, RecordsAreTheRoundedInverse) {
    // r_k . v_j = delta_kj to float32 accuracy, for the stored corners; q' = r0 + r1 + r2.
    const double centre[3] = {5, 5, 5};
    const Converted c = convert(torus(16, 8, 4, 1, centre));
    ASSERT_TRUE(c.ok) << c.error;
    const ivm::PreparedMesh& p = c.prepared;
    for (size_t i = 0; i < p.triangleCount(); ++i) {
        const float* rec = &p.records[12 * i];
        for (int k = 0; k < 3; ++k)
            for (int j = 0; j < 3; ++j) {
                const float* v = &p.positions[3ull * p.indices[3 * i + j]];
                const double dot = rec[4 * k] * double(v[0]) + rec[4 * k + 1] * double(v[1]) + rec[4 * k + 2] * double(v[2]);
                EXPECT_NEAR(dot, k == j ? 1.0 : 0.0, 8 * p.error_bounds[i] + 1e-6);
            }
        for (int j = 0; j < 3; ++j) {
            const double sum = double(rec[j]) + rec[4 + j] + rec[8 + j];
            EXPECT_NEAR(rec[4 * j + 3], sum, 4e-7 * (std::fabs(rec[j]) + std::fabs(rec[4 + j]) + std::fabs(rec[8 + j])));
        }
    }
}

TEST(Convert, StoredPositionsAreRoundedOnce) {
    // Each stored float is exactly float32((world - T) - origin) computed in double, rounded through a
    // volatile float (which no compiler may keep wider).
    const double centre[3] = {123456.789, -98765.4321, 0.125};
    const ivm::SourceMesh mesh = torus(32, 16, 2, 0.5, centre);
    const Converted c = convert(mesh);
    ASSERT_TRUE(c.ok) << c.error;
    const ivm::PreparedMesh& p = c.prepared;
    for (const ivm_cluster& cl : p.clusters)
        for (uint32_t v = cl.first_vertex; v < cl.first_vertex + cl.vertex_count; ++v)
            for (int j = 0; j < 3; ++j) {
                const double local = (mesh.positions[3ull * p.source_vertices[v] + j] - p.frame.translation[j]) - cl.origin[j];
                volatile float rounded = static_cast<float>(local);
                const float stored = p.positions[3 * v + j];
                EXPECT_EQ(std::memcmp(&stored, const_cast<const float*>(&rounded), 4), 0);
            }
}

TEST(Convert, DegenerateTrianglesFlaggedCountedZeroed) {
    ivm::SourceMesh mesh;
    mesh.positions = {0, 0, 0,  1, 0, 0,  0, 1, 0,   // 0..2 a good triangle
                      2, 0, 0,  3, 0, 0,             // 3, 4: collinear with 1
                      NAN, 0, 0,                     // 5
                      0, 1, 0,                       // 6: coincides with 2
                      1, 1, 1};                      // 7
    mesh.indices = {0, 1, 2,   // ok
                    1, 3, 4,   // zero area: collinear
                    0, 2, 6,   // zero area: two coincident corners, distinct indices
                    0, 0, 1,   // repeated index
                    0, 5, 1,   // non-finite
                    0, 7, 2};  // ok
    ivm::ConvertSettings settings;
    settings.record_format = IVM_RECORD_IVM9;
    const Converted c = convert(mesh, settings);
    ASSERT_TRUE(c.ok) << c.error;
    expectValid(c.bytes);
    EXPECT_EQ(c.stats.zero_area, 2u);
    EXPECT_EQ(c.stats.repeated_index, 1u);
    EXPECT_EQ(c.stats.non_finite, 1u);
    EXPECT_EQ(c.stats.unrepresentable, 0u);
    EXPECT_EQ(c.stats.degenerate, 4u);
    const ivm::PreparedMesh& p = c.prepared;
    const uint8_t expected[6] = {0,
                                 IVM_TRI_DEGENERATE | IVM_TRI_ZERO_AREA,
                                 IVM_TRI_DEGENERATE | IVM_TRI_ZERO_AREA,
                                 IVM_TRI_DEGENERATE | IVM_TRI_REPEATED_INDEX,
                                 IVM_TRI_DEGENERATE | IVM_TRI_NON_FINITE,
                                 0};
    for (size_t i = 0; i < p.triangleCount(); ++i) {
        const uint32_t s = p.source_triangles[i];
        EXPECT_EQ(p.triangle_flags[i] & ~IVM_TRI_ILL_CONDITIONED, expected[s]) << "source triangle " << s;
        if (p.triangle_flags[i] & IVM_TRI_DEGENERATE) {
            for (int k = 0; k < 9; ++k) EXPECT_EQ(p.records[9 * i + k], 0.f);
            EXPECT_EQ(p.error_bounds[i], 0.f);
        }
    }
}

TEST(Convert, CornersBeyondFloat32AreUnrepresentable) {
    // Finite in float64 but 1e39 away from the other corners: no origin brings all three into float32.
    ivm::SourceMesh mesh;
    mesh.positions = {0, 0, 0, 1, 0, 0, 1e39, 0, 1};
    mesh.indices = {0, 1, 2};
    const Converted c = convert(mesh);
    ASSERT_TRUE(c.ok) << c.error;
    expectValid(c.bytes);
    EXPECT_EQ(c.stats.unrepresentable, 1u);
    EXPECT_EQ(c.prepared.triangle_flags[0], IVM_TRI_DEGENERATE | IVM_TRI_UNREPRESENTABLE);
}

TEST(Convert, UnrepresentableInverse) {
    // A triangle so small that its inverse overflows float32 whatever the origin.
    // Subnormal corners: the inverse's entries are near 1e40, beyond float32.
    const float a[3] = {1e-40f, 0, 1e-40f}, b[3] = {0, 1e-40f, 1e-40f}, c[3] = {1e-40f, 1e-40f, 0};
    float rec[12], bound;
    EXPECT_FALSE(ivm::computeRecord(a, b, c, IVM_RECORD_IVM12, rec, &bound));
    for (float x : rec) EXPECT_EQ(x, 0.f);
    const float u[3] = {1, 0, 0}, v[3] = {0, 1, 0}, w[3] = {0, 0, 1};
    ASSERT_TRUE(ivm::computeRecord(u, v, w, IVM_RECORD_IVM12, rec, &bound));
    const float identity[12] = {1, 0, 0, 1, 0, 1, 0, 1, 0, 0, 1, 1};
    for (int k = 0; k < 12; ++k) EXPECT_EQ(rec[k], identity[k]);
    EXPECT_FLOAT_EQ(bound, FLT_EPSILON);
}

TEST(Convert, DeterministicAcrossThreadCounts) {
    const double centre[3] = {-7000, 300, 12};
    const ivm::SourceMesh mesh = torus(120, 80, 20, 6, centre);  // 19,200 triangles
    std::vector<uint8_t> one, two;
    {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
        const Converted c = convert(mesh);
        ASSERT_TRUE(c.ok) << c.error;
        one = c.bytes;
    }
    {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
        const Converted c = convert(mesh);
        ASSERT_TRUE(c.ok) << c.error;
        two = c.bytes;
    }
    EXPECT_EQ(one, two);
    const Converted again = convert(mesh);
    EXPECT_EQ(again.bytes, one);
}

TEST(Convert, MetadataIsDeterministicJson) {
    const double centre[3] = {0, 0, 0};
    ivm::ConvertSettings s;
    s.source_name = "knot.obj";
    const Converted c = convert(torus(8, 8, 3, 1, centre), s);
    ASSERT_TRUE(c.ok) << c.error;
    const nlohmann::json j = nlohmann::json::parse(c.prepared.metadata_json);
    EXPECT_EQ(j["generator"], std::string("ivm ") + IVM_TOOL_VERSION);
    EXPECT_EQ(j["source"], "knot.obj");
    EXPECT_EQ(j["settings"]["origin"], "local");
    EXPECT_EQ(j["stats"]["source_triangles"], 128);
    EXPECT_EQ(c.prepared.metadata_json.find("_s\""), std::string::npos);  // no timings
}

TEST(Convert, RejectsBadInput) {
    ivm::SourceMesh empty;
    ivm::PreparedMesh p;
    ivm::ConvertStats st;
    std::string error;
    EXPECT_FALSE(ivm::prepareMesh(empty, {}, &p, &st, &error));
    EXPECT_EQ(error, "no triangles");
    ivm::SourceMesh one;
    one.positions = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    one.indices = {0, 1, 2};
    ivm::ConvertSettings bad;
    bad.record_format = 7;
    EXPECT_FALSE(ivm::prepareMesh(one, bad, &p, &st, &error));
    EXPECT_FALSE(error.empty());
}

TEST(Convert, NormalsCopiedPerClusterVertex) {
    const double centre[3] = {0, 0, 0};
    ivm::SourceMesh mesh = torus(24, 12, 3, 1, centre);
    mesh.normals.resize(mesh.positions.size());
    for (size_t v = 0; v < mesh.vertexCount(); ++v)
        for (int j = 0; j < 3; ++j) mesh.normals[3 * v + j] = static_cast<float>(v % 7 + j);
    const Converted c = convert(mesh);
    ASSERT_TRUE(c.ok) << c.error;
    expectValid(c.bytes);
    ASSERT_EQ(c.prepared.normals.size(), 3 * c.prepared.vertexCount());
    for (size_t v = 0; v < c.prepared.vertexCount(); ++v)
        EXPECT_EQ(c.prepared.normals[3 * v], mesh.normals[3ull * c.prepared.source_vertices[v]]);
}
