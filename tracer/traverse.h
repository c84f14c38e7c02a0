// The traversal of the 8-wide BVH (format/SPEC.md 6.9 two levels, 6.9.1 one level), one template over a "kernel" that
// tests the eight boxes of a node and the records of a leaf. Included by tracer_scalar.cpp,
// tracer_avx2.cpp and tracer_avx512.cpp, each compiled for its instruction set; everything here has
// internal linkage so that no copy compiled for one set can be picked up by another path.
//
// Same hits on every path: each kernel evaluates, per lane, exactly the operations of the scalar
// kernel, in the same order, with no FMA but the ahead node test's explicit one (std::fma in the
// scalar kernel, fmsub in the SIMD ones: one correct rounding either way; the build uses
// -ffp-contract=off, so nothing else fuses), and everything that picks among lanes (ordering
// children, choosing the closest hit among a leaf's) is this shared scalar code. So every path
// visits the same nodes in the same order and reports the same bits.
#pragma once

#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "ivm.h"
#include "record_intersect.h"
#include "trace_data.h"
#include "watertight_ivm.h"

namespace ivm {
namespace {

inline float maxf(float a, float b) { return a > b ? a : b; }  // = maxps(a, b): b when equal
inline float minf(float a, float b) { return a < b ? a : b; }  // = minps(a, b): b when equal

// d . d in float64 of a float32 direction, ((d0 d0 + d1 d1) + d2 d2): enterCluster's divisor.
inline double directionDot(const float d[3]) {
    return (double(d[0]) * double(d[0]) + double(d[1]) * double(d[1])) + double(d[2]) * double(d[2]);
}

// Where a ray enters a cluster's frame (once per cluster reference): its closest approach to the
// cluster origin. With rel = o_mesh - origin (float64) and d the float32 direction taken exactly,
//     t0 = -(rel . d) / (d . d),   o_local = float32(rel + t0 d)   (float64 until the rounding),
// and a hit at t_local in the cluster frame is at t = t0 + t_local (float64) on the world ray. Moving
// the origin along the ray changes nothing exact, but the float32 rounding of o_local is then of a
// point at most as far from the cluster origin as any other on the ray (the ray's distance to it),
// not of a far origin: for a grazing ray that rounding, not the record, dominated the error
// (docs/ACCURACY.md). Each sum is ((a0 + a1) + a2), no FMA; the GPU twin (trace_bvh.comp) does the
// same operations. A zero direction keeps t0 = 0 (it hits nothing).
struct ClusterEntry {
    double t0;
    LeafRay lr;
};

inline ClusterEntry enterCluster(const double o_mesh[3], const float d[3], double dd, const double origin[3]) {
    ClusterEntry e;
    double rel[3], rd = 0;  // dd = d . d, the same for every cluster (TraceRay::dd)
    for (int k = 0; k < 3; ++k) {
        rel[k] = o_mesh[k] - origin[k];
        rd += rel[k] * double(d[k]);
    }
    e.t0 = dd > 0 ? -rd / dd : 0.0;
    if (!std::isfinite(e.t0)) e.t0 = 0.0;  // overflow of rel . d at absurd coordinates: the unmoved origin
    for (int k = 0; k < 3; ++k) {
        e.lr.o[k] = static_cast<float>(rel[k] + e.t0 * double(d[k]));
        e.lr.d[k] = d[k];
    }
    e.lr.o[3] = e.lr.d[3] = 0;
    return e;
}

// The same for a ray whose d . d is not at hand.
inline ClusterEntry enterCluster(const double o_mesh[3], const float d[3], const double origin[3]) {
    return enterCluster(o_mesh, d, directionDot(d), origin);
}

// Inverse of a direction component for slab tests. A zero component would give 0 * inf = NaN at a
// slab plane; a huge finite inverse instead gives the same in/out answer everywhere else.
inline float safeDirection(float d) {
    const float tiny = 1e-30f;
    return std::fabs(d) < tiny ? (std::signbit(d) ? -tiny : tiny) : d;
}
inline float safeInverse(float d) { return 1.0f / safeDirection(d); }

// The ahead node test's factors of one axis (trace_data.h NodeRay, where the rounding directions are
// derived): from the float64 inverse of the direction safeInverse inverts, inv_near rounded towards
// zero and inv_far away from it, each 2^-22 off first.
inline void aheadInverses(float d, float* inv_near, float* inv_far) {
    const double q = 1.0 / double(safeDirection(d));
    const double qn = q * (1 - 0x1p-22), qf = q * (1 + 0x1p-22);
    *inv_near = q > 0 ? roundDown(qn) : roundUp(qn);
    *inv_far = q > 0 ? roundUp(qf) : roundDown(qf);
}

struct StackItem {
    uint32_t child, meta;
    float entry;
};

// Pushes the hit slots of a node, farthest first, so the nearest is popped first; ties in order of
// slot. This is the definition of the order every path's K::push gives (the SIMD one computes each
// slot's place without branches, traverse_simd.h), so every path visits the same nodes in the same
// order. An insertion sort straight into the stack: each slot (in increasing order) goes below every
// pushed item it is not nearer than, so the stack holds the slots by decreasing entry, the later slot
// of a tie deeper (-0 and +0 tie). No hit lane has a NaN entry (en is a maxps chain ending in tnear,
// which returns tnear when a slab distance is NaN).
inline void pushHits(const ivm_bvh_node* n, uint32_t mask, const float* entry, StackItem* stack, int* sp) {
    const int base = *sp;
    int top = base;
    while (mask) {
        const uint32_t s = static_cast<uint32_t>(__builtin_ctz(mask));
        mask &= mask - 1;
        const float e = entry[s];
        int i = top++;
        while (i > base && stack[i - 1].entry <= e) {
            stack[i] = stack[i - 1];
            --i;
        }
        stack[i] = {n->child[s], n->meta[s], e};
    }
    *sp = top;
}

// What K::push may write above the new stack top: the SIMD push stores every missed slot at base + 7,
// and base may be the stack's last entry plus one when no slot is hit.
constexpr int kPushSlack = IVM_BVH_WIDTH;

// The reference kernel: the definition of every operation the SIMD kernels perform per lane.
struct ScalarKernel {
    static void roundLanes(const double* x, size_t n, float* up, float* down) {
        for (size_t i = 0; i < n; ++i) {
            up[i] = roundUp(x[i]);
            down[i] = roundDown(x[i]);
        }
    }

