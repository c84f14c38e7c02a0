// Closest-hit and any-hit queries through the file's own acceleration structure (BVHN format
// IVM_BVH_FORMAT_WIDE8, format/SPEC.md 6.9), with IVMR, CLUS and BVHN uploaded byte for byte from the
// mapped file.
//
// As the SPEC's "Tracing it": the top level in the mesh frame (here in float64: the ray's mesh-frame
// origin as the host computed it, float32 boxes widened exactly to float64); a cluster reference moves
// the ray into the cluster's frame once, to its closest approach to the cluster origin, as the CPU
// (trace_common.glsl enterCluster: t0 and o_c in float64, o_c rounded once); the bottom tree is
// traversed in float32 in the cluster's parameter t - t0 and its leaves' records tested with the same
// test as the CPU, each hit's t0 + t_local checked against the ray interval in float64. Slots are visited nearest entry first (ties by slot order); an entry beyond the closest
// hit so far is skipped. Both slab tests are the CPU tracer's robust ones, and the bottom-level boxes grow
// by the CPU's pad for the record test's error (tracer/trace_data.h, binding 5).
#version 450
#extension GL_GOOGLE_include_directive : require
#define IVM_GLSL
#include "ivm.h"

layout(local_size_x = 64) in;

#include "trace_common.glsl"

layout(std430, binding = 0) readonly buffer Records { float records[]; };   // IVMR payload
layout(std430, binding = 1) readonly buffer Clusters { uint clusters[]; };  // CLUS payload
layout(std430, binding = 2) readonly buffer Bvh { uint bvh[]; };            // BVHN payload
layout(std430, binding = 3) readonly buffer Rays { GpuRay rays[]; };
layout(std430, binding = 4) writeonly buffer Hits { GpuHit hits[]; };
// Per file cluster: scale, reach (tracer/trace_data.h clusterBoxPad, computed on the host by the CPU
// tracer's code): the bottom-level boxes grow by pad = scale (|o_c|_1 + reach). After the clusters'
// (index 2 * cluster count) the top level's scale and reach (topBoxPad): its boxes grow by
// scale 2 (|o_m|_1 + reach), the CPU's top-level pad.
layout(std430, binding = 5) readonly buffer Pads { float pads[]; };
// Watertight mode: per file cluster the CPU's watertightVertexError (tracer.cpp clusterVertexError),
// then one more entry, the top-level box growth (the CPU's 2 max vertex_err).
layout(std430, binding = 6) readonly buffer VertexErr { double vertex_err[]; };
layout(push_constant) uniform Push {
    uint base;  // first ray of this dispatch
    uint ray_count;
    uint record_floats;
    uint any_hit;         // 1: stop at the first hit (occlusion)
    uint top_node_count;  // 0: nothing can be hit
    uint watertight;      // 1: watertight.glsl on the plain test's rejects, boxes grown (tracer/traverse.h)
    uint cluster_count;   // vertex_err[cluster_count] is the top-level growth
} pc;

#include "record_intersect.glsl"
#include "record_access.glsl"
#include "watertight.glsl"

