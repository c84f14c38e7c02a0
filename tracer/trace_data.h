// What a traversal reads (trace_data.h) and the entry points of the per-instruction-set paths. The
// structure is the BVHN of format/SPEC.md 6.9, from the file or built at load; see tracer.h.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstddef>
#include <cstring>

#ifdef __AVX512F__
#include <immintrin.h>
#endif

#include "ivm.h"
#include "tracer.h"

namespace ivm {

// Ize, "Robust BVH Ray Traversal" (2013): each exit distance grows by 2 gamma(3) of its magnitude so
// that rounding in (plane - o) * inv_d can never cull a box the exact ray enters.
inline constexpr float kGammaF3 = 3.0f * 0x1p-24f / (1.0f - 3.0f * 0x1p-24f);
inline constexpr float kRobustWidening = 2.0f * kGammaF3;

// A ray as a node test needs it: per axis the origin used for the near planes (on) and for the far
// planes (of), 1 / d, and where the near and far planes of the axis are in an ivm_bvh_node, in floats
// (the planes are chosen by the sign of d, so entry = (near - on) * inv and exit = (far - of) * inv).
// Lane 3 of each array is padding (the SIMD set-up stores four lanes); nothing reads it.
//
// The ahead test (K::nodeAhead, for a ray interval with tnear >= 0) reads the other four arrays:
// entry = fma(near, inv_near, -c_near), exit = fma(far, inv_far, -c_far), one rounding each and no
// widening, with (D the direction safeInverse inverts, q = 1 / D in float64)
//     inv_near = q (1 - 2^-22) rounded towards zero,  inv_far = q (1 + 2^-22) rounded away from zero,
//     c_near = on * inv_near rounded up,               c_far = of * inv_far rounded down
// (a product of two floats is exact in float64, so each c is the directed rounding of the exact one).
// Why it never culls a box that the interval [tnear, tfar], tnear >= 0, meets in exact arithmetic on
// the same planes, on, of and D (what the Ize widening of K::node guarantees; the pads that make that
// the right question are unchanged): let tn = (near - on) / D, tf = (far - of) / D be the exact slab
// distances, kn = D inv_near and kf = D inv_far. q and the products round by at most 2^-53 each, so
// |inv_near| <= |1/D| (1 + 2^-53)^2 (1 - 2^-22) < |1/D| and |inv_far| >= |1/D| (1 - 2^-53)^2 (1 + 2^-22)
// > |1/D|: 0 <= kn < 1 < kf. c_near >= on inv_near gives near inv_near - c_near <= tn kn, and rounding
// to nearest is monotone, so entry <= fl(tn kn); likewise exit >= fl(tf kf).
//  - tn >= 0: tn kn <= tn, so entry <= fl(tn). tn < 0: entry <= fl(tn kn) <= 0 <= tnear.
//  - If the exact intervals meet, every tf >= the exact entry >= tnear >= 0, so tf kf >= tf and
//    exit >= fl(tf).
// With fl monotone and tnear, tfar floats: every entry <= fl(tf) of every axis and <= tfar, tnear <=
// every exit, so max(entries, tnear) <= min(exits, tfar) and the slot is kept; no margin on
// magnitudes is needed, so this holds for subnormal distances too (the Ize form's relative widening
// does not). An entry pushed is <= fl(exact entry), so culling a popped item by `entry > best.tfar`
// (a float) culls only boxes the exact ray enters after it. Overflow keeps the sides (a directed
// rounding past FLT_MAX gives the infinity on its side; the fma of finite planes with an infinite c
// gives that infinity), and no distance is NaN. For tnear < 0 a negative distance may be moved
// towards zero (kn < 1 < kf), so those rays, and format 1's bottom trees (whose t_local starts below
// 0), take K::node. TracerPaths.TheAheadNodeTestKeepsBoxesTheRayTouches checks boxes touched exactly
// at an edge, which the same test with either rounding to nearest culls.
struct NodeRay {
    float on[4], of[4], inv[4];
    uint32_t near_off[4], far_off[4];
    float inv_near[4], inv_far[4], c_near[4], c_far[4];
};

struct LeafRay {
    float o[4], d[4];  // cluster frame ([3] padding)
};

// A world ray as the traversal needs it (built once per ray by the path's makeTraceRay, traverse.h).
struct TraceRay {
    double o_mesh[4];  // world origin minus the frame translation, float64 ([3] padding)
    float d[4];        // float32 direction ([3] = 0)
    double dd;         // d . d in float64, ((d0 d0 + d1 d1) + d2 d2): enterCluster's, per ray not per cluster
    float tnear, tfar;  // tnear rounded to nearest, tfar down (MeshFrameRay's)
    NodeRay top;  // mesh frame; on/of rounded so that rounding o_mesh to float32 culls nothing
};

// A ray entering one cluster (traverse.h enterClusterRay, once per cluster reference).
struct ClusterRay {
    double t0;              // where the ray was moved to (its closest approach): world t = t0 + t_local
    LeafRay lr;             // the ray in the cluster's frame, as the record test takes it
    NodeRay br;             // the bottom level's node ray: lr.o moved by the cluster's pad, rounded outward
    float tnear_l, tfar_l;  // the ray interval in t_local, rounded outward
};

// How far the record test's hit point can lie outside the triangle's exact box, in a cluster's frame
// (so how much a bottom-level box must grow for the box test never to cull a record that would hit):
//     pad = scale * (|o|_1 + reach),  o the ray origin in the cluster frame.
// o is whatever origin the record test is given: since the tracer moves the ray to its closest
// approach to the cluster origin (traverse.h enterCluster), |o|_1 is at most sqrt(3) times the ray's
// distance from that origin, and t (the local parameter) may be negative; neither changes the
// derivation, which bounds |t d| by |p - o| <= |p| + |o|.
// The record test rounds t = (1 - q'.o) / (q'.d), p = o + t d and b_k = r_k . p; each rounding moves
// the point it decides on by a few units of roundoff u of |o| + |p| (|p| <= reach, the largest
// |vertex|_1 of the cluster), and an IVM9 q' summed from rows of norm up to kappa |q'| (kappa =
// (|r0|_1 + |r1|_1 + |r2|_1) / |q'|_1, the cluster's largest) moves the plane by kappa times that
// (IVM12 stores q' rounded once: kappa = 0). Without the pad, a grazing ray turns that plane shift
// into a shift along the ray of shift / |cos|, out of the exact box of a flat (axis-aligned) leaf.
// The cube of tests/tracer_test.cpp Tracer.GrazingRayIsNotCulledNextToAnEdge is where a flat box
// (an axis-aligned face) and a grazing ray made this matter. scale = kPadRoundings u (1 + kappa),
// both rounded up to float32.
// The rounding steps of the record test summed, each bounded by gamma(3) <= 3.0000003 u: t's dot,
// subtraction and division, p, b's dot (5 x 3 u = 15), rounded up to 16.
inline constexpr double kPadRoundings = 16.0;

// The two numbers above (scale, reach) of one file cluster, as float32 rounded up: what the CPU
// tracer keeps per cluster (TraceData::pads) and the GPU kernel trace_bvh.comp is given.
void clusterBoxPad(const ivm_file& file, uint32_t cluster, float pad[2]);

// The top-level boxes grow too (a hit may lie outside a cluster's top-level box as much as outside
// its bottom boxes), by one pad per ray that covers every cluster's:
//     pad_top = scale * ((|o_m|_1 + reach) * 2),  o_m the ray origin in the mesh frame,
// with scale the largest clusterBoxPad scale and reach the largest |origin_c|_1 + reach_c: the
// cluster-frame origin (the closest approach, traverse.h enterCluster, rounded to float32) has
// |o_c|_1 <= sqrt(3) |o_c|_2 <= sqrt(3) |o_m - origin_c|_2 (1 + 2^-24) <= sqrt(3)(1 + 2^-24)(|o_m|_1 +
// |origin_c|_1), and 2 covers sqrt(3) with the float64 roundings of the sums. Both float32, rounded
// up; the GPU kernel gets them after the clusters' pads.
void topBoxPad(const ivm_file& file, const float* cluster_pads, float pad[2]);
inline constexpr double kTopPadMargin = 2.0;

namespace {  // internal linkage: each instruction-set path compiles its own copy
// std::nextafter(f, +inf) without the library call (it ran once per plane per ray and cluster and
// was a tenth of a primary ray's time): the same result for every float, -0 and infinities included.
inline float nextUp(float f) {
    if (!(f < INFINITY)) return f;       // +inf, NaN
    if (f == 0.0f) return 0x1p-149f;     // from either zero: the smallest subnormal
    uint32_t bits;
    std::memcpy(&bits, &f, 4);
    bits += f > 0.0f ? 1u : 0xFFFFFFFFu;  // away from zero when positive, towards it when negative
    std::memcpy(&f, &bits, 4);
    return f;
}
inline float nextDown(float f) { return -nextUp(-f); }

// x in float32 rounded towards +inf (roundUp) or -inf (roundDown). Compiled for AVX-512 (the
// avx512 path's copy), one conversion with the rounding mode in the instruction (vcvtsd2ss {ru-sae} /
// {rd-sae}). Elsewhere: the nearest float f, stepped one ulp when it lies on the wrong side of x,
// without branches: whether f steps is as good as random (half the pads and interval ends per ray and
// cluster entry), and a mispredicted branch costs more than the arithmetic (the step is a mask, not a
// conditional: GCC 12 turned `cond ? away : 0` into a branch). The step is nextUp / nextDown of f
// for every f it is taken from: in bits, +1 moves away from zero and -1 towards it, so up is +1 for
// f >= +0 and -1 for f <= -0 (a sign bit), down the opposite. The zero with the wrong sign never
// steps (f = -0 only when x <= 0, never below f for up; +0 only when x >= 0, never above f for
// down), +-inf step to +-FLT_MAX only from the far side, and NaN never steps (both compares are
// false). Both are the IEEE directed roundings, so every path gets the same bits
// (Tracer.RoundUpAndDownAreDirectedRoundings checks each compiled copy).
#ifdef __AVX512F__
inline float roundUp(double x) {
    return _mm_cvtss_f32(_mm_cvt_roundsd_ss(_mm_setzero_ps(), _mm_set_sd(x), _MM_FROUND_TO_POS_INF | _MM_FROUND_NO_EXC));
}
inline float roundDown(double x) {
    return _mm_cvtss_f32(_mm_cvt_roundsd_ss(_mm_setzero_ps(), _mm_set_sd(x), _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC));
}
#else
inline float roundUp(double x) {
    const float f = static_cast<float>(x);
    uint32_t bits;
    std::memcpy(&bits, &f, 4);
    const uint32_t away = 1u | static_cast<uint32_t>(static_cast<int32_t>(bits) >> 31);  // +1 or -1
    const uint32_t step = 0u - static_cast<uint32_t>(double(f) < x);                    // all ones or 0
    bits += away & step;
    float r;
    std::memcpy(&r, &bits, 4);
    return r;
}
inline float roundDown(double x) {
    const float f = static_cast<float>(x);
    uint32_t bits;
    std::memcpy(&bits, &f, 4);
    const uint32_t away = 1u | static_cast<uint32_t>(static_cast<int32_t>(bits) >> 31);
    const uint32_t step = 0u - static_cast<uint32_t>(double(f) > x);
    bits -= away & step;
    float r;
    std::memcpy(&r, &bits, 4);
    return r;
}
#endif
}  // namespace

// Watertight mode: watertightVertexError of one file cluster (from its CLUS box's largest |local
// coordinate|), what the CPU tracer keeps per cluster (TraceData::vertex_err) and trace_bvh.comp is given.
double clusterVertexError(const ivm_file& file, uint32_t cluster);

// Doubles per cluster in TraceData::origins: x, y, z and the refine threshold (32 bytes, aligned).
inline constexpr uint32_t kOriginStride = 4;

struct TraceData {
    const ivm_bvh_node* nodes = nullptr;  // element index = node index (element 0, the header, unused)
    uint32_t top_node_count = 0;
    bool one_level = false;               // BVHN format 2 (SPEC 6.9.1), else format 1
    const float* records = nullptr;       // in leaf order (slot numbering of the BVH)
    uint32_t record_floats = 12;
    bool ivm12 = true;
    // kOriginStride per cluster, in the BVH's cluster numbering: the origin (mesh frame), then the
    // world t below which a closest hit on the cluster gets its t refined (Tracer::Settings::refine_t,
    // refine_t.h; 0 when off): beside the origin, which the cluster entry loads, so that the test
    // after the traversal reads a line already fetched, not a per-cluster array of its own.
    const double* origins = nullptr;
    const float* pads = nullptr;          // 2 per cluster (scale, reach; see above), BVH numbering
    // Watertight mode (watertight_ivm.h) when set: per cluster (BVH numbering) the bound on how far its
    // stored corners are from the exact ones (watertightVertexError). Records whose plain weights are
    // not all >= 0 are tested again with intersectWatertight, and the bottom boxes grow by
    // 2 (max o_err + vertex_err) on top of the record pad (the top level's growth is in TraceRay::top).
    const double* vertex_err = nullptr;
    // What the per-ray set-up (makeTraceRay) needs: the frame's translation (3 doubles), the top-level
    // pad (scale, reach; topBoxPad) and, watertight, the top-level box growth (2 max vertex_err; else 0).
    const double* translation = nullptr;
    float top_pad[2] = {0, 0};
    double wt_top_pad = 0;
    // The table a hit's slot is looked up in after the traversal (the file's TSRC, or slot_of for a
    // BVH built at load), prefetched at each closer hit (testLeaf) so that the lookup does not wait
    // for memory after the last node: for incoherent rays that one load was 4 % of the samples.
    const uint32_t* hit_lookup = nullptr;
};

struct RawHit {
    double t;  // world ray parameter: t0 + t_local (traverse.h enterCluster)
    float u, v;
    uint32_t slot, cluster;  // in the BVH's numbering
};

// The query entry points, one pair per path (tracer_scalar.cpp, tracer_avx2.cpp, tracer_avx512.cpp):
// the ray's set-up (makeTraceRay) and the traversal, compiled for the path's instruction set. False
// for no hit (and for a ray that hits nothing by definition, as toMeshFrame).
using TraceFn = bool (*)(const TraceData&, const Ray&, RawHit*, TraceCounters*);
bool traceClosestScalar(const TraceData&, const Ray&, RawHit*, TraceCounters*);
bool traceAnyScalar(const TraceData&, const Ray&, RawHit*, TraceCounters*);
bool traceClosestAvx2(const TraceData&, const Ray&, RawHit*, TraceCounters*);
bool traceAnyAvx2(const TraceData&, const Ray&, RawHit*, TraceCounters*);
bool traceClosestAvx512(const TraceData&, const Ray&, RawHit*, TraceCounters*);
bool traceAnyAvx512(const TraceData&, const Ray&, RawHit*, TraceCounters*);
// traverse.h traceRecords, per path: n ray records of 8 float32, a miss with slot UINT32_MAX.
using TraceRecordsFn = void (*)(const TraceData&, const float* rays, size_t n, RawHit* hits);
void traceClosestRecordsScalar(const TraceData&, const float* rays, size_t n, RawHit* hits);
void traceAnyRecordsScalar(const TraceData&, const float* rays, size_t n, RawHit* hits);
void traceClosestRecordsAvx2(const TraceData&, const float* rays, size_t n, RawHit* hits);
void traceAnyRecordsAvx2(const TraceData&, const float* rays, size_t n, RawHit* hits);
void traceClosestRecordsAvx512(const TraceData&, const float* rays, size_t n, RawHit* hits);
void traceAnyRecordsAvx512(const TraceData&, const float* rays, size_t n, RawHit* hits);

// Each path's own copy of what must agree bit for bit between the paths, for the tests
// (TracerPaths.*): the per-ray set-up (false: a ray that hits nothing by definition) and the
// directed roundings (n values).
struct PathProbe {
    bool (*make_trace_ray)(const TraceData&, const Ray&, TraceRay*);
    void (*round)(const double* x, size_t n, float* up, float* down);        // roundUp / roundDown
    void (*round_lanes)(const double* x, size_t n, float* up, float* down);  // the kernel's (SIMD: 4 lanes)
    void (*round_out)(double lo, double hi, float* lo_down, float* hi_up);   // the kernel's roundOut
    // The entry into `cluster` of a ray set up by make_trace_ray, with tfar_w the closest hit so far.
    void (*enter_cluster)(const TraceData&, const TraceRay&, uint32_t cluster, double tfar_w, ClusterRay*);
    // The order in which the path's K::push stacks the hit slots (bits of mask) of a node whose slots
    // have these entries: slots[0 .. popcount(mask) - 1], the deepest first.
    void (*push_order)(const float* entry, uint32_t mask, uint32_t* slots);
    // The same for the path's takeHits<closest> (traverse.h): the slots it pushes, the deepest first,
    // then the one it takes as the next node (so the order pushHits and a pop would give).
    void (*take_order)(const float* entry, uint32_t mask, uint32_t* slots);
    // The path's node test of a ray set up by make_trace_ray: K::nodeAhead when `ahead` (the ray's
    // tnear >= 0), else K::node. The hit slots, with each slot's entry in entry[0 .. 7].
    uint32_t (*node)(const ivm_bvh_node* n, const NodeRay& r, float tnear, float tfar, bool ahead, float* entry);
};
PathProbe pathProbeScalar();
PathProbe pathProbeAvx2();
PathProbe pathProbeAvx512();

}  // namespace ivm
