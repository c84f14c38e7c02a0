// Re-origin stage: where the origin of each cluster's coordinates goes.
//
// Why it matters: the IVM of a triangle exists only if the triangle's plane misses the origin, and
// the error of barycentrics computed with the rounded inverse is bounded by kappa(M) * eps, with
// kappa(M) = ||M|| ||M^-1|| growing roughly like D^2 / (h * a) for a triangle at distance D from the
// origin, h from the origin to its plane and altitude a. The origin must be near the triangles (D
// small) and well off every plane (h comparable to D). Local mode gives every cluster its own origin;
// global mode one for the whole mesh (the classic IVM set-up, kept for comparison and for consumers
// without per-cluster origins).
//
// Local mode, per cluster: candidates around the centroid c of its triangles, pushed along the
// average normal (and the six axis directions, for clusters whose normals cancel) by 0.5, 1 and 2
// cluster radii, plus c itself, scored by the worst triangle's kappa_inf(M) computed in double (the
// very quantity compute_ivm.cpp reports, so the choice optimises the reported bound). The best one is
// refined by a pattern search (axis moves, step halved when none improves) over the 8 worst triangles
// only, then re-scored on all and kept only if it really is better. Ties go to the earlier candidate:
// deterministic. Then, if the cluster's worst kappa is still above the ill-conditioning threshold,
// the cluster is cut in two halves of its range (median splits: cluster.cpp) and each half gets its
// own origin: a long or strongly curved cluster cannot have one good origin, its halves can. A cut is
// kept only if it lowers the worst kappa by a tenth; slivers, whose kappa no origin fixes, so stop the
// cutting. A cut halves the whole range even where only a few triangles needed another origin, so the
// pieces are then regrouped (groupPieces): each triangle may go with any of the pieces' origins that
// keeps its kappa under the threshold or no worse than its own piece's, and the fewest origins that
// take them all become the cluster's pieces, its triangles moved within its range to match (the
// BVH stage orders them within a cluster anyway).
//
// Global mode: candidates spread over the mesh's box (a fixed Halton set), scored by the smallest
// plane clearance relative to triangle size, min_t h_t / s_t, over all triangles.
//
// Frame translation: in local mode the box centre rounded to float32 (a short, exact number that
// brings all cluster origins near zero); in global mode the chosen point itself.
//
// Stored positions (storeLocalPositions) are float32((world - translation) - origin): computed in
// double, rounded once by the store into the float array.
#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>

#include <immintrin.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "stages/stages.h"
#include "large_buffer.h"
#include "vec3.h"

namespace ivm {
namespace {

constexpr int kRefineSteps = 6;
constexpr size_t kActiveTriangles = 8;
// kappa above which the error bound kappa * FLT_EPSILON exceeds 1e-5 (IVM_TRI_ILL_CONDITIONED).
constexpr double kKappaTarget = 1e-5 / FLT_EPSILON;
constexpr int kMaxSplitDepth = 4;
// Ranges of at most this many triangles score every candidate origin whole, at once (chooseOrigin).
constexpr size_t kScoredAtOnce = 16;
// The most pieces one cluster can be cut into: halves kMaxSplitDepth times.
constexpr size_t kMaxPieces = size_t{1} << kMaxSplitDepth;

struct TriangleGeometry {
    double p[3][3];  // corners relative to the frame translation
    double c[3];     // centroid
    double n[3];     // unit normal
    double area[3];  // (p1 - p0) x (p2 - p0): twice the area along the normal, not normalised
    double s;        // longest edge
};

inline bool finite3(const double* p) { return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]); }

using vec3::cross;
inline double norm(const double* a) { return std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]); }

inline double norm2(const double* a) { return a[0] * a[0] + a[1] * a[1] + a[2] * a[2]; }

// `with_normal`: fill g->n (only the global score reads it). Without it the test for a usable normal
// is done on the squared length: sqrt(x) > 0 and finite exactly when x is, so the same triangles pass.
bool triangleGeometry(const double* a, const double* b, const double* c, const double* T, TriangleGeometry* g,
                      bool with_normal = true) {
    for (int j = 0; j < 3; ++j) {
        g->p[0][j] = a[j] - T[j];
        g->p[1][j] = b[j] - T[j];
        g->p[2][j] = c[j] - T[j];
    }
    double e1[3], e2[3], e3[3], n[3];
    for (int j = 0; j < 3; ++j) {
        e1[j] = g->p[1][j] - g->p[0][j];
        e2[j] = g->p[2][j] - g->p[0][j];
        e3[j] = g->p[2][j] - g->p[1][j];
    }
    cross(e1, e2, n);
    for (int j = 0; j < 3; ++j) g->area[j] = n[j];
    if (with_normal) {
        const double len = norm(n);
        if (!(len > 0) || !std::isfinite(len)) return false;
        for (int j = 0; j < 3; ++j) g->n[j] = n[j] / len;
    } else {
        const double len2 = norm2(n);
        if (!(len2 > 0) || !std::isfinite(len2)) return false;
    }
    for (int j = 0; j < 3; ++j) g->c[j] = (g->p[0][j] + g->p[1][j] + g->p[2][j]) / 3.0;
    // The longest edge: sqrt is correctly rounded and monotone, so the root of the largest square is
    // the largest root, bit for bit.
    g->s = std::sqrt(std::max(norm2(e1), std::max(norm2(e2), norm2(e3))));
    return true;
}

// The corners of a cluster's triangles once more, laid out for evaluating kappa four triangles at a
// time: corner k, axis j of triangle i at x[(3k + j) * stride + i]. Each lane does the operations of
// the scalar formula in the same order, with IEEE +, -, *, / only and no contraction
// (-ffp-contract=off), so every value is bit-identical to the scalar one whatever the vector width
// the CPU runs (target_clones below); SIMD changes only the speed. Lanes past a range's end are masked
// to 0, which no maximum notices (kappa >= 0).
struct CornerLanes {
    std::vector<double> x;
    size_t stride = 0;

    void assign(const std::vector<TriangleGeometry>& geo) {
        // Room for a whole block of 4 past the last triangle, so a tail block is read in bounds.
        stride = (geo.size() + 3) / 4 * 4 + 4;
        x.assign(9 * stride, 0.0);
        for (size_t i = 0; i < geo.size(); ++i)
            for (int k = 0; k < 3; ++k)
                for (int j = 0; j < 3; ++j) x[(3 * k + j) * stride + i] = geo[i].p[k][j];
    }
};

// The helpers below are always inlined into the kernels, so how a 32-byte vector would be passed to
// a real call (which differs with and without AVX: -Wpsabi) never matters.
#pragma GCC diagnostic ignored "-Wpsabi"
typedef double Lanes __attribute__((vector_size(32)));
typedef long long LaneBits __attribute__((vector_size(32)));
typedef double Lanes8 __attribute__((vector_size(64)));
typedef long long LaneBits8 __attribute__((vector_size(64)));

inline __attribute__((always_inline)) Lanes loadLanes(const double* p) {
    Lanes v;
    std::memcpy(&v, p, sizeof v);
    return v;
}
// |v| lane by lane (clears the sign bit), for either width.
template <typename V, typename Bits>
inline __attribute__((always_inline)) V absOf(V v) {
    return reinterpret_cast<V>(reinterpret_cast<Bits>(v) & 0x7fffffffffffffffll);
}
inline __attribute__((always_inline)) Lanes absLanes(Lanes v) { return absOf<Lanes, LaneBits>(v); }
// std::max(a, b) lane by lane: (a < b) ? b : a, the same choice for every input, NaN included.
template <typename V>
inline __attribute__((always_inline)) V maxLanes(V a, V b) {
    return a < b ? b : a;
}

