// Every (ray, record) pair through the GLSL triangle test: the test of record_intersect.glsl against
// its C++ twin (tests/gpu_test.cpp). Rays are already in the records' frame (float32).
#version 450
#extension GL_GOOGLE_include_directive : require
#define IVM_GLSL
#include "ivm.h"

layout(local_size_x = 64) in;
struct PairRay {
    vec4 origin_tnear;  // xyz origin, w tnear
    vec4 dir_tfar;      // xyz direction, w tfar
};
layout(std430, binding = 0) readonly buffer Records { float records[]; };
layout(std430, binding = 1) readonly buffer Clusters { uint clusters[]; };  // unused; keeps record_access.glsl whole
layout(std430, binding = 2) readonly buffer Rays { PairRay rays[]; };
layout(std430, binding = 3) writeonly buffer Results { uvec4 results[]; };  // code, t, b1, b2 (bits)
layout(push_constant) uniform Push {
    uint base;  // first pair of this dispatch
    uint ray_count;
    uint record_count;
    uint record_floats;
} pc;

#include "record_intersect.glsl"
#include "record_access.glsl"

void main() {
    const uint pair = pc.base + gl_GlobalInvocationID.x;
    if (pair >= pc.ray_count * pc.record_count) return;
    const uint ray = pair / pc.record_count, rec = pair % pc.record_count;
    vec3 r0, r1, r2, q;
    ivmLoadRecord(rec, pc.record_floats, r0, r1, r2, q);
    const PairRay r = rays[ray];
    float t, b1, b2;
    const uint code = ivmIntersectRecord(r0, r1, r2, q, r.origin_tnear.xyz, r.dir_tfar.xyz, r.origin_tnear.w,
                                         r.dir_tfar.w, t, b1, b2);
    results[pair] = uvec4(code, floatBitsToUint(t), floatBitsToUint(b1), floatBitsToUint(b2));
}
