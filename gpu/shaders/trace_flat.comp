// Closest-hit and any-hit queries through a BVHN of format 2 (IVM_BVH_FORMAT_WIDE8_FLAT, format/SPEC.md
// 6.9.1): one 8-wide tree in the mesh frame whose leaves name their cluster. IVMR, CLUS and BVHN are
// uploaded byte for byte from the mapped file; the bindings and push constants are trace_bvh.comp's.
//
// As the CPU tracer (tracer/traverse.h):
// - every node is tested with the mesh-frame node ray of makeTraceRay: float32 planes, the ray's
//   float64 mesh-frame origin moved by the top-level pad (topBoxPad; watertight: the top growth too)
//   and rounded up for the lo planes, down for the hi planes, so that neither the pad nor the
//   rounding of the origin to float32 can cull a box a hit needs; with the ahead test (one fma a
//   plane, directed factors, no widening) where tnear >= 0, else the Ize form, as the CPU;
// - slots are visited nearest entry first (ties by slot order) and an entry beyond the closest hit
//   so far (rounded up to float32) is skipped;
// - a leaf of cluster c moves the ray into c's frame (trace_common.glsl enterCluster: t0 and o_c in
//   float64, o_c rounded once), unless the previous leaf tested was of c as well: the move is made
//   once per run of leaves of one cluster, and it is a function of (ray, c) only, so keeping it gives
//   the bits a fresh move would;
// - the leaf's records are tested in the cluster's parameter t - t0 on the interval rounded outward
//   (tnear - t0 down, tfar - t0 up), each hit's t0 + t_local checked against the ray interval in
//   float64, exactly as trace_bvh.comp's bottom leaves.
#version 450
#extension GL_GOOGLE_include_directive : require
#define IVM_GLSL
#include "ivm.h"

layout(local_size_x = 64) in;

#include "trace_common.glsl"

layout(std430, binding = 0) readonly buffer Records { float records[]; };   // IVMR payload
layout(std430, binding = 1) readonly buffer Clusters { uint clusters[]; };  // CLUS payload
layout(std430, binding = 2) readonly buffer Bvh { uint bvh[]; };            // BVHN payload (format 2)
layout(std430, binding = 3) readonly buffer Rays { GpuRay rays[]; };
layout(std430, binding = 4) writeonly buffer Hits { GpuHit hits[]; };
// trace_bvh.comp's pads: per file cluster (scale, reach), unused here, then at index 2 * cluster count
// the top level's scale and reach (tracer/trace_data.h topBoxPad), which every node box grows by.
layout(std430, binding = 5) readonly buffer Pads { float pads[]; };
// Watertight mode: per file cluster the CPU's clusterVertexError, then the top-level growth (the
// CPU's wt_top_pad, 2 max vertex_err).
layout(std430, binding = 6) readonly buffer VertexErr { double vertex_err[]; };
layout(push_constant) uniform Push {
    uint base;  // first ray of this dispatch
    uint ray_count;
    uint record_floats;
    uint any_hit;         // 1: stop at the first hit (occlusion)
    uint top_node_count;  // 0: nothing can be hit
    uint watertight;      // 1: watertight.glsl on the plain test's rejects, boxes grown
    uint cluster_count;   // vertex_err[cluster_count] is the top-level growth
} pc;

#include "record_intersect.glsl"
#include "record_access.glsl"
#include "watertight.glsl"

// Inner and leaf slots are both pushed, so a tree of depth D needs 7 D + 1 entries (each level on the
// path leaves at most 7 siblings, the last node pushes 8); gpu/vulkan_tracer.cpp (kFlatStack) sends a
// deeper tree to trace_clusters.comp instead.
#define FLAT_STACK 128

const uint kNodeWords = IVM_BVH_STRIDE / 4u;

float nodeFloat(uint node, uint byte_offset, uint slot) { return uintBitsToFloat(bvh[node * kNodeWords + byte_offset / 4u + slot]); }
uint nodeWord(uint node, uint byte_offset, uint slot) { return bvh[node * kNodeWords + byte_offset / 4u + slot]; }
vec3 slotLo(uint node, uint s) {
    return vec3(nodeFloat(node, IVM_BVH_NODE_LO_X_OFFSET, s), nodeFloat(node, IVM_BVH_NODE_LO_Y_OFFSET, s),
                nodeFloat(node, IVM_BVH_NODE_LO_Z_OFFSET, s));
}
vec3 slotHi(uint node, uint s) {
    return vec3(nodeFloat(node, IVM_BVH_NODE_HI_X_OFFSET, s), nodeFloat(node, IVM_BVH_NODE_HI_Y_OFFSET, s),
                nodeFloat(node, IVM_BVH_NODE_HI_Z_OFFSET, s));
}