// The cofactor rows of M = [v0 v1 v2]: c[k] = v[k+1] x v[k+2] (so c[k] . v[k] = det M), lane by
// lane. kappaOfColumns and refineOrigin's rank-1 scoring share it, so both get the same bits.
template <typename V>
inline __attribute__((always_inline)) void cofactorRows(const V (&v)[3][3], V (&c)[3][3]) {
    for (int k = 0; k < 3; ++k) {
        const V* a = v[(k + 1) % 3];
        const V* b = v[(k + 2) % 3];
        c[k][0] = a[1] * b[2] - a[2] * b[1];
        c[k][1] = a[2] * b[0] - a[0] * b[2];
        c[k][2] = a[0] * b[1] - a[1] * b[0];
    }
}

// kappa_inf of M = [v0 v1 v2] lane by lane, as compute_ivm.cpp defines it (in double here: it only
// steers the choice), from the columns v[k][axis]; infinite when the plane passes through the origin.
// The one formula behind both layouts below (lanes = triangles, lanes = origins) and both widths, so
// a (triangle, origin) pair gets the same bits in each: IEEE +, -, *, / lane by lane, in one order.
template <typename V, typename Bits>
inline __attribute__((always_inline)) V kappaOfColumns(const V (&v)[3][3]) {
    V c[3][3];
    cofactorRows(v, c);
    // absOf itself, not a lambda around it: a lambda taking a 64-byte vector is a function of its
    // own to GCC, which warns (-Wpsabi, outside the pragma's reach) wherever it is not inlined yet.
#define IVM_ABS(x) absOf<V, Bits>(x)
    const V det = IVM_ABS(v[0][0] * c[0][0] + v[0][1] * c[0][1] + v[0][2] * c[0][2]);
    const V zero = {};
    V nm = zero, ni = zero;
    for (int j = 0; j < 3; ++j) nm = maxLanes(nm, IVM_ABS(v[0][j]) + IVM_ABS(v[1][j]) + IVM_ABS(v[2][j]));
    for (int k = 0; k < 3; ++k) ni = maxLanes(ni, IVM_ABS(c[k][0]) + IVM_ABS(c[k][1]) + IVM_ABS(c[k][2]));
    const V kap = nm * ni / det;
    // isfinite(kap) ? kap : HUGE_VAL (kap is never negative; NaN fails the comparison).
    const V huge = zero + HUGE_VAL;
    return IVM_ABS(kap) <= DBL_MAX ? kap : huge;
#undef IVM_ABS
}

// kappa with v_k = p_k - o for triangles first .. first+3 of `lanes`; 0 for lanes at index >= end.
inline __attribute__((always_inline)) Lanes kappaLanes(const CornerLanes& lanes, size_t first, size_t end,
                                                       const double* o) {
    const double* x = lanes.x.data() + first;
    const size_t stride = lanes.stride;
    Lanes v[3][3];
    for (int k = 0; k < 3; ++k)
        for (int j = 0; j < 3; ++j) v[k][j] = loadLanes(x + (3 * k + j) * stride) - o[j];
    const Lanes result = kappaOfColumns<Lanes, LaneBits>(v);
    const Lanes zero = {0, 0, 0, 0};
    const LaneBits lane = {0, 1, 2, 3};
    const LaneBits past = static_cast<long long>(end - first) <= lane;  // all ones where past the end
    return past ? zero : result;  // vector ?: selects per lane
}

// The exact worst kappa over triangles geo[0 .. count) for each of 8 origins (lanes = origins): the
// candidates' lower bounds, all scored together on one block of triangles. 8 lanes are one AVX-512
// register (and 32 of them hold the whole formula without spilling); the other clones split them.
// `each` (optional) receives every pair's kappa too: triangle i's 8 at each[8i .. 8i + 8).
__attribute__((target_clones("avx512f", "avx2", "default"))) void worstKappaPerOrigin(const TriangleGeometry* geo,
                                                                                       size_t count,
                                                                                       const double (&origins)[3][8],
                                                                                       double* out,
                                                                                       double* each = nullptr) {
    Lanes8 o[3];
    for (int j = 0; j < 3; ++j) std::memcpy(&o[j], origins[j], sizeof o[j]);
    Lanes8 worst = {};
    for (size_t i = 0; i < count; ++i) {
        Lanes8 v[3][3];
        for (int k = 0; k < 3; ++k)
            for (int j = 0; j < 3; ++j) v[k][j] = geo[i].p[k][j] - o[j];
        const Lanes8 kap = kappaOfColumns<Lanes8, LaneBits8>(v);
        if (each) std::memcpy(each + 8 * i, &kap, sizeof kap);
        worst = maxLanes(worst, kap);
    }
    std::memcpy(out, &worst, sizeof worst);
}

// The pattern search over at most 8 triangles (the active set), one triangle per lane: corner k,
// axis j of lane l at corners[3k + j][l]; lanes past the set repeat its first triangle, which changes
// no maximum. Moves (axis a, sign) are tried in order from the current point, each taken when its
// worst kappa beats the best so far; a round without a taken move halves the step. Returns the best
// worst kappa and leaves its point in `o`. One call does the whole search, so the moves stay in
// registers and a move that loses (most do) costs one vector evaluation.
//
// A move is scored from the current point's cofactors, not from scratch. Moving the origin by d along
// e_a subtracts d from row a of M = [v0 v1 v2] (a rank-1 change), so each cofactor row
// c_k = v_{k+1} x v_{k+2} becomes c_k - d e_a x (p_{k+2} - p_{k+1}): linear in d, with the edge from
// the corners (no origin in it), and det(M) becomes det(M) - d (c_0 + c_1 + c_2)_a (the determinant
// lemma). That is about half the operations of a fresh kappa. Only a taken move recomputes its point
// from the corners with kappaOfColumns, and local_best is that fresh value, so nothing drifts and the
// value returned is the fresh formula's at `o`, bit for bit (chooseOrigin relies on that).
//
// Whether a move wins is asked of its lanes directly: max_l kappa_l < best exactly when every lane is
// below best (kappa is never negative; a NaN or infinite lane, which the formula's clamp makes
// HUGE_VAL, fails `< best` either way), so the move's maximum is never formed. With AVX-512 that is
// one compare into a mask register and a mask test (kMaskTest); the horizontal maximum was a chain
// of 7 dependent maxima on the path to every move's branch. The portable clones keep the maximum
// (a vector compare's lanes cannot be tested at once there without it).
// The maximum of v's lanes in every lane of *out, by three exchanges of halves, quarters and
// neighbours: what the AVX-512 search's mask test compares against, without taking the lanes apart
// and broadcasting the result back (that chain sat between a taken move and the next move's test).
// The value is worstOf's: a maximum of kappas, which are never NaN (the formula's clamp), does not
// depend on the order.
inline __attribute__((always_inline)) void maxInEveryLane(const Lanes8& v, Lanes8* out) {
    typedef LaneBits8 S;
    Lanes8 m = maxLanes(v, __builtin_shuffle(v, S{4, 5, 6, 7, 0, 1, 2, 3}));
    m = maxLanes(m, __builtin_shuffle(m, S{2, 3, 0, 1, 6, 7, 4, 5}));
    *out = maxLanes(m, __builtin_shuffle(m, S{1, 0, 3, 2, 5, 4, 7, 6}));
}

