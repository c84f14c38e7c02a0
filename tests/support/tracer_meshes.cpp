#include "tracer_meshes.h"

#include <cfloat>
#include <cmath>
#include <map>

#include <gtest/gtest.h>

#include "vec3.h"
#include "writer.h"

namespace ivm::test {
namespace {

using LD = long double;

using vec3::cross;  // on double and, for the references, long double
using vec3::dot;
using vec3::sub;

// Distance from `o` to the plane of triangle `t` over its longest edge; large is well conditioned.
double planeClearance(const Triangle& t, const double o[3]) {
    double e1[3], e2[3], n[3], w[3];
    sub(&t[3], &t[0], e1);
    sub(&t[6], &t[0], e2);
    cross(e1, e2, n);
    const double len = std::sqrt(dot(n, n));
    if (len == 0) return INFINITY;  // degenerate: no plane to avoid
    sub(o, &t[0], w);
    double e3[3];
    sub(&t[6], &t[3], e3);
    const double edge = std::sqrt(std::max({dot(e1, e1), dot(e2, e2), dot(e3, e3)}));
    return std::fabs(dot(w, n)) / len / edge;
}


}  // namespace

PreparedMesh buildMesh(const std::vector<Triangle>& tris, const BuildOptions& opt) {
    PreparedMesh m;
    for (int k = 0; k < 3; ++k) m.frame.translation[k] = opt.translation[k];
    m.frame.origin_mode = IVM_ORIGIN_LOCAL;
    m.record_format = opt.record_format;
    const uint32_t n = static_cast<uint32_t>(tris.size());
    const uint32_t per = std::max(1u, opt.cluster_triangles);
    for (uint32_t first = 0; first < n; first += per) {
        const uint32_t last = std::min(n, first + per);
        // Origin: the box centre pushed against the average normal by half the box diagonal, so that
        // it lies well off every triangle's plane; other candidates if some plane comes too close.
        double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY}, nsum[3] = {0, 0, 0};
        for (uint32_t t = first; t < last; ++t) {
            for (int j = 0; j < 3; ++j)
                for (int k = 0; k < 3; ++k) {
                    lo[k] = std::min(lo[k], tris[t][3 * j + k]);
                    hi[k] = std::max(hi[k], tris[t][3 * j + k]);
                }
            double e1[3], e2[3], nn[3];
            sub(&tris[t][3], &tris[t][0], e1);
            sub(&tris[t][6], &tris[t][0], e2);
            cross(e1, e2, nn);
            for (int k = 0; k < 3; ++k) nsum[k] += nn[k];
        }
        double c[3], diag = 0;
        for (int k = 0; k < 3; ++k) {
            c[k] = 0.5 * (lo[k] + hi[k]);
            diag += (hi[k] - lo[k]) * (hi[k] - lo[k]);
        }
        diag = std::sqrt(diag);
        const double nlen = std::sqrt(dot(nsum, nsum));
        const double candidates[][3] = {{0, 0, 0}, {0.31, 0.47, 0.83}, {-0.7, 0.2, 0.6}, {0.5, -0.8, 0.3}, {-0.4, -0.5, -0.75}};
        double best[3] = {c[0], c[1], c[2]}, best_score = -1;
        for (const auto& cand : candidates) {
            double o[3];
            for (int k = 0; k < 3; ++k) {
                const double dir = (&cand == &candidates[0]) ? (nlen > 0 ? -nsum[k] / nlen : 0.0) : cand[k];
                o[k] = c[k] + 0.5 * diag * dir;
            }
            double score = INFINITY;
            for (uint32_t t = first; t < last; ++t) score = std::min(score, planeClearance(tris[t], o));
            if (score > best_score) {
                best_score = score;
                for (int k = 0; k < 3; ++k) best[k] = o[k];
            }
            if (score > 0.05) break;
        }

        ivm_cluster cl{};
        for (int k = 0; k < 3; ++k) cl.origin[k] = best[k];
        cl.first_triangle = first;
        cl.triangle_count = last - first;
        cl.first_vertex = static_cast<uint32_t>(m.vertexCount());
        std::map<std::array<float, 3>, uint32_t> weld;
        for (uint32_t t = first; t < last; ++t) {
            uint32_t idx[3];
            for (int j = 0; j < 3; ++j) {
                std::array<float, 3> p;
                for (int k = 0; k < 3; ++k) p[k] = static_cast<float>(tris[t][3 * j + k] - best[k]);
                auto it = weld.find(p);
                if (it == weld.end()) {
                    it = weld.emplace(p, static_cast<uint32_t>(m.vertexCount())).first;
                    m.positions.insert(m.positions.end(), p.begin(), p.end());
                    m.source_vertices.push_back(3 * t + j);
                }
                idx[j] = it->second;
            }
            m.indices.insert(m.indices.end(), idx, idx + 3);

            // Record from the stored float positions, in long double.
            LD v[3][3];
            for (int j = 0; j < 3; ++j)
                for (int k = 0; k < 3; ++k) v[j][k] = m.positions[3 * idx[j] + k];
            uint8_t flags = 0;
            LD r[3][3], q[3] = {0, 0, 0};
            if (idx[0] == idx[1] || idx[1] == idx[2] || idx[0] == idx[2]) {
                flags = IVM_TRI_DEGENERATE | IVM_TRI_REPEATED_INDEX;
            } else {
                LD e1[3], e2[3], nn[3];
                for (int k = 0; k < 3; ++k) {
                    e1[k] = v[1][k] - v[0][k];
                    e2[k] = v[2][k] - v[0][k];
                }
                cross(e1, e2, nn);
                if (nn[0] == 0 && nn[1] == 0 && nn[2] == 0) flags = IVM_TRI_DEGENERATE | IVM_TRI_ZERO_AREA;
            }
            if (!flags) {
                LD c12[3], c20[3], c01[3];
                cross(v[1], v[2], c12);
                cross(v[2], v[0], c20);
                cross(v[0], v[1], c01);
                const LD det = v[0][0] * c12[0] + v[0][1] * c12[1] + v[0][2] * c12[2];
                if (det == 0) {
                    flags = IVM_TRI_DEGENERATE | IVM_TRI_UNREPRESENTABLE;
                } else {
                    for (int k = 0; k < 3; ++k) {
                        r[0][k] = c12[k] / det;
                        r[1][k] = c20[k] / det;
                        r[2][k] = c01[k] / det;
                        q[k] = r[0][k] + r[1][k] + r[2][k];
                    }
                    for (int j = 0; j < 3; ++j)
                        for (int k = 0; k < 3; ++k)
                            if (!(std::fabs(r[j][k]) < LD(FLT_MAX))) flags = IVM_TRI_DEGENERATE | IVM_TRI_UNREPRESENTABLE;
                }
            }
            for (uint32_t f = 0; f < m.recordFloats(); ++f) m.records.push_back(0.0f);
            float* rec = &m.records[m.records.size() - m.recordFloats()];
            if (!flags) {
                for (int j = 0; j < 3; ++j) {
                    const int stride = m.record_format == IVM_RECORD_IVM12 ? 4 : 3;
                    for (int k = 0; k < 3; ++k) rec[j * stride + k] = static_cast<float>(r[j][k]);
                    if (stride == 4) rec[j * 4 + 3] = static_cast<float>(q[j]);
                }
            }
            m.triangle_flags.push_back(flags);
            m.source_triangles.push_back(n - 1 - t);
        }
        cl.vertex_count = static_cast<uint32_t>(m.vertexCount()) - cl.first_vertex;
        for (int k = 0; k < 3; ++k) {
            cl.bounds_min[k] = INFINITY;
            cl.bounds_max[k] = -INFINITY;
        }
        for (uint32_t vtx = cl.first_vertex; vtx < cl.first_vertex + cl.vertex_count; ++vtx)
            for (int k = 0; k < 3; ++k) {
                cl.bounds_min[k] = std::min(cl.bounds_min[k], m.positions[3 * vtx + k]);
                cl.bounds_max[k] = std::max(cl.bounds_max[k], m.positions[3 * vtx + k]);
            }
        m.clusters.push_back(cl);
    }
    return m;
}