// The CPU's ahead node test (tracer/traverse.h nodeAhead, derived at trace_data.h NodeRay), for a ray
// with tnear >= 0: per axis fma(near, inv_near, -c_near) and fma(far, inv_far, -c_far), each rounded
// once (fmaExact), no widening; near is the lo plane where lo_near.
bool slabAhead(bvec3 lo_near, vec3 inv_near, vec3 inv_far, vec3 c_near, vec3 c_far, vec3 lo, vec3 hi, float tnear,
               float tfar, out float entry) {
    float en = tnear, ex = tfar;
    for (int k = 0; k < 3; ++k) {
        en = max(en, fmaExact(lo_near[k] ? lo[k] : hi[k], inv_near[k], -c_near[k]));
        ex = min(ex, fmaExact(lo_near[k] ? hi[k] : lo[k], inv_far[k], -c_far[k]));
    }
    entry = en;
    return en <= ex;
}

void main() {
    const uint i = pc.base + gl_GlobalInvocationID.x;
    if (i >= pc.ray_count) return;
    const GpuRay ray = rays[i];
    GpuHit result = GpuHit(0.0lf, 0.0, 0.0, kNoHit, 0u);
    if (ray.valid == 0u || pc.top_node_count == 0u) {
        hits[i] = result;
        return;
    }
    const vec3 d = ray.dir;
    const vec3 inv = vec3(safeInverse(d.x), safeInverse(d.y), safeInverse(d.z));
    const dvec3 om = ray.origin.xyz;

    // The node ray (traverse.h makeTraceRay): pad = scale ((|o_m|_1 + reach) 2), each sum in float64
    // in the CPU's order; per axis the origin moved by +pk rounded up serves the lo planes and the
    // one moved by -pk rounded down the hi planes, whatever the sign of d (the CPU's near/far choice
    // picks the same pairs).
    const uint top_pad = 2u * pc.cluster_count;
    precise const double o1 = (abs(om.x) + abs(om.y)) + abs(om.z);
    precise const double pad = double(pads[top_pad]) * ((o1 + double(pads[top_pad + 1u])) * 2.0lf);
    const double wt_top = pc.watertight != 0u ? vertex_err[pc.cluster_count] : 0.0lf;
    vec3 o_lo, o_hi;
    for (int k = 0; k < 3; ++k) {
        precise double pk = pad;
        if (wt_top > 0.0lf) pk = pad + (wt_top + 2.220446049250313e-16lf * abs(om[k]));
        precise const double up = om[k] + pk, down = om[k] - pk;
        o_lo[k] = roundTowardsF(up, true);
        o_hi[k] = roundTowardsF(down, false);
    }

    // The ahead test's factors (makeTraceRay; trace_data.h NodeRay): from 1/d in float64, inv_near
    // rounded towards zero and inv_far away from it (2^-22 off first), c_near = on inv_near rounded
    // up and c_far = of inv_far down (on: the near planes' origin, o_lo where d >= 0).
    const bool ahead = ray.tnear >= 0.0;
    bvec3 lo_near;
    vec3 inv_near, inv_far, c_near, c_far;
    for (int k = 0; k < 3; ++k) {
        lo_near[k] = inv[k] >= 0.0;
        const double q = safeInverseD(d[k]);
        precise const double qn = q * (1.0lf - 2.384185791015625e-7lf), qf = q * (1.0lf + 2.384185791015625e-7lf);
        inv_near[k] = roundTowardsF(qn, q < 0.0lf);
        inv_far[k] = roundTowardsF(qf, q > 0.0lf);
        const float on = lo_near[k] ? o_lo[k] : o_hi[k], of = lo_near[k] ? o_hi[k] : o_lo[k];
        precise const double cn = double(on) * double(inv_near[k]), cf = double(of) * double(inv_far[k]);
        c_near[k] = roundTowardsF(cn, true);
        c_far[k] = roundTowardsF(cf, false);
    }

    double tfar = double(ray.tfar);  // the closest hit so far, world ray parameter (float64)
    float tfar_f = ray.tfar;         // and rounded up to float32, for the node tests
    const float tnear = ray.tnear;

    // The cluster move of the last leaf tested (kNoHit: none yet).
    uint current = kNoHit;
    double t0 = 0.0lf;
    vec3 o = vec3(0.0);
    float tnear_l = 0.0;
    IvmWtRay wr;

    uint st_child[FLAT_STACK], st_meta[FLAT_STACK];
    float st_entry[FLAT_STACK];
    st_child[0] = 1u;  // the root, node 1, entered at tnear
    st_meta[0] = IVM_BVH_META_INNER;
    st_entry[0] = tnear;
    int sp = 1;
    while (sp > 0) {
        --sp;
        if (st_entry[sp] > tfar_f) continue;
        const uint child = st_child[sp], meta = st_meta[sp];
        if (meta == IVM_BVH_META_INNER) {
            // Test the used slots, then push them farthest first (so the nearest is popped next).
            uint order_slot[8];
            float order_entry[8];
            uint n = 0u;
            for (uint s = 0u; s < IVM_BVH_WIDTH; ++s) {
                if (nodeWord(child, IVM_BVH_NODE_CHILD_OFFSET, s) == IVM_BVH_EMPTY) break;  // used slots come first
                float e;
                const bool enters = ahead ? slabAhead(lo_near, inv_near, inv_far, c_near, c_far, slotLo(child, s), slotHi(child, s),
                                                      tnear, tfar_f, e)
                                          : slabPadded(o_lo, o_hi, inv, slotLo(child, s), slotHi(child, s), tnear, tfar_f, e);
                if (!enters) continue;
                uint k = n++;
                for (; k > 0u && order_entry[k - 1u] > e; --k) {  // insertion: ties keep slot order
                    order_entry[k] = order_entry[k - 1u];
                    order_slot[k] = order_slot[k - 1u];
                }
                order_entry[k] = e;
                order_slot[k] = s;
            }
            for (uint k = n; k > 0u; --k) {
                const uint s = order_slot[k - 1u];
                st_child[sp] = nodeWord(child, IVM_BVH_NODE_CHILD_OFFSET, s);
                st_meta[sp] = nodeWord(child, IVM_BVH_NODE_META_OFFSET, s);
                st_entry[sp] = order_entry[k - 1u];
                ++sp;
            }
            continue;
        }
        // A leaf: `count` records from file slot `child` on, all of cluster c.
        const uint c = (meta & ~IVM_BVH_META_LEAF) >> IVM_BVH_LEAF_CLUSTER_SHIFT;
        const uint count = (meta & IVM_BVH_LEAF_COUNT_MASK) + 1u;
        if (c != current) {
            current = c;
            enterCluster(om, d, ivmClusterOrigin(c), t0, o);
            precise const double tnear_d = double(tnear) - t0;
            tnear_l = roundTowardsF(tnear_d, false);
            if (pc.watertight != 0u) wr = ivmWtClusterRay(om, d, ivmClusterOrigin(c), t0, o, vertex_err[c]);
        }
        precise double tfar_d = tfar - t0;
        float tfar_l = roundTowardsF(tfar_d, true);
        for (uint slot = child; slot < child + count; ++slot) {
            vec3 r0, r1, r2, q;
            ivmLoadRecord(slot, pc.record_floats, r0, r1, r2, q);
            float t, b1, b2;
            if (ivmIntersectRecord(r0, r1, r2, q, o, d, tnear_l, tfar_l, t, b1, b2) != IVM_RECORD_HIT &&
                (pc.watertight == 0u ||
                 !ivmIntersectWatertight(r0, r1, r2, q, pc.record_floats == IVM_RECORD_IVM12_FLOATS, wr, tnear_l, tfar_l, t,
                                         b1, b2)))
                continue;
            precise const double tw = t0 + double(t);
            if (!(tw > double(tnear) && tw < tfar)) continue;
            tfar = tw;
            tfar_f = roundTowardsF(tfar, true);
            tfar_d = tfar - t0;
            tfar_l = roundTowardsF(tfar_d, true);
            result = GpuHit(tw, b1, b2, slot, 0u);
            if (pc.any_hit != 0u) {
                hits[i] = result;
                return;
            }
        }
    }
    hits[i] = result;
}