template <bool kMaskTest>
inline __attribute__((always_inline)) double refineOriginWith(const double (&corners)[9][8], double step,
                                                              double* o, int* worst_lane) {
    typedef Lanes8 V;
    const auto abs = [](V x) { return absOf<V, LaneBits8>(x); };
    V p[9];
    for (int i = 0; i < 9; ++i) std::memcpy(&p[i], corners[i], sizeof p[i]);
    // edge[k][j] = p_{k+2} - p_{k+1}, axis j: what cofactor row k moves by, per unit of d.
    V edge[3][3];
    for (int k = 0; k < 3; ++k)
        for (int j = 0; j < 3; ++j) edge[k][j] = p[3 * ((k + 2) % 3) + j] - p[3 * ((k + 1) % 3) + j];
    const auto worstOf = [](V kap) {
        double worst = kap[0];
        for (int l = 1; l < 8; ++l) worst = std::max(worst, kap[l]);
        return worst;
    };
    // The current point: its cofactor rows, signed determinant, row sums of |M| and cofactor sums,
    // its kappas and (mask test) their maximum in every lane.
    V c[3][3], det, row[3], csum[3], kap_here, best_lanes;
    const auto setBase = [&](const double* m) {
        V v[3][3];
        for (int k = 0; k < 3; ++k)
            for (int j = 0; j < 3; ++j) v[k][j] = p[3 * k + j] - m[j];
        cofactorRows(v, c);
        det = v[0][0] * c[0][0] + v[0][1] * c[0][1] + v[0][2] * c[0][2];
        for (int j = 0; j < 3; ++j) row[j] = abs(v[0][j]) + abs(v[1][j]) + abs(v[2][j]);
        for (int j = 0; j < 3; ++j) csum[j] = c[0][j] + c[1][j] + c[2][j];
        kap_here = kappaOfColumns<V, LaneBits8>(v);
        if constexpr (kMaskTest) {
            maxInEveryLane(kap_here, &best_lanes);
            return best_lanes[0];
        } else {
            return worstOf(kap_here);
        }
    };
    // Whether kappa_inf at the current point moved by d along axis A, landing on coordinate `ma` of
    // axis A, is below `best` in every lane (A a constant, so every index below is fixed at compile
    // time and the state stays in registers).
    const auto movedBeats = [&](auto axis, double d, double ma, double best) {
        constexpr int a = decltype(axis)::value, a1 = (a + 1) % 3, a2 = (a + 2) % 3;
        const V zero = {};
        const V va[3] = {p[a] - ma, p[3 + a] - ma, p[6 + a] - ma};
        V nm = zero;
        for (int j = 0; j < 3; ++j) nm = maxLanes(nm, j == a ? abs(va[0]) + abs(va[1]) + abs(va[2]) : row[j]);
        V ni = zero;
        for (int k = 0; k < 3; ++k) {
            V ck[3];
            ck[a] = c[k][a];
            ck[a1] = c[k][a1] + d * edge[k][a2];
            ck[a2] = c[k][a2] - d * edge[k][a1];
            ni = maxLanes(ni, abs(ck[0]) + abs(ck[1]) + abs(ck[2]));
        }
        const V kap = nm * ni / abs(det - d * csum[a]);
        if constexpr (kMaskTest) {
            // vcmppd predicate 0x15 (not less than, unordered true): a lane that is not below best.
            // Inline assembly, not intrinsics: this lambda has no target attribute of its own (it is
            // only ever inlined into refineOrigin512, which has AVX-512F). best_lanes holds `best`.
            (void)best;
            bool all_below;
            asm("vcmppd $0x15, %[best], %[kap], %%k1\n\tkortestw %%k1, %%k1"
                : "=@ccz"(all_below)
                : [kap] "v"(kap), [best] "v"(best_lanes)
                : "k1");
            return all_below;
        } else {
            const V huge = zero + HUGE_VAL;
            return worstOf(abs(kap) <= DBL_MAX ? kap : huge) < best;
        }
    };
    double local_best = setBase(o);
    // The point the search last moved away from: a move that lands on it again, bit for bit (the
    // step back after a move, when (x - s) + s rounds to x), is not evaluated. Every point evaluated
    // so far scores at least local_best (each one that scored less became it, up to the rounding of
    // the two formulas), so that move would not be taken.
    double left[3];
    bool moved = false;
    bool improved = false;
    const auto tryAxis = [&](auto axis) {
        constexpr int a = decltype(axis)::value;
        for (int sgn = -1; sgn <= 1; sgn += 2) {
            double m[3] = {o[0], o[1], o[2]};
            m[a] += sgn * step;
            if (moved && std::memcmp(m, left, sizeof m) == 0) continue;
            if (movedBeats(axis, m[a] - o[a], m[a], local_best)) {
                local_best = setBase(m);
                std::copy(o, o + 3, left);
                moved = true;
                std::copy(m, m + 3, o);
                improved = true;
            }
        }
    };
    for (int iteration = 0; iteration < kRefineSteps; ++iteration) {
        improved = false;
        tryAxis(std::integral_constant<int, 0>());
        tryAxis(std::integral_constant<int, 1>());
        tryAxis(std::integral_constant<int, 2>());
        if (!improved) step *= 0.5;
    }
    // The lane that sets the maximum at the final point (the first of equal ones).
    int lane = 0;
    while (lane < 7 && !(kap_here[lane] == local_best)) ++lane;
    *worst_lane = lane;
    return local_best;
}

// The search twice: AVX-512 with the mask test, AVX2 and the baseline with the maximum. One choice
// at run time (the same test as target_clones' resolver): a target attribute cannot be given to one
// instantiation of a template, and the body's lambdas carry none of their own.
__attribute__((target("avx512f"))) double refineOrigin512(const double (&corners)[9][8], double step, double* o,
                                                          int* worst_lane) {
    return refineOriginWith<true>(corners, step, o, worst_lane);
}
__attribute__((target_clones("avx2", "default"))) double refineOriginPortable(const double (&corners)[9][8],
                                                                              double step, double* o,
                                                                              int* worst_lane) {
    return refineOriginWith<false>(corners, step, o, worst_lane);
}
// Returns the best worst kappa, leaves its point in `o` and the lane that sets it in *worst_lane.
double refineOrigin(const double (&corners)[9][8], double step, double* o, int* worst_lane) {
    static const bool has_avx512 = __builtin_cpu_supports("avx512f");
    return has_avx512 ? refineOrigin512(corners, step, o, worst_lane)
                      : refineOriginPortable(corners, step, o, worst_lane);
}

inline __attribute__((always_inline)) double maxOfLanes(Lanes v) {
    double m = v[0];
    for (int l = 1; l < 4; ++l) m = std::max(m, v[l]);
    return m;
}

// The largest kappa over triangles [begin, end) of `lanes`, or some value >= `bound` as soon as one
// reaches it (the caller only wants to know whether a candidate beats `bound`).
//
// `hint` (optional) names the block of four to look at first and receives the one that set the
// result: the triangle that sank the last candidate usually sinks the next one too, so losers are
// dropped after a block or two instead of a scan. The order changes nothing else: the maximum is
// exact (kappa is never NaN), and a rejected candidate's value is only ever compared against `bound`.
//
// `each` (optional) receives every scanned block's kappas at each[4b .. 4b + 4), as allKappas writes
// them: after a scan that returns below `bound` (it saw every block) that is all of them.
__attribute__((target_clones("avx2", "default"))) double worstKappa(const CornerLanes& lanes, size_t begin,
                                                                    size_t end, const double* o,
                                                                    double bound = HUGE_VAL,
                                                                    size_t* hint = nullptr,
                                                                    double* each = nullptr) {
    const size_t blocks = (end - begin + 3) / 4;
    const size_t start = hint && *hint < blocks ? *hint : 0;
    double worst = 0;
    size_t arg = start;
    for (size_t n = 0, b = start; n < blocks; ++n, b = b + 1 == blocks ? 0 : b + 1) {
        const Lanes block = kappaLanes(lanes, begin + 4 * b, end, o);
        if (each) std::memcpy(each + 4 * b, &block, sizeof block);
        const double k = maxOfLanes(block);
        if (worst < k) {
            worst = k;
            arg = b;
        }
        if (worst >= bound) break;
    }
    if (hint) *hint = arg;
    return worst;
}