namespace {
void subdivide(const double* a, const double* b, const double* c, int level, const double* center, double radius,
               std::vector<Triangle>* out) {
    if (level == 0) {
        Triangle t;
        for (int k = 0; k < 3; ++k) {
            t[k] = center[k] + radius * a[k];
            t[3 + k] = center[k] + radius * b[k];
            t[6 + k] = center[k] + radius * c[k];
        }
        out->push_back(t);
        return;
    }
    double ab[3], bc[3], ca[3];
    auto mid = [](const double* p, const double* q, double* m) {
        double l = 0;
        for (int k = 0; k < 3; ++k) {
            m[k] = p[k] + q[k];
            l += m[k] * m[k];
        }
        l = std::sqrt(l);
        for (int k = 0; k < 3; ++k) m[k] /= l;
    };
    mid(a, b, ab);
    mid(b, c, bc);
    mid(c, a, ca);
    subdivide(a, ab, ca, level - 1, center, radius, out);
    subdivide(ab, b, bc, level - 1, center, radius, out);
    subdivide(ca, bc, c, level - 1, center, radius, out);
    subdivide(ab, bc, ca, level - 1, center, radius, out);
}
}  // namespace

std::vector<Triangle> icosphere(int subdivisions, const double center[3], double radius) {
    const double p = (1.0 + std::sqrt(5.0)) / 2.0;
    double v[12][3] = {{-1, p, 0}, {1, p, 0}, {-1, -p, 0}, {1, -p, 0}, {0, -1, p}, {0, 1, p},
                       {0, -1, -p}, {0, 1, -p}, {p, 0, -1}, {p, 0, 1}, {-p, 0, -1}, {-p, 0, 1}};
    for (auto& x : v) {
        const double l = std::sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
        for (double& c : x) c /= l;
    }
    const int f[20][3] = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                          {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                          {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
    std::vector<Triangle> out;
    for (const auto& face : f) subdivide(v[face[0]], v[face[1]], v[face[2]], subdivisions, center, radius, &out);
    return out;
}

std::vector<Triangle> tessellatedCube(int n, const double center[3], double h) {
    std::vector<Triangle> out;
    // Each face: axis a is fixed at sign*h; (u, w) span the face so that u x w points outward.
    for (int axis = 0; axis < 3; ++axis)
        for (int sign = -1; sign <= 1; sign += 2) {
            const int ua = (axis + 1) % 3, wa = (axis + 2) % 3;
            for (int i = 0; i < n; ++i)
                for (int j = 0; j < n; ++j) {
                    auto corner = [&](int di, int dj, double* p) {
                        double uu = -h + 2 * h * (i + di) / n, ww = -h + 2 * h * (j + dj) / n;
                        if (sign < 0) std::swap(uu, ww);  // flips the winding on the negative face
                        p[axis] = center[axis] + sign * h;
                        p[ua] = center[ua] + uu;
                        p[wa] = center[wa] + ww;
                    };
                    Triangle t1, t2;
                    corner(0, 0, &t1[0]);
                    corner(1, 0, &t1[3]);
                    corner(1, 1, &t1[6]);
                    corner(0, 0, &t2[0]);
                    corner(1, 1, &t2[3]);
                    corner(0, 1, &t2[6]);
                    out.push_back(t1);
                    out.push_back(t2);
                }
        }
    return out;
}

void insertDegenerates(std::vector<Triangle>* tris, uint32_t every) {
    std::vector<Triangle> out;
    uint32_t kind = 0;
    for (size_t i = 0; i < tris->size(); ++i) {
        out.push_back((*tris)[i]);
        if (every && (i + 1) % every == 0) {
            const Triangle& t = (*tris)[i];
            Triangle d;
            if (kind % 3 == 0) {  // two equal corners: a repeated index once welded
                d = {t[0], t[1], t[2], t[3], t[4], t[5], t[0], t[1], t[2]};
            } else if (kind % 3 == 1) {  // all three equal
                d = {t[3], t[4], t[5], t[3], t[4], t[5], t[3], t[4], t[5]};
            } else {  // collinear along z from a corner: exactly collinear after the same rounding of x, y
                const double h = std::fabs(t[5] - t[2]) + std::fabs(t[3] - t[0]) + 1e-3;
                d = {t[0], t[1], t[2], t[0], t[1], t[2] + h, t[0], t[1], t[2] + 2 * h};
            }
            out.push_back(d);
            ++kind;
        }
    }
    *tris = std::move(out);
}

bool load(const PreparedMesh& mesh, LoadedFile* out) {
    std::string error;
    out->bytes = serializeIvm(mesh, &error);
    if (out->bytes.empty()) {
        ADD_FAILURE() << "serializeIvm: " << error;
        return false;
    }
    ivm_diagnostic diag;
    ivm_result r = ivm_parse(out->bytes.data(), out->bytes.size(), &out->file, &diag);
    if (r == IVM_OK) r = ivm_validate(&out->file, IVM_CHECK_ALL, &diag);
    if (r != IVM_OK) {
        ADD_FAILURE() << "invalid test file: " << ivm_result_name(r);
        return false;
    }
    return true;
}

void worldVertex(const ivm_file& f, uint32_t cluster, uint32_t vertex, double out[3]) {
    for (int k = 0; k < 3; ++k)
        out[k] = (f.frame->translation[k] + f.clusters[cluster].origin[k]) + double(f.positions[3ull * vertex + k]);
}

namespace {
uint32_t clusterOf(const ivm_file& f, uint32_t slot) {
    uint32_t lo = 0, hi = f.cluster_count;  // last cluster with first_triangle <= slot
    while (hi - lo > 1) {
        const uint32_t mid = (lo + hi) / 2;
        if (f.clusters[mid].first_triangle <= slot) lo = mid;
        else hi = mid;
    }
    return lo;
}

bool mollerTrumbore(const double* v0, const double* v1, const double* v2, const double* o, const double* d,
                    double* t, double* u, double* v) {
    double e1[3], e2[3], pv[3], tv[3], qv[3];
    sub(v1, v0, e1);
    sub(v2, v0, e2);
    cross(d, e2, pv);
    const double det = dot(e1, pv);
    if (det == 0) return false;
    const double inv = 1.0 / det;
    sub(o, v0, tv);
    *u = dot(tv, pv) * inv;
    cross(tv, e1, qv);
    *v = dot(d, qv) * inv;
    *t = dot(e2, qv) * inv;
    return true;
}
}  // namespace

bool referenceTriangle(const ivm_file& f, uint32_t slot, const double o[3], const double d[3], double* t, double* u,
                       double* v) {
    const uint32_t c = clusterOf(f, slot);
    double p[3][3];
    for (int j = 0; j < 3; ++j) worldVertex(f, c, f.indices[3ull * slot + j], p[j]);
    return mollerTrumbore(p[0], p[1], p[2], o, d, t, u, v);
}

RefHit referenceIntersect(const ivm_file& f, const double o[3], const double d[3], double tnear, double tfar) {
    RefHit best;
    best.t = tfar;
    for (uint32_t c = 0; c < f.cluster_count; ++c) {
        const ivm_cluster& cl = f.clusters[c];
        for (uint32_t s = cl.first_triangle; s < cl.first_triangle + cl.triangle_count; ++s) {
            if (f.triangle_flags[s] & IVM_TRI_DEGENERATE) continue;
            double p[3][3];
            for (int j = 0; j < 3; ++j) worldVertex(f, c, f.indices[3ull * s + j], p[j]);
            double t, u, v;
            if (!mollerTrumbore(p[0], p[1], p[2], o, d, &t, &u, &v)) continue;
            if (!(u >= 0 && v >= 0 && u + v <= 1 && t > tnear && t < best.t)) continue;
            best.hit = true;
            best.t = t;
            best.u = u;
            best.v = v;
            best.triangle = s;
            double e1[3], e2[3];
            sub(p[1], p[0], e1);
            sub(p[2], p[0], e2);
            cross(e1, e2, best.normal);
            const double l = std::sqrt(dot(best.normal, best.normal));
            for (double& x : best.normal) x /= l;
        }
    }
    return best;
}

const double kGrazingCubeRayOrigin[3] = {-0x1.02d3fbba5e9a6p+2, -0x1.8e5a85c7722a1p+1, -0x1.46fab69b54636p-1};
const double kGrazingCubeRayDir[3] = {0x1.7cf8e86cd755fp-1, 0x1.560a180d11aa1p-1, 0x1.cff3ecd506f97p-8};

}  // namespace ivm::test
