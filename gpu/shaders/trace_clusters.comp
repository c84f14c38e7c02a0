// Closest-hit and any-hit queries over an .ivm file's IVMR and CLUS sections, as uploaded from the
// mapped file. Each ray visits every cluster whose box (CLUS bounds, in the cluster's frame) it
// enters and tests that cluster's records one by one: no acceleration structure beyond the cluster
// boxes yet (the file's BVHN section replaces this loop once the converter writes it; docs/gpu.md).
//
// Frames as on the CPU (docs/tracer.md): the host gives each ray in the mesh frame in float64; per
// cluster visited the ray moves to its closest approach to the cluster origin (trace_common.glsl
// enterCluster), d unchanged; t_local = t - t0, and each hit's t0 + t_local is checked in float64.
//
// Watertight mode (Tracer::Settings::watertight, as trace_bvh.comp): records the plain test rejects are
// tested again with watertight.glsl, and each cluster box grows as the CPU's bottom-level boxes do: by
// the record test's pad (binding 4, tracer/trace_data.h clusterBoxPad) plus 2 (max o_err + vertex_err),
// so no box culls a record the bound could accept. The plain mode keeps the unpadded CLUS box test.
#version 450
#extension GL_GOOGLE_include_directive : require
#define IVM_GLSL
#include "ivm.h"

layout(local_size_x = 64) in;

#include "trace_common.glsl"

layout(std430, binding = 0) readonly buffer Records { float records[]; };   // IVMR payload
layout(std430, binding = 1) readonly buffer Clusters { uint clusters[]; };  // CLUS payload
layout(std430, binding = 2) readonly buffer Rays { GpuRay rays[]; };
layout(std430, binding = 3) writeonly buffer Hits { GpuHit hits[]; };
// Watertight mode only: per file cluster scale, reach (clusterBoxPad) and watertightVertexError
// (tracer.cpp clusterVertexError), the buffers trace_bvh.comp is given.
layout(std430, binding = 4) readonly buffer Pads { float pads[]; };
layout(std430, binding = 5) readonly buffer VertexErr { double vertex_err[]; };
layout(push_constant) uniform Push {
    uint base;  // first ray of this dispatch
    uint ray_count;
    uint cluster_count;
    uint record_floats;
    uint any_hit;     // 1: stop at the first hit (occlusion)
    uint watertight;  // 1: watertight.glsl on the plain test's rejects, boxes grown
} pc;

#include "record_intersect.glsl"
#include "record_access.glsl"
#include "watertight.glsl"

void main() {
    const uint i = pc.base + gl_GlobalInvocationID.x;
    if (i >= pc.ray_count) return;
    const GpuRay ray = rays[i];
    GpuHit result = GpuHit(0.0lf, 0.0, 0.0, kNoHit, 0u);
    if (ray.valid == 0u) {
        hits[i] = result;
        return;
    }
    const vec3 d = ray.dir;
    const vec3 inv = vec3(safeInverse(d.x), safeInverse(d.y), safeInverse(d.z));
    double tfar = double(ray.tfar);  // the closest hit so far, world ray parameter (float64)
    for (uint c = 0u; c < pc.cluster_count; ++c) {
        const uint count = ivmClusterWord(c, IVM_CLUS_TRIANGLE_COUNT_OFFSET);
        if (count == 0u) continue;
        double t0;
        vec3 o;
        enterCluster(ray.origin.xyz, d, ivmClusterOrigin(c), t0, o);
        precise const double tnear_d = double(ray.tnear) - t0;
        precise double tfar_d = tfar - t0;
        const float tnear_l = roundTowardsF(tnear_d, false);
        float tfar_l = roundTowardsF(tfar_d, true);
        float entry;
        const vec3 box_lo = ivmClusterBound(c, IVM_CLUS_BOUNDS_MIN_OFFSET), box_hi = ivmClusterBound(c, IVM_CLUS_BOUNDS_MAX_OFFSET);
        IvmWtRay wr;
        if (pc.watertight != 0u) {
            // trace_bvh.comp's bottom-level growth, the same float64 operations in the same order.
            precise double o1 = 0.0lf;
            o1 = o1 + abs(double(o.x));
            o1 = o1 + abs(double(o.y));
            o1 = o1 + abs(double(o.z));
            precise double pad = double(pads[2u * c]) * (o1 + double(pads[2u * c + 1u]));
            wr = ivmWtClusterRay(ray.origin.xyz, d, ivmClusterOrigin(c), t0, o, vertex_err[c]);
            const double oe = max(max(wr.o_err.x, wr.o_err.y), wr.o_err.z);
            precise const double grow = 2.0lf * (oe + wr.vertex_err);
            pad = pad + grow;
            precise const dvec3 up = dvec3(o) + pad, down = dvec3(o) - pad;
            const vec3 o_lo = vec3(roundTowardsF(up.x, true), roundTowardsF(up.y, true), roundTowardsF(up.z, true));
            const vec3 o_hi = vec3(roundTowardsF(down.x, false), roundTowardsF(down.y, false), roundTowardsF(down.z, false));
            if (!slabPadded(o_lo, o_hi, inv, box_lo, box_hi, tnear_l, tfar_l, entry)) continue;
        } else if (!slab(o, inv, box_lo, box_hi, tnear_l, tfar_l, entry)) {
            continue;
        }
        const uint first = ivmClusterWord(c, IVM_CLUS_FIRST_TRIANGLE_OFFSET);
        for (uint s = first; s < first + count; ++s) {
            vec3 r0, r1, r2, q;
            ivmLoadRecord(s, pc.record_floats, r0, r1, r2, q);
            float t, b1, b2;
            if (ivmIntersectRecord(r0, r1, r2, q, o, d, tnear_l, tfar_l, t, b1, b2) != IVM_RECORD_HIT &&
                (pc.watertight == 0u ||
                 !ivmIntersectWatertight(r0, r1, r2, q, pc.record_floats == IVM_RECORD_IVM12_FLOATS, wr, tnear_l, tfar_l,
                                         t, b1, b2)))
                continue;
            precise const double tw = t0 + double(t);
            if (!(tw > double(ray.tnear) && tw < tfar)) continue;
            tfar = tw;
            tfar_d = tfar - t0;
            tfar_l = roundTowardsF(tfar_d, true);
            result = GpuHit(tw, b1, b2, s, 0u);
            if (pc.any_hit != 0u) {
                hits[i] = result;
                return;
            }
        }
    }
    hits[i] = result;
}