    // roundDown(lo) and roundUp(hi) (trace_data.h): an interval rounded outward to float32.
    static void roundOut(double lo, double hi, float* lo_down, float* hi_up) {
        *lo_down = roundDown(lo);
        *hi_up = roundUp(hi);
    }

    // The float64 move into a cluster's frame (enterCluster below, the definition).
    static void enter(const TraceRay& R, const double* origin, double* t0, LeafRay* lr) {
        const ClusterEntry e = enterCluster(R.o_mesh, R.d, R.dd, origin);
        *t0 = e.t0;
        *lr = e.lr;
    }

    // The bottom level's node ray: the boxes grown by the record test's error (trace_data.h,
    // TraceData::pads), pad = scale (|lr.o|_1 + reach) + extra (watertight's growth, else 0: adding
    // it changes no bit). Moving the origin of the near planes by +pad along d and that of the far
    // planes by -pad is the same as moving every plane outward by pad. Rounded outward; the record
    // test keeps the unmoved lr.o.
    static void boxRay(const NodeRay& top, const LeafRay& lr, const float* cp, double extra, NodeRay* br) {
        *br = top;
        double o1 = 0;
        for (int k = 0; k < 3; ++k) o1 += std::fabs(double(lr.o[k]));
        double pad = double(cp[0]) * (o1 + double(cp[1]));
        pad += extra;
        for (int k = 0; k < 3; ++k) {
            const float up = roundUp(double(lr.o[k]) + pad), down = roundDown(double(lr.o[k]) - pad);
            const bool lo_near = top.inv[k] >= 0;  // near plane is lo: d >= 0 (makeTraceRay)
            br->on[k] = lo_near ? up : down;
            br->of[k] = lo_near ? down : up;
        }
    }