// kappa of every triangle [begin, end) of `lanes`, into out[0 .. end - begin) (rounded up to 4).
__attribute__((target_clones("avx2", "default"))) void allKappas(const CornerLanes& lanes, size_t begin, size_t end,
                                                                 const double* o, double* out) {
    for (size_t first = begin; first < end; first += 4) {
        const Lanes k = kappaLanes(lanes, first, end, o);
        std::memcpy(out + (first - begin), &k, sizeof k);
    }
}

// The non-degenerate triangles of file range [begin, end), relative to T, with their file positions.
void gatherRange(const SourceMesh& mesh, const PreparedMesh& out, uint32_t begin, uint32_t end, const double* T,
                 std::vector<TriangleGeometry>* geo, std::vector<uint32_t>* file_index = nullptr) {
    geo->clear();
    if (file_index) file_index->clear();
    // The corners are scattered over the source arrays (clusters follow space, vertices the file):
    // ask for the ones a few triangles ahead (past `end` too: the next cluster is the next range),
    // and for the index triples further ahead still, since finding a triangle's corners needs its
    // indices first (without that, the index load was half of this loop's time, waiting on memory).
    constexpr uint32_t kAhead = 6, kIndicesAhead = 24;
    const size_t triangles = out.source_triangles.size();
    for (uint32_t i = begin; i < end; ++i) {
        if (i + kIndicesAhead < triangles) __builtin_prefetch(&mesh.indices[3ull * out.source_triangles[i + kIndicesAhead]]);
        if (i + kAhead < triangles) {
            const uint32_t* w = &mesh.indices[3ull * out.source_triangles[i + kAhead]];
            // A corner's 24 bytes straddle two cache lines in a quarter of the vertices: both lines.
            for (int k = 0; k < 3; ++k)
                if (w[k] < mesh.vertexCount()) {
                    __builtin_prefetch(&mesh.positions[3ull * w[k]]);
                    __builtin_prefetch(&mesh.positions[3ull * w[k] + 2]);
                }
        }
        if (out.triangle_flags[i] & IVM_TRI_DEGENERATE) continue;
        const uint32_t* v = &mesh.indices[3ull * out.source_triangles[i]];
        TriangleGeometry g;
        if (triangleGeometry(&mesh.positions[3ull * v[0]], &mesh.positions[3ull * v[1]], &mesh.positions[3ull * v[2]], T, &g,
                             /*with_normal=*/false)) {
            geo->push_back(g);
            if (file_index) file_index->push_back(i);
        }
    }
}

// Mean of the finite corners of [begin, end): the origin of a cluster with nothing to trace.
void finiteMean(const SourceMesh& mesh, const PreparedMesh& out, uint32_t begin, uint32_t end, const double* T,
                double* o) {
    double sum[3] = {0, 0, 0};
    size_t count = 0;
    for (uint32_t i = begin; i < end; ++i)
        for (int k = 0; k < 3; ++k) {
            const uint32_t v = mesh.indices[3ull * out.source_triangles[i] + k];
            if (v >= mesh.vertexCount()) continue;
            const double* p = &mesh.positions[3ull * v];
            if (!finite3(p)) continue;
            for (int j = 0; j < 3; ++j) sum[j] += p[j] - T[j];
            ++count;
        }
    for (int j = 0; j < 3; ++j) o[j] = count ? sum[j] / count : 0.0;
    if (!finite3(o)) o[0] = o[1] = o[2] = 0;
}

// A cluster's gathered triangles, in both layouts, and scratch for choosing its origins.
struct ClusterTriangles {
    std::vector<TriangleGeometry> geo;   // in file order
    std::vector<uint32_t> file_index;    // file triangle index of geo[i]
    CornerLanes lanes;                   // geo's corners, four triangles at a time
    std::vector<double> kappas;          // kappas of a range's triangles at its best origin so far
    std::vector<double> trial_kappas;    // and at the candidate being scanned
    std::vector<double> piece_kappas;              // groupPieces: kappa under each piece's origin
    std::vector<uint64_t> takes;                   // groupPieces: which origins may take which triangles
    std::vector<uint32_t> group;                   // groupPieces: each triangle's group
};

// The indices of the 8 largest of kappa[0 .. count) (count >= 8), ties to the smaller index: the
// set that ordering the keys (-kappa, index) and taking the first 8 gives. One pass keeping the 8 in
// descending order: a later index replaces only a strictly larger kappa, so among equal ones the
// earlier stay. The set's order is free (refineOrigin's lanes are only ever reduced by a maximum).
// Most elements fail the first comparison; an nth_element over (key, index) pairs cost about three
// times as much (its partition's branches mispredict).
void worstEightScalar(const double* kappa, size_t count, size_t (&active)[kActiveTriangles]) {
    double top[kActiveTriangles];
    size_t filled = 0;
    for (size_t i = 0; i < count; ++i) {
        const double k = kappa[i];
        if (filled == kActiveTriangles && !(k > top[kActiveTriangles - 1])) continue;
        size_t at = filled < kActiveTriangles ? filled++ : kActiveTriangles - 1;
        for (; at > 0 && k > top[at - 1]; --at) {
            top[at] = top[at - 1];
            active[at] = active[at - 1];
        }
        top[at] = k;
        active[at] = i;
    }
}

// The same 8, in the same order, kept in one 8-lane vector (lane 0 the largest) and its index
// vector: a triangle's kappa k goes in at the first lane holding less than k (lanes holding k or
// more stay ahead: ties to the smaller index), the lanes from there on move down one, the last one
// drops out. That is the scalar insertion's result, formed by a compare and two blends instead of a
// loop whose exit mispredicts on nearly every insertion; a kappa that beats no lane changes nothing.
// The vector starts full of -1, below every kappa (kappa >= 0 and never NaN: the formula clamps
// it), so the first 8 go in as the scalar fill puts them. The kappas are looked at 8 at a time
// against the last lane: only those that beat it can go in (the last lane only grows), and most
// blocks of 8 have none, one branch for the 8.
__attribute__((target("avx512f"), always_inline)) inline void insertWorst(double k, size_t i, Lanes8* top,
                                                                          LaneBits8* index) {
    const LaneBits8 down = {0, 0, 1, 2, 3, 4, 5, 6};       // lane l takes lane l - 1
    const LaneBits8 down_zero = {8, 0, 1, 2, 3, 4, 5, 6};  // the same, lane 0 from the second operand
    const LaneBits8 none = {};
    const Lanes8 kv = Lanes8{} + k;
    const LaneBits8 from = kv > *top;                                   // the slot and the lanes after it
    const LaneBits8 after = __builtin_shuffle(from, none, down_zero);  // the lanes after it
    const LaneBits8 iv = none + static_cast<long long>(i);
    *top = after ? __builtin_shuffle(*top, down) : (from ? kv : *top);
    *index = after ? __builtin_shuffle(*index, down) : (from ? iv : *index);
}

__attribute__((target("avx512f"))) void worstEightVector(const double* kappa, size_t count,
                                                          size_t (&active)[kActiveTriangles]) {
    static_assert(kActiveTriangles == 8, "one 8-lane vector");
    Lanes8 top = Lanes8{} - 1.0;
    LaneBits8 index = {};
    size_t i = 0;
    for (; i + 8 <= count; i += 8) {
        // Which of these 8 beat the last lane (vcmppd greater-than, ordered: no kappa is NaN).
        uint32_t bits = _mm512_cmp_pd_mask(_mm512_loadu_pd(kappa + i), _mm512_set1_pd(top[7]), _CMP_GT_OQ);
        for (; bits; bits &= bits - 1) {
            const size_t at = i + static_cast<size_t>(__builtin_ctz(bits));
            insertWorst(kappa[at], at, &top, &index);
        }
    }
    for (; i < count; ++i) insertWorst(kappa[i], i, &top, &index);
    for (size_t l = 0; l < kActiveTriangles; ++l) active[l] = static_cast<size_t>(index[l]);
}

