#include "triangle_set.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>

#include "convert.h"
#include "mesh.h"
#include "stages/stages.h"

namespace ivm::accuracy {
namespace {

using LD = long double;

// (r_k, q'_k) of the exact inverse of the float corners, in long double (see compute_ivm.cpp for
// why 64 significant bits give the correctly rounded value but in rare ties), then rounded to double.
void inverseInDouble(const float* v, double* rec) {
    LD a[3][3];
    for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) a[j][k] = v[3 * j + k];
    LD c[3][3];
    for (int k = 0; k < 3; ++k) {
        const LD* p = a[(k + 1) % 3];
        const LD* q = a[(k + 2) % 3];
        c[k][0] = p[1] * q[2] - p[2] * q[1];
        c[k][1] = p[2] * q[0] - p[0] * q[2];
        c[k][2] = p[0] * q[1] - p[1] * q[0];
    }
    const LD det = a[0][0] * c[0][0] + a[0][1] * c[0][1] + a[0][2] * c[0][2];
    std::fill(rec, rec + 12, 0.0);
    if (det == 0) return;
    for (int k = 0; k < 3; ++k) {
        for (int j = 0; j < 3; ++j) rec[4 * k + j] = static_cast<double>(c[k][j] / det);
        rec[4 * k + 3] = static_cast<double>((c[0][k] + c[1][k] + c[2][k]) / det);
    }
}

}  // namespace

bool buildTriangleSet(const std::vector<double>& positions, const std::vector<uint32_t>& indices,
                      uint32_t cluster_triangles, TriangleSet* out) {
    SourceMesh src;
    src.path = "accuracy-study";
    src.positions = positions;
    src.indices = indices;
    ConvertSettings settings;
    settings.cluster_triangles = cluster_triangles;
    settings.record_format = IVM_RECORD_IVM12;
    PreparedMesh pm;
    ConvertStats stats;
    std::string error;
    if (!prepareMesh(src, settings, &pm, &stats, &error)) return false;

    out->positions = positions;
    out->indices = indices;
    out->clusters = static_cast<uint32_t>(pm.clusters.size());
    const size_t n = indices.size() / 3;
    out->tris.assign(n, TriangleInputs{});
    for (uint32_t c = 0; c < pm.clusters.size(); ++c) {
        const ivm_cluster& cl = pm.clusters[c];
        float extent = 0;
        for (int k = 0; k < 3; ++k) extent = std::max({extent, std::fabs(cl.bounds_min[k]), std::fabs(cl.bounds_max[k])});
        for (uint32_t slot = cl.first_triangle; slot < cl.first_triangle + cl.triangle_count; ++slot) {
            TriangleInputs& t = out->tris[pm.source_triangles[slot]];
            const uint32_t* src_idx = &indices[3ull * pm.source_triangles[slot]];
            for (int j = 0; j < 3; ++j)
                for (int k = 0; k < 3; ++k) {
                    t.world[3 * j + k] = positions[3ull * src_idx[j] + k];
                    t.world32[3 * j + k] = static_cast<float>(t.world[3 * j + k]);
                    t.local[3 * j + k] = pm.positions[3ull * pm.indices[3ull * slot + j] + k];
                }
            for (int k = 0; k < 3; ++k) {
                t.T[k] = pm.frame.translation[k];
                t.C[k] = cl.origin[k];
            }
            t.cluster_extent = extent;
            t.local_ok = !(pm.triangle_flags[slot] & IVM_TRI_DEGENERATE);
            std::copy(&pm.records[12ull * slot], &pm.records[12ull * slot] + 12, t.rec12);
            float bound;
            if (t.local_ok) {
                computeRecord(&t.local[0], &t.local[3], &t.local[6], IVM_RECORD_IVM9, t.rec9, &bound);
                inverseInDouble(t.local, t.rec64);
            }
            t.global_ok = computeRecord(&t.world32[0], &t.world32[3], &t.world32[6], IVM_RECORD_IVM12, t.grec12, &bound);
        }
    }
    return true;
}