    // A world ray's set-up, once per ray: into the mesh frame (toMeshFrame), then the top-level node
    // ray with its pad. False for a ray that hits nothing by definition.
    static bool makeTraceRay(const TraceData& D, const Ray& ray, TraceRay* r) {
        MeshFrameRay mr;
        if (!toMeshFrame(ray, D.translation, &mr)) return false;
        double o1 = 0;
        for (int k = 0; k < 3; ++k) o1 += std::fabs(mr.origin[k]);
        // The top-level pad (trace_data.h, topBoxPad).
        const double pad = double(D.top_pad[0]) * ((o1 + double(D.top_pad[1])) * kTopPadMargin);
        for (int k = 0; k < 3; ++k) {
            r->o_mesh[k] = mr.origin[k];
            r->d[k] = mr.dir[k];
            const float inv = safeInverse(r->d[k]);
            r->top.inv[k] = inv;
            // Planes by the sign of d: lo is near when d >= 0. The mesh-frame origin moved by the pad
            // (towards +d for the near planes, -d for the far ones: every box grows by pad) in float32,
            // rounded towards the near planes for entries and away from them for exits, so that its
            // rounding can only widen the interval (SPEC.md 6.9, step 4). Watertight: the boxes grow by
            // wt_top_pad too (two clusters' copies of a shared vertex round apart; their boxes could
            // leave a gap between them), plus the float64 rounding of o_mesh.
            const double pk = D.wt_top_pad > 0 ? pad + (D.wt_top_pad + 0x1p-52 * std::fabs(r->o_mesh[k])) : pad;
            const float up = roundUp(r->o_mesh[k] + pk);
            const float down = roundDown(r->o_mesh[k] - pk);
            const uint32_t lo_off = 8u * k, hi_off = 24u + 8u * k;
            if (inv >= 0) {
                r->top.near_off[k] = lo_off;
                r->top.far_off[k] = hi_off;
                r->top.on[k] = up;
                r->top.of[k] = down;
            } else {
                r->top.near_off[k] = hi_off;
                r->top.far_off[k] = lo_off;
                r->top.on[k] = down;
                r->top.of[k] = up;
            }
            // The ahead test's (trace_data.h NodeRay): c_near rounded up, c_far down, of exact products.
            aheadInverses(r->d[k], &r->top.inv_near[k], &r->top.inv_far[k]);
            r->top.c_near[k] = roundUp(double(r->top.on[k]) * double(r->top.inv_near[k]));
            r->top.c_far[k] = roundDown(double(r->top.of[k]) * double(r->top.inv_far[k]));
        }
        r->o_mesh[3] = 0;
        r->d[3] = 0;
        r->dd = directionDot(r->d);
        r->tnear = mr.tnear;
        r->tfar = mr.tfar;
        return true;
    }

    // The same for a ray record of 8 float32 (batch.h RayRecord): the Ray it widens to exactly (toRay).
    static bool makeTraceRay(const TraceData& D, const float* rec, TraceRay* r) {
        Ray ray;
        for (int k = 0; k < 3; ++k) {
            ray.origin[k] = rec[k];
            ray.dir[k] = rec[3 + k];
        }
        ray.tnear = rec[6];
        ray.tfar = rec[7];
        return makeTraceRay(D, ray, r);
    }

    // The slot loop of both node tests: slab(k, s, &tn, &tf) gives slot s's entry and exit distances
    // on axis k, and exitOf(ex) what the test makes of the smallest exit before it is min'd with tfar.
    template <class Slab, class Exit>
    static uint32_t testSlots(const ivm_bvh_node* n, float tnear, float tfar, float* entry, Slab slab, Exit exitOf) {
        uint32_t mask = 0;
        for (uint32_t s = 0; s < IVM_BVH_WIDTH; ++s) {
            if (n->child[s] == IVM_BVH_EMPTY) break;  // used slots come first
            float tn[3], tf[3];
            for (int k = 0; k < 3; ++k) slab(k, s, &tn[k], &tf[k]);
            const float en = maxf(maxf(maxf(tn[0], tn[1]), tn[2]), tnear);
            const float ex = minf(exitOf(minf(minf(tf[0], tf[1]), tf[2])), tfar);
            entry[s] = en;
            if (en <= ex) mask |= 1u << s;
        }
        return mask;
    }

    static uint32_t node(const ivm_bvh_node* n, const NodeRay& r, float tnear, float tfar, float* entry) {
        const float* f = reinterpret_cast<const float*>(n);
        return testSlots(
            n, tnear, tfar, entry,
            [&](int k, uint32_t s, float* tn, float* tf) {
                *tn = (f[r.near_off[k] + s] - r.on[k]) * r.inv[k];
                *tf = (f[r.far_off[k] + s] - r.of[k]) * r.inv[k];
            },
            [](float ex) {
                ex = maxf(ex, -FLT_MAX);                     // -inf would make the widening NaN
                return ex + std::fabs(ex) * kRobustWidening;  // Ize: outward for either sign
            });
    }