void worstEight(const double* kappa, size_t count, size_t (&active)[kActiveTriangles]) {
    static const bool has_avx512 = __builtin_cpu_supports("avx512f");
    if (has_avx512)
        worstEightVector(kappa, count, active);
    else
        worstEightScalar(kappa, count, active);
}

// Best origin for the triangles [gb, ge) of `t` (non-empty); returns its worst kappa and, in
// *worst_near, the index (from gb) of a triangle that is likely the worst one.
double chooseOrigin(ClusterTriangles* t, size_t gb, size_t ge, double* origin, size_t* worst_near) {
    const TriangleGeometry* first = t->geo.data() + gb;
    const size_t count = ge - gb;
    const CornerLanes& lanes = t->lanes;
    double centre[3] = {0, 0, 0}, nsum[3] = {0, 0, 0}, edge = 0;
    for (size_t i = 0; i < count; ++i)
        for (int j = 0; j < 3; ++j) centre[j] += first[i].c[j];
    for (int j = 0; j < 3; ++j) centre[j] /= static_cast<double>(count);
    double radius = 0;
    for (size_t i = 0; i < count; ++i) {
        const TriangleGeometry& g = first[i];
        double d[3];
        for (int j = 0; j < 3; ++j) d[j] = g.c[j] - centre[j];
        // The cross product of the two edges from p0, computed once per triangle by
        // triangleGeometry (the same operations on the same corners), not once per call: the cut
        // searches its halves, and their halves, over the same triangles again.
        for (int j = 0; j < 3; ++j) nsum[j] += g.area[j];
        edge += g.s;
        radius = std::max(radius, norm(d) + g.s);
    }
    edge /= static_cast<double>(count);
    const double nlen = norm(nsum);
    const bool has_normal = nlen > 0 && std::isfinite(nlen);
    const double dirs[7][3] = {{has_normal ? nsum[0] / nlen : 0, has_normal ? nsum[1] / nlen : 0, has_normal ? nsum[2] / nlen : 0},
                               {1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    const double r = std::max(edge, radius);
    std::copy(centre, centre + 3, origin);
    // The origins tried, in order (ties go to the earlier one): the centre, then the candidates.
    double cand[3][16];
    int candidates = 0;
    const auto add = [&](double x, double y, double z) {
        cand[0][candidates] = x, cand[1][candidates] = y, cand[2][candidates] = z;
        ++candidates;
    };
    add(centre[0], centre[1], centre[2]);
    if (has_normal)
        for (double step : {0.5 * r, r, 2 * r})
            for (int sgn = -1; sgn <= 1; sgn += 2)
                add(centre[0] + sgn * step * dirs[0][0], centre[1] + sgn * step * dirs[0][1],
                    centre[2] + sgn * step * dirs[0][2]);
    for (int d = 1; d < 7; ++d) add(centre[0] + r * dirs[d][0], centre[1] + r * dirs[d][1], centre[2] + r * dirs[d][2]);
    // Each origin's worst kappa over triangles [from, from + n), 8 origins at a time (lanes =
    // origins; padded with the last one).
    // `each` (optional): every pair's kappa too, triangle i under origin 8h + l at each[(h n + i) 8 + l].
    const auto worstPerOrigin = [&](size_t from, size_t n, double* out, double* each) {
        for (int half = 0; half < 2 && 8 * half < candidates; ++half) {
            double part[3][8];
            for (int j = 0; j < 3; ++j)
                for (int l = 0; l < 8; ++l) part[j][l] = cand[j][std::min(8 * half + l, candidates - 1)];
            worstKappaPerOrigin(first + from, n, part, out + 8 * half, each ? each + 8 * n * half : nullptr);
        }
    };
    size_t hint = 0;
    double best;
    // The kappas of every triangle at the chosen origin, for the pattern search's active set (more
    // than 8 triangles): kept from the scoring that chose it, the same values allKappas would give
    // (the same formula, pair by pair).
    const size_t padded = (count + 3) / 4 * 4;
    t->kappas.resize(std::max(padded, 2 * 8 * kScoredAtOnce));
    double* kap_best = t->kappas.data();
    if (count <= kScoredAtOnce) {
        // A small range: every origin's exact worst kappa at once (the same value a scan gives, pair
        // by pair the same formula, and an exact maximum), and the first strictly best one kept, as
        // the scans below would keep it. No early exits to predict, no scan per candidate.
        double worst[16];
        const bool keep = count > kActiveTriangles;
        worstPerOrigin(0, count, worst, keep ? kap_best : nullptr);
        best = worst[0];
        int chosen = 0;
        for (int i = 1; i < candidates; ++i)
            if (worst[i] < best) {
                best = worst[i];
                chosen = i;
                for (int j = 0; j < 3; ++j) origin[j] = cand[j][i];
            }
        if (keep) {  // the chosen origin's column, to the front
            double column[kScoredAtOnce];
            const double* pairs = kap_best + 8 * count * (chosen / 8) + chosen % 8;
            for (size_t i = 0; i < count; ++i) column[i] = pairs[8 * i];
            std::copy(column, column + count, kap_best);
        }
    } else {
        t->trial_kappas.resize(padded);
        double* kap_trial = t->trial_kappas.data();
        best = worstKappa(lanes, gb, ge, centre, HUGE_VAL, &hint, kap_best);
        // A lower bound for every candidate at once: its worst kappa over the block of four that set
        // the centre's maximum. A candidate whose bound already reaches the best so far cannot win
        // (its full maximum is at least the bound), so it is dropped without a scan; the others are
        // scanned.
        double bound[16];
        const size_t block_first = 4 * hint;
        worstPerOrigin(block_first, std::min<size_t>(4, count - block_first), bound, nullptr);
        for (int i = 1; i < candidates; ++i) {
            if (bound[i] >= best) continue;
            const double o[3] = {cand[0][i], cand[1][i], cand[2][i]};
            const double k = worstKappa(lanes, gb, ge, o, best, &hint, kap_trial);
            if (k < best) {  // a complete scan: kap_trial holds all of this origin's kappas
                best = k;
                std::copy(o, o + 3, origin);
                std::swap(kap_best, kap_trial);
            }
        }
        // The centre stayed the choice with an infinite kappa: its scan may have stopped at the first
        // one (it reached its bound), so its kappas are computed whole.
        if (best == HUGE_VAL) allKappas(lanes, gb, ge, origin, kap_best);
    }
    // Pattern search over the worst few triangles (they decide the maximum), then a full re-check.
    static_assert(kActiveTriangles == 8, "the active set is one 8-lane vector in refineOrigin");
    size_t active[kActiveTriangles];
    const size_t active_count = std::min(count, kActiveTriangles);
    if (count <= kActiveTriangles) {
        for (size_t i = 0; i < count; ++i) active[i] = i;
    } else {
        worstEight(kap_best, count, active);
    }
    double corners[9][8];
    for (size_t l = 0; l < 8; ++l) {
        const TriangleGeometry& g = first[active[l < active_count ? l : 0]];
        for (int k = 0; k < 3; ++k)
            for (int j = 0; j < 3; ++j) corners[3 * k + j][l] = g.p[k][j];
    }
    double o[3] = {origin[0], origin[1], origin[2]};
    int worst_lane = 0;
    const double local_best = refineOrigin(corners, 0.25 * r, o, &worst_lane);
    // Re-scored on all triangles, unless the search never moved: `origin` itself scores `best`. When
    // the active set is all of them, local_best already is that score, bit for bit (same formula).
    bool scanned = false;
    if (o[0] != origin[0] || o[1] != origin[1] || o[2] != origin[2]) {
        if (count > kActiveTriangles) {
            const double k = worstKappa(lanes, gb, ge, o, best, &hint);
            scanned = true;
            if (k < best) {
                best = k;
                std::copy(o, o + 3, origin);
            }
        } else if (local_best < best) {
            best = local_best;
            std::copy(o, o + 3, origin);
        }
    }
    // Only an ordering hint for placeRange: the first triangle of the block of four that set the
    // last scan's maximum (the worst one's neighbour, or the worst itself, in most clusters), or,
    // without a scan, the active triangle that set the search's last maximum.
    if (scanned || count > kScoredAtOnce)
        *worst_near = std::min(4 * hint, count - 1);
    else
        *worst_near = active[worst_lane < static_cast<int>(active_count) ? worst_lane : 0];
    return best;
}

// Box of the finite source positions; false if there are none.
//
// On all threads: it was the stage's longest serial step. Each part keeps the first of equal values
// (std::min / std::max keep their first argument on a tie) and parts are joined left to right, so
// the result is the one pass's, bit for bit, whatever the split: that matters for -0 against +0,
// which compare equal and round to different translations.
bool finiteBox(const SourceMesh& mesh, double* lo, double* hi) {
    struct Box {
        double lo[3], hi[3];
        bool any;
    };
    Box empty{{HUGE_VAL, HUGE_VAL, HUGE_VAL}, {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL}, false};
    const auto join = [](Box a, const Box& b) {
        if (!b.any) return a;
        if (!a.any) return b;
        for (int j = 0; j < 3; ++j) {
            a.lo[j] = std::min(a.lo[j], b.lo[j]);
            a.hi[j] = std::max(a.hi[j], b.hi[j]);
        }
        return a;
    };
    const Box box = tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, mesh.vertexCount(), 16384), empty,
        [&](const tbb::blocked_range<size_t>& r, Box b) {
            for (size_t v = r.begin(); v < r.end(); ++v) {
                const double* p = &mesh.positions[3 * v];
                if (!finite3(p)) continue;
                b.any = true;
                for (int j = 0; j < 3; ++j) {
                    b.lo[j] = std::min(b.lo[j], p[j]);
                    b.hi[j] = std::max(b.hi[j], p[j]);
                }
            }
            return b;
        },
        join);
    std::copy(box.lo, box.lo + 3, lo);
    std::copy(box.hi, box.hi + 3, hi);
    return box.any;
}

