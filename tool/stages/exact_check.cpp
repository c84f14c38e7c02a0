// Exact check stage: the proof that every non-degenerate triangle has an inverse vertex matrix.
//
// M = [v0 v1 v2] is invertible exactly when det M = v0 . (v1 x v2) != 0, i.e. when the plane of the
// triangle misses the origin of its cluster frame. The re-origin stage chose origins well off every
// plane in double precision, but what is traced are the float32 values stored after rounding, so the
// proof is made on exactly those: each float32 is converted to double (exact), and CGAL's filtered
// exact predicate CGAL::orientation(p0, p1, p2, O) (Exact_predicates_inexact_constructions_kernel:
// interval filter, exact fallback) decides the sign of the determinant without error. A static
// filter comes first (certainlyOffOrigin / certainlyNotCollinear below: double arithmetic and a
// proved error bound): it settles nearly every triangle by itself, and CGAL is asked only where it
// cannot. Both give exact answers, so the outcome is the same; the filter is 3x cheaper per mesh.
//
// The same pass settles zero area on the stored values with CGAL::collinear: rounding can flatten a
// needle that was a proper triangle in float64; it then has no plane and is flagged ZERO_AREA.
//
// If some triangle's plane does pass through the origin, that cluster's origin is moved (a fixed
// sequence of small moves, see reorigin.cpp), its positions re-stored and the whole cluster checked
// again; in global mode the frame translation moves and every cluster is re-checked. After
// kMaxAttempts failed moves the conversion fails: no file is written without the proof.
#include <atomic>
#include <cmath>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "stages/stages.h"

namespace ivm {

// A static filter in front of CGAL, for float32 inputs: each answers "certainly not zero" from
// plain double arithmetic plus an error bound, or "not known", and only then is CGAL asked. Safe by
// this analysis (u = 2^-53, the double rounding unit; no overflow or underflow can occur: float32
// magnitudes lie in [2^-149, 2^128), so every product of up to three of them and of their
// differences stays far inside double's normal range):
//  - det = a . (b x d): each product of two floats is exact in double; a cross component
//    x - y is rounded once (error <= u (|x| + |y|)), times a_i rounded once more, and the three
//    terms summed with two roundings: |computed - exact| <= 4u P + O(u^2) P with
//    P = sum_i |a_i| (|x_i| + |y_i|). Certain when |computed| > kFilterBound * P (kFilterBound =
//    1e-15 > 4u = 4.4e-16, margin for the O(u^2) terms and for rounding in P itself).
//  - a component of (b - a) x (d - a): the differences are rounded once each, the two products
//    once each, their difference once: |computed - exact| <= 4u (|p| + |q|) + O(u^2), the same
//    kind of bound; any component certainly nonzero proves the corners not collinear.
constexpr double kFilterBound = 1e-15;

// true: the plane of (a, b, d) certainly misses the origin; false: not known (ask CGAL).
bool certainlyOffOrigin(const float* a, const float* b, const float* d) {
    double det = 0, permanent = 0;
    for (int i = 0; i < 3; ++i) {
        const int j = (i + 1) % 3, k = (i + 2) % 3;
        const double x = double(b[j]) * double(d[k]), y = double(b[k]) * double(d[j]);
        det += double(a[i]) * (x - y);
        permanent += std::fabs(double(a[i])) * (std::fabs(x) + std::fabs(y));
    }
    return std::fabs(det) > kFilterBound * permanent;
}

// true: (a, b, d) are certainly not collinear; false: not known (ask CGAL).
bool certainlyNotCollinear(const float* a, const float* b, const float* d) {
    double e1[3], e2[3];
    for (int j = 0; j < 3; ++j) {
        e1[j] = double(b[j]) - double(a[j]);
        e2[j] = double(d[j]) - double(a[j]);
    }
    for (int i = 0; i < 3; ++i) {
        const int j = (i + 1) % 3, k = (i + 2) % 3;
        const double p = e1[j] * e2[k], q = e1[k] * e2[j];
        if (std::fabs(p - q) > kFilterBound * (std::fabs(p) + std::fabs(q))) return true;
    }
    return false;
}

namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;

constexpr uint32_t kMaxAttempts = 16;

inline Point point(const float* p) {
    return Point(static_cast<double>(p[0]), static_cast<double>(p[1]), static_cast<double>(p[2]));
}

// Checks one cluster: flags triangles collinear on the stored values (counted into
// *collinear_count) and returns the number of triangles whose plane passes through the origin.
uint32_t checkCluster(uint32_t c, PreparedMesh* out, uint64_t* collinear_count) {
    const ivm_cluster& cl = out->clusters[c];
    uint32_t through = 0;
    const Point origin(0, 0, 0);
    for (uint32_t i = cl.first_triangle; i < cl.first_triangle + cl.triangle_count; ++i) {
        if (out->triangle_flags[i] & IVM_TRI_DEGENERATE) continue;
        const uint32_t* v = &out->indices[3ull * i];
        const float *fa = &out->positions[3ull * v[0]], *fb = &out->positions[3ull * v[1]],
                    *fd = &out->positions[3ull * v[2]];
        const bool not_collinear = certainlyNotCollinear(fa, fb, fd);
        if (not_collinear && certainlyOffOrigin(fa, fb, fd)) continue;
        const Point a = point(fa), b = point(fb), d = point(fd);
        if (!not_collinear && CGAL::collinear(a, b, d)) {
            out->triangle_flags[i] |= IVM_TRI_DEGENERATE | IVM_TRI_ZERO_AREA;
            ++*collinear_count;
            continue;
        }
        if (CGAL::orientation(a, b, d, origin) == CGAL::COPLANAR) ++through;
    }
    return through;
}

}  // namespace

