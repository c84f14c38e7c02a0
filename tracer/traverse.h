// The traversal of the 8-wide two-level BVH (format/SPEC.md 6.9), one template over a "kernel" that
// tests the eight boxes of a node and the records of a leaf. Included by tracer_scalar.cpp,
// tracer_avx2.cpp and tracer_avx512.cpp, each compiled for its instruction set; everything here has
// internal linkage so that no copy compiled for one set can be picked up by another path.
//
// Same hits on every path: each kernel evaluates, per lane, exactly the operations of the scalar
// kernel, in the same order, with no FMA (the build uses -ffp-contract=off and intrinsics never
// fuse), and everything that picks among lanes (ordering children, choosing the closest hit among a
// leaf's) is this shared scalar code. So every path visits the same nodes in the same order and
// reports the same bits.
#pragma once

#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "ivm.h"
#include "record_intersect.h"
#include "trace_data.h"

namespace ivm {
namespace {

inline float maxf(float a, float b) { return a > b ? a : b; }  // = maxps(a, b): b when equal
inline float minf(float a, float b) { return a < b ? a : b; }  // = minps(a, b): b when equal

// The reference kernel: the definition of every operation the SIMD kernels perform per lane.
struct ScalarKernel {
    static uint32_t node(const ivm_bvh_node* n, const NodeRay& r, float tnear, float tfar, float* entry) {
        const float* f = reinterpret_cast<const float*>(n);
        uint32_t mask = 0;
        for (uint32_t s = 0; s < IVM_BVH_WIDTH; ++s) {
            if (n->child[s] == IVM_BVH_EMPTY) break;  // used slots come first
            float tn[3], tf[3];
            for (int k = 0; k < 3; ++k) {
                tn[k] = (f[r.near_off[k] + s] - r.on[k]) * r.inv[k];
                tf[k] = (f[r.far_off[k] + s] - r.of[k]) * r.inv[k];
            }
            const float en = maxf(maxf(maxf(tn[0], tn[1]), tn[2]), tnear);
            float ex = minf(minf(tf[0], tf[1]), tf[2]);
            ex = maxf(ex, -FLT_MAX);                  // -inf would make the widening NaN
            ex = ex + std::fabs(ex) * kRobustWidening;  // Ize: outward for either sign
            ex = minf(ex, tfar);
            entry[s] = en;
            if (en <= ex) mask |= 1u << s;
        }
        return mask;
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

// x in float32, rounded towards +inf when dir > 0, towards -inf otherwise.
inline float roundTowards(double x, double dir) {
    const float f = static_cast<float>(x);
    if (dir > 0 && double(f) < x) return std::nextafter(f, INFINITY);
    if (dir <= 0 && double(f) > x) return std::nextafter(f, -INFINITY);
    return f;
}

struct StackItem {
    uint32_t child, meta;
    float entry;
};

// Pushes the hit slots of a node, farthest first, so the nearest is popped first; ties in order of
// slot. The same on every path because entry[] is.
inline void pushHits(const ivm_bvh_node* n, uint32_t mask, const float* entry, StackItem* stack, int* sp) {
    uint32_t order[IVM_BVH_WIDTH];
    int count = 0;
    while (mask) {
        const uint32_t s = static_cast<uint32_t>(__builtin_ctz(mask));
        mask &= mask - 1;
        int i = count++;
        while (i > 0 && entry[order[i - 1]] > entry[s]) {  // insertion sort, stable
            order[i] = order[i - 1];
            --i;
        }
        order[i] = s;
    }
    for (int i = count - 1; i >= 0; --i) stack[(*sp)++] = {n->child[order[i]], n->meta[order[i]], entry[order[i]]};
}

template <class K, bool kAnyHit>
bool traverseBvh(const TraceData& D, const TraceRay& R, RawHit* hit, TraceCounters* counters) {
    // 7 (depth - 1) + 1 entries per level suffice (SPEC.md 6.9); both levels share the array.
    StackItem stack[2 * (7 * IVM_BVH_MAX_DEPTH + 1)];
    int sp = 0;
    float tfar = R.tfar;
    bool found = false;
    float entry[IVM_BVH_WIDTH];
    stack[sp++] = {1, IVM_BVH_META_INNER, R.tnear};
    while (sp > 0) {
        const StackItem top = stack[--sp];
        if (top.entry > tfar) continue;
        if (top.meta == IVM_BVH_META_INNER) {
            const ivm_bvh_node* n = D.nodes + top.child;
            if (counters) ++counters->node_visits;
            const uint32_t mask = K::node(n, R.top, R.tnear, tfar, entry);
            pushHits(n, mask, entry, stack, &sp);
            continue;
        }
        // A cluster reference: into the cluster's frame once, then its bottom tree.
        const uint32_t cluster = top.meta & IVM_BVH_META_INDEX_MASK;
        const double* origin = D.origins + 3ull * cluster;
        NodeRay br = R.top;
        LeafRay lr;
        double o1 = 0;
        for (int k = 0; k < 3; ++k) {
            lr.o[k] = static_cast<float>(R.o_mesh[k] - origin[k]);
            lr.d[k] = R.d[k];
            o1 += std::fabs(double(lr.o[k]));
        }
        // The boxes grown by the record test's error (trace_data.h, TraceData::pads): moving the origin of
        // the near planes by +pad along d and that of the far planes by -pad is the same as moving
        // every plane outward by pad. Rounded outward; the record test keeps the unmoved lr.o.
        const float* cp = D.pads + 2ull * cluster;
        const double pad = double(cp[0]) * (o1 + double(cp[1]));
        for (int k = 0; k < 3; ++k) {
            const double s = R.top.near_off[k] < 24u ? pad : -pad;  // near plane is lo: d >= 0
            br.on[k] = roundTowards(double(lr.o[k]) + s, s);
            br.of[k] = roundTowards(double(lr.o[k]) - s, -s);
        }
        if (counters) ++counters->cluster_visits;
        const int base = sp;
        stack[sp++] = {top.child, IVM_BVH_META_INNER, top.entry};
        while (sp > base) {
            const StackItem b = stack[--sp];
            if (b.entry > tfar) continue;
            if (b.meta == IVM_BVH_META_INNER) {
                const ivm_bvh_node* n = D.nodes + b.child;
                if (counters) ++counters->node_visits;
                const uint32_t mask = K::node(n, br, R.tnear, tfar, entry);
                pushHits(n, mask, entry, stack, &sp);
                continue;
            }
            float t[IVM_BVH_MAX_LEAF_TRIANGLES], u[IVM_BVH_MAX_LEAF_TRIANGLES], v[IVM_BVH_MAX_LEAF_TRIANGLES];
            if (counters) counters->triangle_tests += b.meta;
            const float* recs = D.records + static_cast<uint64_t>(b.child) * D.record_floats;
            uint32_t mask = D.ivm12 ? K::leaf(recs, b.meta, true, lr, R.tnear, tfar, t, u, v)
                                    : ScalarKernel::leaf(recs, b.meta, false, lr, R.tnear, tfar, t, u, v);
            if (!mask) continue;
            if (kAnyHit) return true;
            // The closest lane; the lowest on ties, as a loop over the records in order would pick.
            int best = -1;
            float best_t = tfar;
            while (mask) {
                const int i = __builtin_ctz(mask);
                mask &= mask - 1;
                if (t[i] < best_t) {
                    best_t = t[i];
                    best = i;
                }
            }
            if (best < 0) continue;
            found = true;
            tfar = best_t;
            hit->t = best_t;
            hit->u = u[best];
            hit->v = v[best];
            hit->slot = b.child + static_cast<uint32_t>(best);
            hit->cluster = cluster;
        }
    }
    return found;
}

}  // namespace
}  // namespace ivm