void icosphere(const double centre[3], double radius, int subdivisions, std::vector<double>* positions,
               std::vector<uint32_t>* indices) {
    const double p = (1.0 + std::sqrt(5.0)) / 2.0;
    std::vector<std::array<double, 3>> v = {{-1, p, 0}, {1, p, 0}, {-1, -p, 0}, {1, -p, 0}, {0, -1, p}, {0, 1, p},
                                            {0, -1, -p}, {0, 1, -p}, {p, 0, -1}, {p, 0, 1}, {-p, 0, -1}, {-p, 0, 1}};
    std::vector<uint32_t> f = {0, 11, 5, 0, 5, 1, 0, 1, 7, 0, 7, 10, 0, 10, 11, 1, 5, 9, 5, 11, 4, 11, 10, 2, 10, 7, 6,
                               7, 1, 8, 3, 9, 4, 3, 4, 2, 3, 2, 6, 3, 6, 8, 3, 8, 9, 4, 9, 5, 2, 4, 11, 6, 2, 10,
                               8, 6, 7, 9, 8, 1};
    auto normalize = [](std::array<double, 3>& x) {
        const double l = std::sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
        for (double& c : x) c /= l;
    };
    for (auto& x : v) normalize(x);
    for (int s = 0; s < subdivisions; ++s) {
        std::map<std::pair<uint32_t, uint32_t>, uint32_t> mid;
        auto midpoint = [&](uint32_t a, uint32_t b) {
            const auto key = std::minmax(a, b);
            auto it = mid.find(key);
            if (it != mid.end()) return it->second;
            std::array<double, 3> m = {v[a][0] + v[b][0], v[a][1] + v[b][1], v[a][2] + v[b][2]};
            normalize(m);
            v.push_back(m);
            return mid[key] = static_cast<uint32_t>(v.size() - 1);
        };
        std::vector<uint32_t> g;
        for (size_t i = 0; i < f.size(); i += 3) {
            const uint32_t a = f[i], b = f[i + 1], c = f[i + 2];
            const uint32_t ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
            g.insert(g.end(), {a, ab, ca, ab, b, bc, ca, bc, c, ab, bc, ca});
        }
        f.swap(g);
    }
    positions->clear();
    for (const auto& x : v)
        for (int k = 0; k < 3; ++k) positions->push_back(centre[k] + radius * x[k]);
    *indices = f;
}

void terrain(const double centre[3], double cell, int n, std::vector<double>* positions,
             std::vector<uint32_t>* indices) {
    // u, w: a tilted frame, so that no coordinate axis is special.
    const double u[3] = {0.8, 0.6, 0.0}, w[3] = {-0.36, 0.48, 0.8}, up[3] = {0.48, -0.64, 0.6};
    positions->clear();
    indices->clear();
    for (int i = 0; i <= n; ++i)
        for (int j = 0; j <= n; ++j) {
            const double a = (i - 0.5 * n) * cell, b = (j - 0.5 * n) * cell;
            const double h = cell * (std::sin(0.7 * i) * std::cos(0.45 * j) + 0.3 * std::sin(1.9 * i + 0.8 * j));
            for (int k = 0; k < 3; ++k) positions->push_back(centre[k] + a * u[k] + b * w[k] + h * up[k]);
        }
    const auto id = [n](int i, int j) { return static_cast<uint32_t>(i * (n + 1) + j); };
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
            if ((i + j) % 2 == 0) {
                indices->insert(indices->end(), {id(i, j), id(i + 1, j), id(i + 1, j + 1)});
                indices->insert(indices->end(), {id(i, j), id(i + 1, j + 1), id(i, j + 1)});
            } else {
                indices->insert(indices->end(), {id(i, j), id(i + 1, j), id(i, j + 1)});
                indices->insert(indices->end(), {id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)});
            }
        }
}

std::vector<SharedEdge> sharedEdges(const std::vector<uint32_t>& indices) {
    std::map<std::pair<uint32_t, uint32_t>, std::vector<uint32_t>> users;
    for (uint32_t t = 0; t < indices.size() / 3; ++t)
        for (int j = 0; j < 3; ++j) users[std::minmax(indices[3 * t + j], indices[3 * t + (j + 1) % 3])].push_back(t);
    std::vector<SharedEdge> out;
    for (const auto& [e, ts] : users)
        if (ts.size() == 2) out.push_back({e.first, e.second, ts[0], ts[1]});
    return out;
}

std::vector<std::vector<uint32_t>> vertexFans(const std::vector<uint32_t>& indices, size_t vertex_count) {
    std::vector<std::vector<uint32_t>> fans(vertex_count);
    for (uint32_t t = 0; t < indices.size() / 3; ++t)
        for (int j = 0; j < 3; ++j) fans[indices[3 * t + j]].push_back(t);
    return fans;
}

}  // namespace ivm::accuracy
