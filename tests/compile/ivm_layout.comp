// The GPU side shares the layout: this compute shader includes loader/ivm.h with IVM_GLSL defined
// (only the #define block is seen) and intersects rays with IVM12 records using those constants.
#version 450
#extension GL_GOOGLE_include_directive : require
#define IVM_GLSL
#include "ivm.h"

// Compile-time checks: a negative array size is an error in GLSL.
const uint kChecks[(IVM_RECORD_IVM12_STRIDE == 16u * 3u && IVM_RECORD_IVM12_FLOATS == 12u &&
                    IVM_HEADER_SIZE == 64u && IVM_SECTION_ENTRY_SIZE == 48u && IVM_PAYLOAD_ALIGNMENT == 64u &&
                    IVM_TRIS_STRIDE == 12u && IVM_CLUS_STRIDE == 64u && IVM_SECTION_IVMR == 0x524D5649u)
                       ? 1 : -1] = uint[](1u);

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Records { vec4 rows[]; };  // IVMR payload, IVM12
layout(std430, binding = 1) readonly buffer Flags { uint flag_words[]; };  // TFLG payload, 4 per word
layout(std430, binding = 2) buffer Hits { vec4 hits[]; };             // (t, b0, b1, b2) per triangle
layout(push_constant) uniform Ray { vec4 origin; vec4 dir; uint triangle_count; } ray;

void main() {
    const uint i = gl_GlobalInvocationID.x;
    if (i >= ray.triangle_count) return;
    const uint flags = (flag_words[i / 4u] >> (8u * (i % 4u))) & 0xFFu;
    const uint base = i * (IVM_RECORD_IVM12_STRIDE / 16u);
    const vec4 r0 = rows[base], r1 = rows[base + 1u], r2 = rows[base + 2u];
    const vec3 q = vec3(r0.w, r1.w, r2.w);  // q' = r0 + r1 + r2, rounded once
    const float t = (1.0 - dot(q, ray.origin.xyz)) / dot(q, ray.dir.xyz);
    const vec3 p = ray.origin.xyz + t * ray.dir.xyz;
    const vec3 b = vec3(dot(r0.xyz, p), dot(r1.xyz, p), dot(r2.xyz, p));
    const bool hit = (flags & IVM_TRI_DEGENERATE) == 0u && all(greaterThanEqual(b, vec3(0.0))) && kChecks[0] == 1u;
    hits[i] = hit ? vec4(t, b) : vec4(-1.0);
}
