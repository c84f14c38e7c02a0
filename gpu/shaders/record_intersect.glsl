// The triangle test of the .ivm format in GLSL: the twin of tracer/record_intersect.h, in the same
// operation order, returning the same RecordTest codes. tests/gpu_test.cpp checks that both give
// bit-identical answers on hard-case rays.
//
// Pinned evaluation:
//  * `precise` on every intermediate: no contraction to FMA and no reassociation, so each product
//    and sum is one correctly rounded float32 operation (Vulkan: add, sub, mul are correctly rounded).
//  * The division t = num / qd is done in float64 and rounded to float32: Vulkan lets a float32
//    division be off by 2.5 ulp, while a float64 quotient rounded to float32 is the correctly
//    rounded float32 quotient (53 >= 2 * 24 + 2, so the double rounding is innocuous) wherever the
//    float64 division is itself correctly rounded (lavapipe, NVIDIA; see docs/gpu.md).
//  * Denormals: Vulkan does not require float32 denormals to be kept (lavapipe flushes them); a
//    b_k that is a nonzero denormal can then compare differently from the CPU. docs/gpu.md.
#ifndef IVM_RECORD_INTERSECT_GLSL
#define IVM_RECORD_INTERSECT_GLSL

#define IVM_RECORD_HIT 0u
#define IVM_RECORD_PARALLEL 1u
#define IVM_RECORD_OUT_OF_RANGE 2u
#define IVM_RECORD_OUTSIDE0 3u
#define IVM_RECORD_OUTSIDE1 4u
#define IVM_RECORD_OUTSIDE2 5u

float ivmDot(vec3 a, vec3 b) {
    precise float ab0 = a.x * b.x;
    precise float ab1 = a.y * b.y;
    precise float ab2 = a.z * b.z;
    precise float s = (ab0 + ab1) + ab2;
    return s;
}

// IVM9 records carry no q': it is (r0 + r1) + r2, componentwise, as on the CPU.
vec3 ivmRecordQ(vec3 r0, vec3 r1, vec3 r2) {
    precise vec3 q = (r0 + r1) + r2;
    return q;
}

// One record against a ray in the triangle's cluster frame. On IVM_RECORD_HIT, t, b1 and b2 are set.
uint ivmIntersectRecord(vec3 r0, vec3 r1, vec3 r2, vec3 q, vec3 o, vec3 d, float tnear, float tfar,
                        out float t, out float b1, out float b2) {
    t = 0.0;
    b1 = 0.0;
    b2 = 0.0;
    precise float qd = ivmDot(q, d);
    if (qd == 0.0) return IVM_RECORD_PARALLEL;
    precise float num = 1.0 - ivmDot(q, o);
    precise float tt = float(double(num) / double(qd));
    if (!(tt > tnear && tt < tfar)) return IVM_RECORD_OUT_OF_RANGE;
    precise vec3 p = o + tt * d;
    precise float c0 = ivmDot(r0, p);
    if (!(c0 >= 0.0)) return IVM_RECORD_OUTSIDE0;
    precise float c1 = ivmDot(r1, p);
    if (!(c1 >= 0.0)) return IVM_RECORD_OUTSIDE1;
    precise float c2 = ivmDot(r2, p);
    if (!(c2 >= 0.0)) return IVM_RECORD_OUTSIDE2;
    t = tt;
    b1 = c1;
    b2 = c2;
    return IVM_RECORD_HIT;
}

#endif