// Radical inverse in base b: the Halton sequence, a fixed spread of points in [0,1).
double halton(uint32_t i, uint32_t b) {
    double f = 1, r = 0;
    while (i > 0) {
        f /= b;
        r += f * (i % b);
        i /= b;
    }
    return r;
}

// Smallest h_t / s_t over the non-degenerate triangles for translation T (exact min: deterministic).
// Candidates are ranked on at most kGlobalSample triangles (every stride-th, a fixed subset); the
// exact check still proves every triangle afterwards.
constexpr size_t kGlobalSample = 1u << 16;
double globalScore(const SourceMesh& mesh, const PreparedMesh& out, const double* T) {
    const size_t n = out.source_triangles.size();
    const size_t stride = n > kGlobalSample ? (n + kGlobalSample - 1) / kGlobalSample : 1;
    return tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, (n + stride - 1) / stride, 2048), HUGE_VAL,
        [&](const tbb::blocked_range<size_t>& r, double worst) {
            for (size_t k = r.begin(); k < r.end(); ++k) {
                const size_t i = k * stride;
                if (out.triangle_flags[i] & IVM_TRI_DEGENERATE) continue;
                const uint32_t* v = &mesh.indices[3ull * out.source_triangles[i]];
                TriangleGeometry g;
                if (!triangleGeometry(&mesh.positions[3ull * v[0]], &mesh.positions[3ull * v[1]],
                                      &mesh.positions[3ull * v[2]], T, &g))
                    continue;
                const double h = std::fabs(g.n[0] * g.c[0] + g.n[1] * g.c[1] + g.n[2] * g.c[2]);
                worst = std::min(worst, h / g.s);
            }
            return worst;
        },
        [](double a, double b) { return std::min(a, b); });
}

// The retry directions: fixed, irregular unit-ish vectors, so that a move never lands on a plane
// the old origin was on by symmetry.
const double kMoves[8][3] = {{0.5773, 0.6172, 0.5345},  {-0.7071, 0.4082, 0.5774}, {0.2673, -0.8018, 0.5345},
                             {-0.4472, -0.3651, -0.8165}, {0.8944, -0.2236, 0.3873}, {-0.1826, 0.9129, -0.3651},
                             {0.6325, 0.3162, -0.7071},  {-0.3333, -0.6667, 0.6667}};

struct Piece {
    uint32_t begin, end;
    double origin[3];
};

// Origins for the file range [begin, end), cutting it in halves while that helps (header comment).
// `t` holds the cluster's gathered triangles (a sub-range's are the slice of them in its file range:
// gathering again would give the same ones in the same order). Appends the resulting pieces, in order.
//
// `cutoff`: the caller keeps this range's pieces only if *worst_out < cutoff (its own cut must lower
// its worst by a tenth). Whenever the full search would return a value below it, the result is that
// value and those pieces exactly; otherwise some value >= cutoff comes back, which the caller rejects
// as it would have rejected the true one. That lets a cut stop as soon as one half cannot beat the
// bound: the other half's search could not change the outcome. The half holding the range's worst
// triangle is tried first. At the top, cutoff = HUGE_VAL: the same pieces.
void placeRange(const SourceMesh& mesh, const PreparedMesh& out, uint32_t begin, uint32_t end, int depth,
                double cutoff, ClusterTriangles* t, std::vector<Piece>* pieces, double* worst_out) {
    const double* T = out.frame.translation;
    const size_t gb = std::lower_bound(t->file_index.begin(), t->file_index.end(), begin) - t->file_index.begin();
    const size_t ge = std::lower_bound(t->file_index.begin(), t->file_index.end(), end) - t->file_index.begin();
    Piece piece{begin, end, {0, 0, 0}};
    if (gb == ge) {
        finiteMean(mesh, out, begin, end, T, piece.origin);
        pieces->push_back(piece);
        *worst_out = 0;
        return;
    }
    size_t worst_near = 0;
    const double worst = chooseOrigin(t, gb, ge, piece.origin, &worst_near);
    if (worst <= kKappaTarget || depth >= kMaxSplitDepth || end - begin < 2) {
        pieces->push_back(piece);
        *worst_out = worst;
        return;
    }
    const uint32_t mid = begin + (end - begin) / 2;
    // The halves must both come in under keep_below for the cut to be kept and to matter above.
    const double keep_below = std::min(0.9 * worst, cutoff);
    // The half that holds (likely) the worst triangle is the likeliest to fail: it goes first.
    const bool low_first = t->file_index[gb + worst_near] < mid;
    // The halves append their pieces to `pieces` directly, the first-tried half's first; a kept cut
    // puts the low half's in front, a rejected one is cut off again (no vectors of their own to
    // allocate per cut).
    const size_t start = pieces->size();
    double first = 0, second = HUGE_VAL;
    placeRange(mesh, out, low_first ? begin : mid, low_first ? mid : end, depth + 1, keep_below, t, pieces, &first);
    const size_t split = pieces->size();
    if (first < keep_below)
        placeRange(mesh, out, low_first ? mid : begin, low_first ? end : mid, depth + 1, keep_below, t, pieces,
                   &second);
    if (first < keep_below && second < keep_below) {
        if (!low_first) std::rotate(pieces->begin() + start, pieces->begin() + split, pieces->end());
        *worst_out = std::max(first, second);
    } else {
        pieces->resize(start);
        pieces->push_back(piece);
        *worst_out = worst;
    }
}

