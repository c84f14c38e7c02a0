// Closest-hit and any-hit queries over an .ivm file's IVMR and CLUS sections, as uploaded from the
// mapped file. Each ray visits every cluster whose box (CLUS bounds, in the cluster's frame) it
// enters and tests that cluster's records one by one: no acceleration structure beyond the cluster
// boxes yet (the file's BVHN section replaces this loop once the converter writes it; docs/gpu.md).
//
// Frames as on the CPU (docs/tracer.md): the host gives each ray in the mesh frame in float64; per
// cluster visited the ray moves to its closest approach to the cluster origin (trace_common.glsl
// enterCluster), d unchanged; t_local = t - t0, and each hit's t0 + t_local is checked in float64.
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
layout(push_constant) uniform Push {
    uint base;  // first ray of this dispatch
    uint ray_count;
    uint cluster_count;
    uint record_floats;
    uint any_hit;  // 1: stop at the first hit (occlusion)
} pc;

#include "record_intersect.glsl"
#include "record_access.glsl"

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
        if (!slab(o, inv, ivmClusterBound(c, IVM_CLUS_BOUNDS_MIN_OFFSET), ivmClusterBound(c, IVM_CLUS_BOUNDS_MAX_OFFSET),
                  tnear_l, tfar_l, entry))
            continue;
        const uint first = ivmClusterWord(c, IVM_CLUS_FIRST_TRIANGLE_OFFSET);
        for (uint s = first; s < first + count; ++s) {
            vec3 r0, r1, r2, q;
            ivmLoadRecord(s, pc.record_floats, r0, r1, r2, q);
            float t, b1, b2;
            if (ivmIntersectRecord(r0, r1, r2, q, o, d, tnear_l, tfar_l, t, b1, b2) != IVM_RECORD_HIT) continue;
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
