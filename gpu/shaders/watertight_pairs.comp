// Every (ray, record) pair through the GLSL watertight test (watertight.glsl) against its C++ twin,
// intersectWatertight (tests/gpu_test.cpp); also the shader the NoContraction check reads for it
// (its only float arithmetic is the plain and the watertight test). Rays are in the records' frame.
#version 450
#extension GL_GOOGLE_include_directive : require
#define IVM_GLSL
#include "ivm.h"

layout(local_size_x = 64) in;
struct WatertightPairRay {
    vec4 origin_tnear;      // xyz origin, w tnear
    vec4 dir_tfar;          // xyz direction (exact: d_err = 0), w tfar
    dvec4 o_err_vertex_err; // xyz the origin's error bounds, w the corners' (WatertightRay)
};
layout(std430, binding = 0) readonly buffer Records { float records[]; };
layout(std430, binding = 1) readonly buffer Clusters { uint clusters[]; };  // unused; keeps record_access.glsl whole
layout(std430, binding = 2) readonly buffer Rays { WatertightPairRay rays[]; };
layout(std430, binding = 3) writeonly buffer Results { uvec4 results[]; };  // hit (1) or not (0), t, b1, b2 (bits)
layout(push_constant) uniform Push {
    uint base;  // first pair of this dispatch
    uint ray_count;
    uint record_count;
    uint record_floats;
} pc;

#include "record_intersect.glsl"
#include "record_access.glsl"
#include "watertight.glsl"

void main() {
    const uint pair = pc.base + gl_GlobalInvocationID.x;
    if (pair >= pc.ray_count * pc.record_count) return;
    const uint ray = pair / pc.record_count, rec = pair % pc.record_count;
    vec3 r0, r1, r2, q;
    ivmLoadRecord(rec, pc.record_floats, r0, r1, r2, q);
    const WatertightPairRay r = rays[ray];
    IvmWtRay wr;
    wr.o = r.origin_tnear.xyz;
    wr.d = r.dir_tfar.xyz;
    wr.o_err = r.o_err_vertex_err.xyz;
    wr.vertex_err = r.o_err_vertex_err.w;
    float t, b1, b2;
    const bool hit = ivmIntersectWatertight(r0, r1, r2, q, pc.record_floats == IVM_RECORD_IVM12_FLOATS, wr,
                                            r.origin_tnear.w, r.dir_tfar.w, t, b1, b2);
    results[pair] = uvec4(hit ? 1u : 0u, floatBitsToUint(t), floatBitsToUint(b1), floatBitsToUint(b2));
}