// Regroups a cut cluster's triangles among the origins its pieces got. A triangle may go with any of
// them under which its kappa is at most kKappaTarget or no worse than under its own piece's origin;
// the fewest origins that take every triangle are chosen greedily (each time the one that takes most
// of the triangles not yet placed, ties to the earlier piece), and each triangle goes with the first
// chosen one that takes it. No triangle's kappa grows past max(kKappaTarget, its kappa in the cut),
// so the conditioning over the threshold is no worse, while pieces that the halving made where no
// triangle needed them fold back together (a cut is a median split of the whole range, even where
// only a few triangles needed another origin). The first taker, not the best one, keeps each group
// compact: giving every triangle its best chosen origin conditions a little better but scatters the
// groups (2CylinderEngine's incoherent rays: 1.9 cluster entries and 12.7 triangle tests a ray, as
// without the regrouping, against 1.7 and 11.5 with the first taker).
// The groups become consecutive ranges of the cluster's range, in the order chosen, each in file
// order; `order` gets the range's new order (old file indices), or stays empty when nothing moves.
// Degenerate triangles (not gathered) go with the first group.
void groupPieces(ClusterTriangles* t, uint32_t begin, uint32_t end, std::vector<Piece>* pieces,
                 std::vector<uint32_t>* order) {
    order->clear();
    std::vector<Piece>& p = *pieces;
    const size_t k = p.size(), n = t->geo.size();
    if (k < 2 || n == 0) return;
    const size_t padded = (n + 3) / 4 * 4;
    // kappa of every triangle under every piece's origin.
    std::vector<double>& kap = t->piece_kappas;
    kap.resize(k * padded);
    for (size_t j = 0; j < k; ++j) allKappas(t->lanes, 0, n, p[j].origin, kap.data() + j * padded);
    // takes[j]: a bit per triangle that piece j's origin may have (its kappa there at most
    // max(kKappaTarget, its kappa under its own piece's origin)); bit words of 64 triangles.
    const size_t words = (n + 63) / 64;
    std::vector<uint64_t>& takes = t->takes;
    takes.assign((k + 1) * words, 0);
    for (size_t i = 0, own = 0; i < n; ++i) {
        while (t->file_index[i] >= p[own].end) ++own;
        const double limit = std::max(kKappaTarget, kap[own * padded + i]);
        for (size_t j = 0; j < k; ++j)
            takes[j * words + i / 64] |= uint64_t{kap[j * padded + i] <= limit} << (i % 64);
    }
    uint64_t* const unplaced = takes.data() + k * words;
    for (size_t i = 0; i < n; ++i) unplaced[i / 64] |= uint64_t{1} << (i % 64);
    std::vector<uint32_t>& group = t->group;
    group.resize(n);
    uint32_t chosen[kMaxPieces];
    size_t groups = 0;
    for (size_t left = n; left > 0; ++groups) {
        size_t best = 0, best_count = 0;
        for (size_t j = 0; j < k; ++j) {
            size_t count = 0;
            for (size_t w = 0; w < words; ++w) count += __builtin_popcountll(takes[j * words + w] & unplaced[w]);
            if (count > best_count) best = j, best_count = count;
        }
        for (size_t w = 0; w < words; ++w) {
            uint64_t placed = takes[best * words + w] & unplaced[w];
            unplaced[w] &= ~placed;
            for (; placed; placed &= placed - 1) group[64 * w + __builtin_ctzll(placed)] = static_cast<uint32_t>(groups);
        }
        chosen[groups] = static_cast<uint32_t>(best);
        left -= best_count;
    }
    if (groups == k) return;  // every origin is needed: the cut's pieces stay as they are
    // Group sizes (the degenerate triangles in the first), then each group's triangles in file order.
    size_t first[kMaxPieces + 1] = {};
    for (size_t i = 0; i < n; ++i) ++first[group[i] + 1];
    first[1] += (end - begin) - n;
    for (size_t g = 0; g < groups; ++g) first[g + 1] += first[g];
    order->resize(end - begin);
    size_t next[kMaxPieces];
    std::copy(first, first + groups, next);
    for (uint32_t f = begin, i = 0; f < end; ++f) {
        const bool gathered = i < n && t->file_index[i] == f;
        (*order)[next[gathered ? group[i] : 0]++] = f;
        i += gathered;
    }
    std::vector<Piece> grouped(groups);
    for (size_t g = 0; g < groups; ++g) {
        std::copy(p[chosen[g]].origin, p[chosen[g]].origin + 3, grouped[g].origin);
        grouped[g].begin = begin + static_cast<uint32_t>(first[g]);
        grouped[g].end = begin + static_cast<uint32_t>(first[g + 1]);
    }
    p.swap(grouped);
}

}  // namespace

void worstEightOnPath(const double* kappa, size_t count, size_t (&active)[8], bool vector) {
    if (vector)
        worstEightVector(kappa, count, active);
    else
        worstEightScalar(kappa, count, active);
}

double refineOriginOnPath(const double (&corners)[9][8], double step, double* o, bool mask_test) {
    int lane;
    return mask_test ? refineOrigin512(corners, step, o, &lane) : refineOriginPortable(corners, step, o, &lane);
}

void storeLocalPositions(const SourceMesh& mesh, uint32_t c, PreparedMesh* out) {
    ivm_cluster& cl = out->clusters[c];
    const double* T = out->frame.translation;
    float lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
    bool first = true, bad = false;
    for (uint32_t v = cl.first_vertex; v < cl.first_vertex + cl.vertex_count; ++v) {
        const double* p = &mesh.positions[3ull * out->source_vertices[v]];
        float* q = &out->positions[3ull * v];
        bool ok = true;
        for (int j = 0; j < 3; ++j) {
            // One rounding to float32, of the local value computed in double. The store into the
            // float array is the rounding: nothing keeps a wider copy around.
            q[j] = static_cast<float>((p[j] - T[j]) - cl.origin[j]);
            ok = ok && std::isfinite(p[j]) && std::isfinite(q[j]);
        }
        if (!ok) {
            // NaN/inf in the source (the triangles are already flagged) or beyond float32 after
            // re-origin (flagged below): store the origin itself, which the loader accepts.
            q[0] = q[1] = q[2] = 0.f;
            bad = true;
        }
        for (int j = 0; j < 3; ++j) {
            lo[j] = first ? q[j] : std::min(lo[j], q[j]);
            hi[j] = first ? q[j] : std::max(hi[j], q[j]);
        }
        first = false;
    }
    std::copy(lo, lo + 3, cl.bounds_min);
    std::copy(hi, hi + 3, cl.bounds_max);
    if (!bad) return;
    for (uint32_t i = cl.first_triangle; i < cl.first_triangle + cl.triangle_count; ++i) {
        if (out->triangle_flags[i] & IVM_TRI_DEGENERATE) continue;
        for (int k = 0; k < 3; ++k) {
            const uint32_t v = out->indices[3ull * i + k];
            const double* p = &mesh.positions[3ull * out->source_vertices[v]];
            bool ok = true;
            for (int j = 0; j < 3; ++j) ok = ok && std::isfinite(static_cast<float>((p[j] - T[j]) - cl.origin[j]));
            if (!ok) out->triangle_flags[i] |= IVM_TRI_DEGENERATE | IVM_TRI_UNREPRESENTABLE;
        }
    }
}