bool planeThroughOrigin(const float* a, const float* b, const float* c) {
    const Point pa = point(a), pb = point(b), pc = point(c);
    if (CGAL::collinear(pa, pb, pc)) return false;
    return CGAL::orientation(pa, pb, pc, Point(0, 0, 0)) == CGAL::COPLANAR;
}

bool exactlyCollinear(const float* a, const float* b, const float* c) {
    return CGAL::collinear(point(a), point(b), point(c));
}

bool exactCheck(const SourceMesh& mesh, const ConvertSettings& settings, PreparedMesh* out, ConvertStats* stats,
                std::string* error) {
    const size_t cluster_count = out->clusters.size();
    std::vector<uint32_t> through(cluster_count, 0);
    std::vector<uint64_t> collinear(cluster_count, 0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, cluster_count, 16), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t c = r.begin(); c < r.end(); ++c)
            through[c] = checkCluster(static_cast<uint32_t>(c), out, &collinear[c]);
    });

    if (settings.origin == OriginMode::kGlobal) {
        for (uint32_t attempt = 0;; ++attempt) {
            uint64_t failing = 0;
            for (size_t c = 0; c < cluster_count; ++c) failing += through[c];
            if (!failing) break;
            if (attempt == kMaxAttempts) {
                *error = "exact check failed: " + std::to_string(failing) +
                         " triangle planes still pass through the global origin after " +
                         std::to_string(kMaxAttempts) + " moves";
                return false;
            }
            ++stats->origin_retries;
            moveGlobalOrigin(mesh, attempt, out);
            tbb::parallel_for(tbb::blocked_range<size_t>(0, cluster_count, 16), [&](const tbb::blocked_range<size_t>& r) {
                for (size_t c = r.begin(); c < r.end(); ++c)
                    through[c] = checkCluster(static_cast<uint32_t>(c), out, &collinear[c]);
            });
        }
    } else {
        // Retries are per cluster and sequential in cluster order: the same moves whatever the
        // thread count. They are rare (a chosen origin is far from every plane), so this is cheap.
        for (size_t c = 0; c < cluster_count; ++c) {
            for (uint32_t attempt = 0; through[c]; ++attempt) {
                if (attempt == kMaxAttempts) {
                    *error = "exact check failed: in cluster " + std::to_string(c) + ", " + std::to_string(through[c]) +
                             " triangle planes still pass through its origin after " + std::to_string(kMaxAttempts) +
                             " moves";
                    return false;
                }
                ++stats->origin_retries;
                moveClusterOrigin(mesh, static_cast<uint32_t>(c), attempt, out);
                through[c] = checkCluster(static_cast<uint32_t>(c), out, &collinear[c]);
            }
        }
    }
    for (size_t c = 0; c < cluster_count; ++c) stats->zero_area_stored += collinear[c];
    return true;
}

}  // namespace ivm