// Stack entries per level: 7 (depth - 1) + 1 suffice (SPEC 6.9); the host checks the header's depths
// against these and uses trace_clusters.comp for a file whose trees are deeper.
#define TOP_STACK 64
#define BOTTOM_STACK 64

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
    const dvec3 invD = dvec3(safeInverseD(d.x), safeInverseD(d.y), safeInverseD(d.z));
    const vec3 inv = vec3(invD);
    const dvec3 om = ray.origin.xyz;
    // Watertight: the top-level boxes grow by the CPU's top pad (two clusters' copies of a shared
    // vertex round apart), plus a margin for this float64 test's own roundings (it need not match the
    // CPU's float32 top level bit for bit, only cull nothing the CPU's could need).
    const double wt_top_pad = pc.watertight != 0u ? vertex_err[pc.cluster_count] : 0.0lf;
    double tfar = double(ray.tfar);  // the closest hit so far, world ray parameter (float64)
    // The top-level pad (tracer/trace_data.h topBoxPad); the boxes are float64 here, so they grow
    // directly (each sum rounded to nearest in float64, far below the pad's margin).
    const uint top_pad = pads.length() - 2;
    precise const double top_o1 = (abs(om.x) + abs(om.y)) + abs(om.z);
    precise const double pad_top = double(pads[top_pad]) * ((top_o1 + double(pads[top_pad + 1u])) * 2.0lf);

    uint top_link[TOP_STACK], top_meta[TOP_STACK];
    double top_entry[TOP_STACK];
    int tsp = 0;
    top_link[0] = 1u;  // the root, node 1, entered at tnear
    top_meta[0] = IVM_BVH_META_INNER;
    top_entry[0] = double(ray.tnear);
    tsp = 1;
    while (tsp > 0) {
        --tsp;
        if (top_entry[tsp] > tfar) continue;
        const uint link = top_link[tsp], meta = top_meta[tsp];
        if (meta == IVM_BVH_META_INNER) {
            // Test the used slots, then push them farthest first (so the nearest is popped next).
            uint order_slot[8];
            double order_entry[8];
            uint n = 0u;
            for (uint s = 0u; s < IVM_BVH_WIDTH; ++s) {
                if (nodeWord(link, IVM_BVH_NODE_CHILD_OFFSET, s) == IVM_BVH_EMPTY) break;  // used slots come first
                double e;
                dvec3 lo = dvec3(slotLo(link, s)) - pad_top, hi = dvec3(slotHi(link, s)) + pad_top;
                if (pc.watertight != 0u) {
                    const dvec3 g = dvec3(wt_top_pad) + 8.8817841970012523e-16lf * (abs(om) + abs(lo) + abs(hi));
                    lo = lo - g;
                    hi = hi + g;
                }
                if (!slabD(om, invD, lo, hi, double(ray.tnear), tfar, e)) continue;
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
                top_link[tsp] = nodeWord(link, IVM_BVH_NODE_CHILD_OFFSET, s);
                top_meta[tsp] = nodeWord(link, IVM_BVH_NODE_META_OFFSET, s);
                top_entry[tsp] = order_entry[k - 1u];
                ++tsp;
            }
            continue;
        }
        // A cluster reference: into the cluster's frame once, then its bottom tree from `link`.
        const uint c = meta & IVM_BVH_META_INDEX_MASK;
        double t0;
        vec3 o;
        enterCluster(om, d, ivmClusterOrigin(c), t0, o);
        // The ray interval in t_local = t - t0, rounded outward, as the CPU.
        precise const double tnear_d = double(ray.tnear) - t0;
        precise double tfar_d = tfar - t0;
        const float tnear_l = roundTowardsF(tnear_d, false);
        float tfar_l = roundTowardsF(tfar_d, true);
        // The boxes grown by the record test's error, as the CPU (tracer/traverse.h): the same float64
        // operations in the same order, uncontracted, so the padded origins are the CPU's bits. The
        // record test keeps the unmoved o.
        precise double o1 = 0.0lf;
        o1 = o1 + abs(double(o.x));
        o1 = o1 + abs(double(o.y));
        o1 = o1 + abs(double(o.z));
        precise double pad = double(pads[2u * c]) * (o1 + double(pads[2u * c + 1u]));
        IvmWtRay wr;
        if (pc.watertight != 0u) {  // as the CPU: the bottom boxes grow by 2 (max o_err + vertex_err) too
            wr = ivmWtClusterRay(om, d, ivmClusterOrigin(c), t0, o, vertex_err[c]);
            const double oe = max(max(wr.o_err.x, wr.o_err.y), wr.o_err.z);
            precise const double grow = 2.0lf * (oe + wr.vertex_err);
            pad = pad + grow;
        }
        precise const dvec3 up = dvec3(o) + pad, down = dvec3(o) - pad;
        const vec3 o_lo = vec3(roundTowardsF(up.x, true), roundTowardsF(up.y, true), roundTowardsF(up.z, true));
        const vec3 o_hi = vec3(roundTowardsF(down.x, false), roundTowardsF(down.y, false), roundTowardsF(down.z, false));
        uint bot_link[BOTTOM_STACK], bot_meta[BOTTOM_STACK];
        float bot_entry[BOTTOM_STACK];
        int bsp = 1;
        bot_link[0] = link;
        bot_meta[0] = IVM_BVH_META_INNER;
        bot_entry[0] = tnear_l;
        while (bsp > 0) {
            --bsp;
            if (bot_entry[bsp] > tfar_l) continue;
            const uint blink = bot_link[bsp], bmeta = bot_meta[bsp];
            if (bmeta == IVM_BVH_META_INNER) {
                uint order_slot[8];
                float order_entry[8];
                uint n = 0u;
                for (uint s = 0u; s < IVM_BVH_WIDTH; ++s) {
                    if (nodeWord(blink, IVM_BVH_NODE_CHILD_OFFSET, s) == IVM_BVH_EMPTY) break;
                    float e;
                    if (!slabPadded(o_lo, o_hi, inv, slotLo(blink, s), slotHi(blink, s), tnear_l, tfar_l, e)) continue;
                    uint k = n++;
                    for (; k > 0u && order_entry[k - 1u] > e; --k) {
                        order_entry[k] = order_entry[k - 1u];
                        order_slot[k] = order_slot[k - 1u];
                    }
                    order_entry[k] = e;
                    order_slot[k] = s;
                }
                for (uint k = n; k > 0u; --k) {
                    const uint s = order_slot[k - 1u];
                    bot_link[bsp] = nodeWord(blink, IVM_BVH_NODE_CHILD_OFFSET, s);
                    bot_meta[bsp] = nodeWord(blink, IVM_BVH_NODE_META_OFFSET, s);
                    bot_entry[bsp] = order_entry[k - 1u];
                    ++bsp;
                }
                continue;
            }
            // A leaf: bmeta records from slot blink on.
            for (uint slot = blink; slot < blink + bmeta; ++slot) {
                vec3 r0, r1, r2, q;
                ivmLoadRecord(slot, pc.record_floats, r0, r1, r2, q);
                float t, b1, b2;
                if (ivmIntersectRecord(r0, r1, r2, q, o, d, tnear_l, tfar_l, t, b1, b2) != IVM_RECORD_HIT &&
                    (pc.watertight == 0u ||
                     !ivmIntersectWatertight(r0, r1, r2, q, pc.record_floats == IVM_RECORD_IVM12_FLOATS, wr, tnear_l,
                                             tfar_l, t, b1, b2)))
                    continue;
                precise const double tw = t0 + double(t);
                if (!(tw > double(ray.tnear) && tw < tfar)) continue;
                tfar = tw;
                tfar_d = tfar - t0;
                tfar_l = roundTowardsF(tfar_d, true);
                result = GpuHit(tw, b1, b2, slot, 0u);
                if (pc.any_hit != 0u) {
                    hits[i] = result;
                    return;
                }
            }
        }
    }
    hits[i] = result;
}