    // The ahead test (trace_data.h NodeRay: valid for tnear >= 0): one fma a plane, no widening; the
    // entry as node()'s, the exit min'd with tfar. No distance is NaN (finite planes and factors, c
    // perhaps infinite), so no clamp is needed. std::fma is the correctly rounded operation the SIMD
    // paths' fmsub is (glibc computes it exactly where the CPU has no FMA).
    static uint32_t nodeAhead(const ivm_bvh_node* n, const NodeRay& r, float tnear, float tfar, float* entry) {
        const float* f = reinterpret_cast<const float*>(n);
        return testSlots(
            n, tnear, tfar, entry,
            [&](int k, uint32_t s, float* tn, float* tf) {
                *tn = std::fma(f[r.near_off[k] + s], r.inv_near[k], -r.c_near[k]);
                *tf = std::fma(f[r.far_off[k] + s], r.inv_far[k], -r.c_far[k]);
            },
            [](float ex) { return ex; });
    }

    // The hit slots of a node onto the stack: pushHits, the definition.
    static void push(const ivm_bvh_node* n, uint32_t mask, const float* entry, StackItem* stack, int* sp) {
        pushHits(n, mask, entry, stack, sp);
    }

    // Lanes i < n: records recs + i * floats, each tested by intersectRecord (record_intersect.h, the
    // one definition the GLSL twin follows too). Bit i of the result: a hit with tnear < t < tfar.
    // (The SIMD kernels skip its q'.d == 0 early-out: t is then infinite or NaN and fails tnear < t < tfar.)
    static uint32_t leaf(const float* recs, uint32_t n, bool ivm12, const LeafRay& r, float tnear, float tfar,
                         float* t_out, float* u_out, float* v_out) {
        uint32_t mask = 0;
        for (uint32_t i = 0; i < n; ++i) {
            RecordHit h;
            if (intersectRecord(recs + uint64_t{ivm12 ? 12u : 9u} * i, ivm12, r.o, r.d, tnear, tfar, &h) != kRecordHit)
                continue;
            t_out[i] = h.t;
            u_out[i] = h.b1;
            v_out[i] = h.b2;
            mask |= 1u << i;
        }
        return mask;
    }
};

// A node's hit slots (mask) taken as pushHits would push them and the traversal pop the top: the
// nearest becomes `top`, to be visited next, and the others go onto the stack in pushHits' order.
// The same visits in the same order, without a stack round trip for the nearest. One hit: descend
// into it (the commonest case). Two: the one pushHits puts deeper (the later slot when e0 <= e1) is
// pushed, chosen by a select instead of the insertion sort's compare-and-branch. More: K::push, then
// its top. False when no slot is hit.
//
// An any-hit query (kAnyHit) needs no order: its answer is whether some record is hit, and until the
// first hit ends it the interval never shrinks, so no pushed entry is culled either. It takes the
// first hit slot and pushes the others in slot order (so visits the rest from the last slot down),
// the same on every path, without comparing entries at all.
template <class K, bool kAnyHit>
inline bool takeHits(const ivm_bvh_node* n, uint32_t mask, const float* entry, StackItem* stack, int* sp,
                     StackItem* top) {
    if (!mask) return false;
    const uint32_t s0 = static_cast<uint32_t>(__builtin_ctz(mask));
    uint32_t rest = mask & (mask - 1);
    if (!rest) {
        *top = {n->child[s0], n->meta[s0], entry[s0]};
        return true;
    }
    if (kAnyHit) {
        *top = {n->child[s0], n->meta[s0], entry[s0]};
        do {
            const uint32_t s = static_cast<uint32_t>(__builtin_ctz(rest));
            rest &= rest - 1;
            stack[(*sp)++] = {n->child[s], n->meta[s], entry[s]};
        } while (rest);
        return true;
    }
    if (!(rest & (rest - 1))) {
        const uint32_t s1 = static_cast<uint32_t>(__builtin_ctz(rest));
        const uint32_t deeper = entry[s0] <= entry[s1] ? s1 : s0;
        const uint32_t nearer = s0 ^ s1 ^ deeper;
        stack[(*sp)++] = {n->child[deeper], n->meta[deeper], entry[deeper]};
        *top = {n->child[nearer], n->meta[nearer], entry[nearer]};
        return true;
    }
    K::push(n, mask, entry, stack, sp);
    *top = stack[--*sp];
    return true;
}

// A cluster's entry: into the cluster's frame (K::enter, the closest approach), the interval in
// t_local and, watertight, the error terms of the move (wr); with `box_ray` (format 1, whose bottom
// tree is traversed in the cluster's frame) also the bottom level's node ray (K::boxRay). Format 1
// makes it once per cluster reference, format 2 once per run of leaves of one cluster. kPlain: the
// caller knows D is not watertight (traverseBvh's kPlain).
template <class K, bool kPlain = false>
inline void enterClusterRay(const TraceData& D, const TraceRay& R, uint32_t cluster, double tfar_w, ClusterRay* c,
                            WatertightRay* wr, bool box_ray = true) {
    const double* origin = D.origins + uint64_t{kOriginStride} * cluster;
    K::enter(R, origin, &c->t0, &c->lr);
    // The ray interval in the cluster's parameter t_local = t - t0, rounded outward: the box and
    // record tests filter with these, and a record's hit is then checked exactly in float64.
    K::roundOut(double(R.tnear) - c->t0, tfar_w - c->t0, &c->tnear_l, &c->tfar_l);
    double extra = 0;
    if (!kPlain && D.vertex_err) {
        // Watertight: the exact ray (o_world + t d) meets the exact triangle within o_err + vertex_err
        // of where the rounded ray meets the stored one; the boxes are of the stored corners.
        *wr = watertightClusterRay(R.o_mesh, R.d, origin, c->t0, c->lr.o, D.vertex_err[cluster]);
        const double oe = std::fmax(std::fmax(wr->o_err[0], wr->o_err[1]), wr->o_err[2]);
        extra = 2 * (oe + wr->vertex_err);
    }
    if (box_ray) K::boxRay(R.top, c->lr, D.pads + 2ull * cluster, extra, &c->br);
}

// The closest hit found so far: as a world ray parameter (float64, t0 + t_local), and its float32
// rounding up for the mesh-frame node tests (rounding up culls nothing a hit could need).
struct ClosestSoFar {
    double tfar_w;
    float tfar;
    bool found;
};

// A leaf: records first .. first + n - 1 of the cluster the ray was moved into (c), tested from its
// frame. A closer hit updates `best` (and c's interval end) and is written to `hit`. True when the
// leaf gave the closest hit so far. kPlain: D has IVM12 records and is not watertight (traverseBvh).
template <class K, bool kAnyHit, bool kPlain>
inline bool testLeaf(const TraceData& D, const TraceRay& R, ClusterRay* c, const WatertightRay& wr, uint32_t first,
                     uint32_t n, uint32_t cluster, ClosestSoFar* best, RawHit* hit, TraceCounters* counters) {
    float t[IVM_BVH_MAX_LEAF_TRIANGLES], u[IVM_BVH_MAX_LEAF_TRIANGLES], v[IVM_BVH_MAX_LEAF_TRIANGLES];
    if (counters) counters->triangle_tests += n;
    const float* recs = D.records + static_cast<uint64_t>(first) * (kPlain ? 12u : D.record_floats);
    uint32_t mask = kPlain || D.ivm12 ? K::leaf(recs, n, true, c->lr, c->tnear_l, c->tfar_l, t, u, v)
                                      : ScalarKernel::leaf(recs, n, false, c->lr, c->tnear_l, c->tfar_l, t, u, v);
    if (!kPlain && D.vertex_err) {
        // Watertight: the records the plain test rejected, again with the error bound (its
        // fast path is the plain test, so the plain hits stand as they are). Scalar on every path.
        const uint32_t floats = D.ivm12 ? 12u : 9u;
        for (uint32_t i = 0; i < n; ++i) {
            if (mask >> i & 1u) continue;
            WatertightHit wh;
            if (!intersectWatertight(recs + uint64_t{floats} * i, D.ivm12, wr, c->tnear_l, c->tfar_l, &wh)) continue;
            t[i] = wh.t;
            u[i] = wh.b[1];
            v[i] = wh.b[2];
            mask |= 1u << i;
        }
    }
    // The closest lane with tnear < t0 + t_local < tfar in float64; the lowest on ties, as a
    // loop over the records in order would pick.
    int closest = -1;
    double closest_t = best->tfar_w;
    while (mask) {
        const int i = __builtin_ctz(mask);
        mask &= mask - 1;
        const double tw = c->t0 + double(t[i]);
        if (tw > double(R.tnear) && tw < closest_t) {
            closest_t = tw;
            closest = i;
            if (kAnyHit) break;
        }
    }
    if (closest < 0) return false;
    if (!kAnyHit) __builtin_prefetch(D.hit_lookup + first + static_cast<uint32_t>(closest));  // (TraceData::hit_lookup)
    best->found = true;
    best->tfar_w = closest_t;
    float down_of_minus;  // roundUp(x) = -roundDown(-x), exactly
    K::roundOut(-closest_t, closest_t - c->t0, &down_of_minus, &c->tfar_l);
    best->tfar = -down_of_minus;
    hit->t = closest_t;
    hit->u = u[closest];
    hit->v = v[closest];
    hit->slot = first + static_cast<uint32_t>(closest);
    hit->cluster = cluster;
    return true;
}

// A stack item a node test has just pushed, fetched ahead: an inner node's four lines, or a format 2
// leaf's first two record lines and its cluster's origin. It is popped after the whole subtree of the
// nearer child the traversal goes on with, so the lines have that long to arrive; without this, the
// pop starts the loads and the ray waits for them, a miss per popped node for incoherent rays, whose
// nodes are seldom in cache. Closest-hit queries only: an any-hit query pushes its siblings unsorted
// and ends at its first hit, so most of what it pushes is never popped.
// always_inline: a function of prefetches alone is "looping pure" to GCC 12 (its
// local-pure-const pass), and a call to a pure function whose result is unused is dead code, so
// GCC deleted every call before inlining it: main's binaries at 4ac65a2 and fb2c137 have none of
// its prefetches (objdump: only testLeaf's hit_lookup prefetch is in the traversal), so the tenth
// session's timings of it, any-hit variant included, were most likely of binaries without it
// (docs/BENCHMARKS.md, "The pushed children's prefetch, compiled at last").
template <bool kPlain>
__attribute__((always_inline)) inline void prefetchPushed(const TraceData& D, const StackItem& it) {
    if (it.meta == IVM_BVH_META_INNER) {
        const char* p = reinterpret_cast<const char*>(D.nodes + it.child);
        __builtin_prefetch(p);
        __builtin_prefetch(p + 64);
        __builtin_prefetch(p + 128);
        __builtin_prefetch(p + 192);
    } else if (D.one_level) {
        const char* p = reinterpret_cast<const char*>(D.records + uint64_t{kPlain ? 12u : D.record_floats} * it.child);
        __builtin_prefetch(p);
        __builtin_prefetch(p + 64);
        __builtin_prefetch(D.origins + uint64_t{kOriginStride} * ((it.meta & ~IVM_BVH_META_LEAF) >> IVM_BVH_LEAF_CLUSTER_SHIFT));
    }
}

// One traversal for both BVHN formats (D.one_level says which; the same for every ray of a Tracer,
// so the branch on it predicts). Format 1 (SPEC 6.9): the top level in the mesh frame; a cluster
// reference moves the ray into the cluster's frame and traverses its bottom tree there, with the
// bottom node ray (boxes grown by the cluster's pad), on the same stack above the top level's
// entries. Format 2 (6.9.1): every node in the mesh frame with the top level's node ray (its
// topBoxPad growth covers every cluster's hits); a leaf names its cluster, and the ray is moved
// into that cluster's frame when it is not the one the last leaf was tested in, so once per run of
// leaves of one cluster.
//
// kPlain: D has IVM12 records and is not watertight (what `ivm convert` writes, traced with the
// default settings), so each leaf and cluster entry skips the record format's and watertight mode's
// branches and loads (traceRay and traceRecords choose it once per ray or per run of rays).
//
// kAhead: the mesh-frame nodes take the ahead test (K::nodeAhead: one fma a plane, no widening),
// valid when the ray interval starts at or after 0, as nearly every ray's does (trace_data.h NodeRay
// says why it needs that); else K::node. traverseBvh chooses it once per ray, so that no node
// branches on it and each loop is compiled with one test.
template <class K, bool kAnyHit, bool kPlain, bool kAhead>
bool traverseBvhWith(const TraceData& D, const TraceRay& R, RawHit* hit, TraceCounters* counters) {
    // 7 (depth - 1) + 1 entries per level suffice (SPEC.md 6.9); both levels share the array.
    StackItem stack[2 * (7 * IVM_BVH_MAX_DEPTH + 1) + kPushSlack];
    int sp = 0;
    ClosestSoFar best = {R.tfar, R.tfar, false};
    float entry[IVM_BVH_WIDTH];
    // Format 2: the cluster whose frame the ray is in (c, wr), or none yet.
    uint32_t entered = UINT32_MAX;
    ClusterRay c;
    WatertightRay wr{};
    // After a node with hit slots the traversal goes on with the nearest (takeHits, `descend`)
    // instead of pushing it and popping it again at once.
    StackItem top = {1, IVM_BVH_META_INNER, R.tnear};
    bool descend = true;
    while (descend || sp > 0) {
        if (!descend) top = stack[--sp];
        descend = false;
        if (top.entry > best.tfar) continue;
        if (top.meta == IVM_BVH_META_INNER) {
            const ivm_bvh_node* n = D.nodes + top.child;
            if (counters) ++counters->node_visits;
            const uint32_t mask = kAhead ? K::nodeAhead(n, R.top, R.tnear, best.tfar, entry)
                                         : K::node(n, R.top, R.tnear, best.tfar, entry);
            const int pushed = sp;
            descend = takeHits<K, kAnyHit>(n, mask, entry, stack, &sp, &top);
            if (!kAnyHit)
                for (int i = pushed; i < sp; ++i) prefetchPushed<kPlain>(D, stack[i]);
            continue;
        }
        if (D.one_level) {
            // A format 2 leaf: its cluster, then its records from that cluster's frame.
            const uint32_t cluster = (top.meta & ~IVM_BVH_META_LEAF) >> IVM_BVH_LEAF_CLUSTER_SHIFT;
            if (cluster != entered) {
                enterClusterRay<K, kPlain>(D, R, cluster, best.tfar_w, &c, &wr, false);
                entered = cluster;
                if (counters) ++counters->cluster_visits;
            }
            const uint32_t count = (top.meta & IVM_BVH_LEAF_COUNT_MASK) + 1;
            if (testLeaf<K, kAnyHit, kPlain>(D, R, &c, wr, top.child, count, cluster, &best, hit, counters) && kAnyHit)
                return true;
            continue;
        }
        // A format 1 cluster reference: into the cluster's frame once (enterCluster), then its bottom tree.
        const uint32_t cluster = top.meta & IVM_BVH_META_INDEX_MASK;
        enterClusterRay<K, kPlain>(D, R, cluster, best.tfar_w, &c, &wr);
        if (counters) ++counters->cluster_visits;
        const int base = sp;
        StackItem b = {top.child, IVM_BVH_META_INNER, c.tnear_l};
        bool descend_b = true;
        while (descend_b || sp > base) {
            if (!descend_b) b = stack[--sp];
            descend_b = false;
            if (b.entry > c.tfar_l) continue;
            if (b.meta == IVM_BVH_META_INNER) {
                const ivm_bvh_node* n = D.nodes + b.child;
                if (counters) ++counters->node_visits;
                const uint32_t mask = K::node(n, c.br, c.tnear_l, c.tfar_l, entry);
                descend_b = takeHits<K, kAnyHit>(n, mask, entry, stack, &sp, &b);
                continue;
            }
            if (testLeaf<K, kAnyHit, kPlain>(D, R, &c, wr, b.child, b.meta, cluster, &best, hit, counters) && kAnyHit)
                return true;
        }
    }
    return best.found;
}

template <class K, bool kAnyHit, bool kPlain>
bool traverseBvh(const TraceData& D, const TraceRay& R, RawHit* hit, TraceCounters* counters) {
    return R.tnear >= 0 ? traverseBvhWith<K, kAnyHit, kPlain, true>(D, R, hit, counters)
                        : traverseBvhWith<K, kAnyHit, kPlain, false>(D, R, hit, counters);
}

// traverseBvh's kPlain: IVM12 records, not watertight.
inline bool plainTrace(const TraceData& D) { return D.ivm12 && !D.vertex_err; }

// A query: the ray's set-up and the traversal, both compiled for K's instruction set.
template <class K, bool kAnyHit>
bool traceRay(const TraceData& D, const Ray& ray, RawHit* hit, TraceCounters* counters) {
    TraceRay r;
    if (!K::makeTraceRay(D, ray, &r)) return false;
    return plainTrace(D) ? traverseBvh<K, kAnyHit, true>(D, r, hit, counters)
                         : traverseBvh<K, kAnyHit, false>(D, r, hit, counters);
}

// Closest (or, kAnyHit, any) hits of n ray records (8 float32 each: batch.h RayRecord) into
// hits[0..n): per record what traceRay gives for the Ray it widens to (toRay), a miss with slot
// UINT32_MAX. One call per run of rays (Tracer::intersectRecords, occludedRecords): no call through
// a pointer, no Ray written and read back per ray.
template <class K, bool kAnyHit, bool kPlain>
void traceRecordsOf(const TraceData& D, const float* rays, size_t n, RawHit* hits) {
    for (size_t i = 0; i < n; ++i) {
        TraceRay r;
        if (!K::makeTraceRay(D, rays + 8 * i, &r) || !traverseBvh<K, kAnyHit, kPlain>(D, r, hits + i, nullptr))
            hits[i].slot = UINT32_MAX;
    }
}
template <class K, bool kAnyHit>
void traceRecords(const TraceData& D, const float* rays, size_t n, RawHit* hits) {
    if (plainTrace(D)) traceRecordsOf<K, kAnyHit, true>(D, rays, n, hits);
    else traceRecordsOf<K, kAnyHit, false>(D, rays, n, hits);
}

// The probes' common part (PathProbe::push_order, take_order): `stack_hits` pushes the hit slots of
// a node whose slot s links to s onto a stack above one sentinel item and returns whether it also
// took one as the next node (*top); the slots come out as pushed, the deepest first, then the taken
// one. A write below the stack's base marks slots[0] with UINT32_MAX, never a slot's number.
template <class F>
void probeStackOrder(uint32_t* slots, const F& stack_hits) {
    ivm_bvh_node n{};
    for (uint32_t s = 0; s < IVM_BVH_WIDTH; ++s) n.child[s] = n.meta[s] = s;
    StackItem stack[1 + IVM_BVH_WIDTH + kPushSlack];
    stack[0] = {UINT32_MAX, UINT32_MAX, 0};  // below the pushed items: must stay
    int sp = 1;
    StackItem top;
    const bool took = stack_hits(&n, stack, &sp, &top);
    for (int i = 1; i < sp; ++i) slots[i - 1] = stack[i].child;
    if (took) slots[sp - 1] = top.child;
    if (stack[0].child != UINT32_MAX) slots[0] = UINT32_MAX;
}

// The probe of a path (trace_data.h PathProbe): K's set-up and this copy's directed roundings.
template <class K>
PathProbe pathProbe() {
    PathProbe p;
    p.make_trace_ray = [](const TraceData& D, const Ray& ray, TraceRay* r) { return K::makeTraceRay(D, ray, r); };
    p.round = [](const double* x, size_t n, float* up, float* down) {
        for (size_t i = 0; i < n; ++i) {
            up[i] = roundUp(x[i]);
            down[i] = roundDown(x[i]);
        }
    };
    p.round_lanes = K::roundLanes;
    p.round_out = K::roundOut;
    p.enter_cluster = [](const TraceData& D, const TraceRay& R, uint32_t cluster, double tfar_w, ClusterRay* c) {
        WatertightRay wr;
        enterClusterRay<K>(D, R, cluster, tfar_w, c, &wr);
    };
    p.push_order = [](const float* entry, uint32_t mask, uint32_t* slots) {
        probeStackOrder(slots, [&](const ivm_bvh_node* n, StackItem* stack, int* sp, StackItem*) {
            K::push(n, mask, entry, stack, sp);
            return false;
        });
    };
    p.take_order = [](const float* entry, uint32_t mask, uint32_t* slots) {
        probeStackOrder(slots, [&](const ivm_bvh_node* n, StackItem* stack, int* sp, StackItem* top) {
            return takeHits<K, false>(n, mask, entry, stack, sp, top);
        });
    };
    p.node = [](const ivm_bvh_node* n, const NodeRay& r, float tnear, float tfar, bool ahead, float* entry) {
        return ahead ? K::nodeAhead(n, r, tnear, tfar, entry) : K::node(n, r, tnear, tfar, entry);
    };
    return p;
}

}  // namespace
}  // namespace ivm