void storeAllLocalPositions(const SourceMesh& mesh, PreparedMesh* out) {
    assignLarge(&out->positions, 3 * out->source_vertices.size(), 0.f);
    const size_t cluster_count = out->clusters.size();
    tbb::parallel_for(tbb::blocked_range<size_t>(0, cluster_count, 16), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t c = r.begin(); c < r.end(); ++c) storeLocalPositions(mesh, static_cast<uint32_t>(c), out);
    });
}

void chooseOrigins(const SourceMesh& mesh, const ConvertSettings& settings, PreparedMesh* out) {
    double lo[3], hi[3];
    const bool any = finiteBox(mesh, lo, hi);
    double centre[3] = {0, 0, 0};
    if (any)
        for (int j = 0; j < 3; ++j) centre[j] = 0.5 * lo[j] + 0.5 * hi[j];
    out->frame = ivm_frame{};

    if (settings.origin == OriginMode::kGlobal) {
        out->frame.origin_mode = IVM_ORIGIN_GLOBAL;
        // Candidates: the centre, then Halton points over the box (grown by a tenth, so that a flat
        // mesh still gets candidates off its plane).
        double best_T[3] = {centre[0], centre[1], centre[2]};
        double best = globalScore(mesh, *out, best_T);
        double size[3];
        double diag = 0;
        for (int j = 0; j < 3; ++j) {
            size[j] = any ? hi[j] - lo[j] : 0.0;
            diag = std::max(diag, size[j]);
        }
        for (int j = 0; j < 3; ++j) size[j] = 1.1 * size[j] + 0.1 * diag + (diag == 0 ? 1.0 : 0.0);
        for (uint32_t i = 1; i <= 24; ++i) {
            const double T[3] = {centre[0] + (halton(i, 2) - 0.5) * size[0], centre[1] + (halton(i, 3) - 0.5) * size[1],
                                 centre[2] + (halton(i, 5) - 0.5) * size[2]};
            const double q = globalScore(mesh, *out, T);
            if (q > best) {
                best = q;
                std::copy(T, T + 3, best_T);
            }
        }
        std::copy(best_T, best_T + 3, out->frame.translation);
        for (ivm_cluster& cl : out->clusters) cl.origin[0] = cl.origin[1] = cl.origin[2] = 0;
        return;
    }

    out->frame.origin_mode = IVM_ORIGIN_LOCAL;
    // The rounding goes through float storage (a float array, then widened), not straight from one
    // double array into another: GCC 12.2 -O3 was seen dropping the float32 rounding of such a
    // double -> float -> double loop (tests/tracer_test.cpp FarRayOrigins...). The translation must be
    // exactly a float32 (Reorigin.LocalTranslationIsAFloat32 checks it on the finished mesh).
    float centre32[3];
    for (int j = 0; j < 3; ++j) centre32[j] = static_cast<float>(centre[j]);
    for (int j = 0; j < 3; ++j)
        out->frame.translation[j] = std::isfinite(centre32[j]) ? static_cast<double>(centre32[j]) : centre[j];
    // Each cluster becomes one or more pieces; pieces are collected per cluster (disjoint slots) and
    // concatenated in cluster order, so the result does not depend on the thread count.
    const size_t cluster_count = out->clusters.size();
    std::vector<std::vector<Piece>> pieces(cluster_count);
    std::vector<std::vector<uint32_t>> orders(cluster_count);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, cluster_count, 8), [&](const tbb::blocked_range<size_t>& r) {
        ClusterTriangles t;  // scratch per task, reused over its clusters
        for (size_t c = r.begin(); c < r.end(); ++c) {
            const ivm_cluster& cl = out->clusters[c];
            const uint32_t end = cl.first_triangle + cl.triangle_count;
            gatherRange(mesh, *out, cl.first_triangle, end, out->frame.translation, &t.geo, &t.file_index);
            t.lanes.assign(t.geo);
            pieces[c].reserve(kMaxPieces);
            double worst;
            placeRange(mesh, *out, cl.first_triangle, end, 0, HUGE_VAL, &t, &pieces[c], &worst);
            groupPieces(&t, cl.first_triangle, end, &pieces[c], &orders[c]);
        }
    });
    // The regrouped clusters' new triangle order, written after every cluster has been placed (the
    // gathering above reads a little past its own range).
    tbb::parallel_for(tbb::blocked_range<size_t>(0, cluster_count, 64), [&](const tbb::blocked_range<size_t>& r) {
        std::vector<uint32_t> source;
        std::vector<uint8_t> flags;
        for (size_t c = r.begin(); c < r.end(); ++c) {
            const std::vector<uint32_t>& order = orders[c];
            if (order.empty()) continue;
            source.resize(order.size());
            flags.resize(order.size());
            for (size_t q = 0; q < order.size(); ++q) {
                source[q] = out->source_triangles[order[q]];
                flags[q] = out->triangle_flags[order[q]];
            }
            const uint32_t first = out->clusters[c].first_triangle;
            std::copy(source.begin(), source.end(), out->source_triangles.begin() + first);
            std::copy(flags.begin(), flags.end(), out->triangle_flags.begin() + first);
            std::vector<uint32_t>().swap(orders[c]);  // freed here, on all threads, not one by one at the end
        }
    });
    // Where each cluster's pieces land (a prefix sum), then the pieces written there by all threads:
    // pushing them one by one outgrew the reserved size (cut clusters) and copied the array on one
    // thread.
    std::vector<size_t> first_piece(cluster_count + 1, 0);
    for (size_t c = 0; c < cluster_count; ++c) first_piece[c + 1] = first_piece[c] + pieces[c].size();
    std::vector<ivm_cluster> clusters;
    resizeLarge(&clusters, first_piece[cluster_count]);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, cluster_count, 1024), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t c = r.begin(); c < r.end(); ++c)
            for (size_t k = 0; k < pieces[c].size(); ++k) {
                const Piece& p = pieces[c][k];
                ivm_cluster cl{};
                std::copy(p.origin, p.origin + 3, cl.origin);
                cl.first_triangle = p.begin;
                cl.triangle_count = p.end - p.begin;
                clusters[first_piece[c] + k] = cl;
            }
        // Each cluster's pieces freed here, on all threads: 20,000 frees on one thread when `pieces`
        // went out of scope were the stage's second-longest serial step.
        for (size_t c = r.begin(); c < r.end(); ++c) std::vector<Piece>().swap(pieces[c]);
    });
    out->clusters.swap(clusters);
}

void moveClusterOrigin(const SourceMesh& mesh, uint32_t c, uint32_t attempt, PreparedMesh* out) {
    const ivm_cluster& cl = out->clusters[c];
    std::vector<TriangleGeometry> geo;
    gatherRange(mesh, *out, cl.first_triangle, cl.first_triangle + cl.triangle_count, out->frame.translation, &geo);
    double edge = 0;
    for (const TriangleGeometry& g : geo) edge += g.s;
    edge = geo.empty() ? 1.0 : edge / static_cast<double>(geo.size());
    if (!(edge > 0) || !std::isfinite(edge)) edge = 1.0;
    const double step = edge * 0.25 * (1 + attempt);
    const double* m = kMoves[attempt % 8];
    for (int j = 0; j < 3; ++j) out->clusters[c].origin[j] += step * m[j];
    storeLocalPositions(mesh, c, out);
}

void moveGlobalOrigin(const SourceMesh& mesh, uint32_t attempt, PreparedMesh* out) {
    double lo[3], hi[3], diag = 0;
    if (finiteBox(mesh, lo, hi))
        for (int j = 0; j < 3; ++j) diag = std::max(diag, hi[j] - lo[j]);
    const double step = (diag > 0 ? diag : 1.0) * 0.01 * (1 + attempt);
    const double* m = kMoves[attempt % 8];
    for (int j = 0; j < 3; ++j) out->frame.translation[j] += step * m[j];
    storeAllLocalPositions(mesh, out);
}

}  // namespace ivm
