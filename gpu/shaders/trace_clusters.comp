// Closest-hit and any-hit queries over an .ivm file's IVMR and CLUS sections, as uploaded from the
// mapped file. Each ray visits every cluster whose box (CLUS bounds, in the cluster's frame) it
// enters and tests that cluster's records one by one: no acceleration structure beyond the cluster
// boxes yet (the file's BVHN section replaces this loop once the converter writes it; docs/gpu.md).
//
// Frames as on the CPU (docs/tracer.md): the host gives each ray in the mesh frame in float64; per
// cluster visited, o_local = float32(o_mesh - cluster.origin), subtraction in float64, d unchanged.
#version 450
#extension GL_GOOGLE_include_directive : require
#define IVM_GLSL
#include "ivm.h"

layout(local_size_x = 64) in;

#include "trace_common.glsl"

layout(std430, binding = 0) readonly buffer Records { float records[]; };   // IVMR payload
layout(std430, binding = 1) readonly buffer Clusters { uint clusters[]; };  // CLUS payload
layout(std430, binding = 2) readonly buffer Rays { GpuRay rays[]; };
layout(std430, binding = 3) writeonly buffer Hits { uvec4 hits[]; };  // t, u, v (bits), slot or ~0u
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
    uvec4 result = uvec4(0u, 0u, 0u, kNoHit);
    if (ray.valid == 0u) {
        hits[i] = result;
        return;
    }
    const vec3 d = ray.dir;
    const vec3 inv = vec3(safeInverse(d.x), safeInverse(d.y), safeInverse(d.z));
    float tfar = ray.tfar;
    for (uint c = 0u; c < pc.cluster_count; ++c) {
        const uint count = ivmClusterWord(c, IVM_CLUS_TRIANGLE_COUNT_OFFSET);
        if (count == 0u) continue;
        const vec3 o = vec3(ray.origin.xyz - ivmClusterOrigin(c));
        float entry;
        if (!slab(o, inv, ivmClusterBound(c, IVM_CLUS_BOUNDS_MIN_OFFSET), ivmClusterBound(c, IVM_CLUS_BOUNDS_MAX_OFFSET),
                  ray.tnear, tfar, entry))
            continue;
        const uint first = ivmClusterWord(c, IVM_CLUS_FIRST_TRIANGLE_OFFSET);
        for (uint s = first; s < first + count; ++s) {
            vec3 r0, r1, r2, q;
            ivmLoadRecord(s, pc.record_floats, r0, r1, r2, q);
            float t, b1, b2;
            if (ivmIntersectRecord(r0, r1, r2, q, o, d, ray.tnear, tfar, t, b1, b2) != IVM_RECORD_HIT) continue;
            tfar = t;
            result = uvec4(floatBitsToUint(t), floatBitsToUint(b1), floatBitsToUint(b2), s);
            if (pc.any_hit != 0u) {
                hits[i] = result;
                return;
            }
        }
    }
    hits[i] = result;
}
