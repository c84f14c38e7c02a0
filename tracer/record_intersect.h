// The triangle test of the .ivm format, from a triangle's IVM record alone (see ivm.h):
//     t = (1 - q'.o) / (q'.d),  b_k = r_k . (o + t d),  hit iff tnear < t < tfar and every b_k >= 0.
// One definition for every CPU path; its GLSL twin is gpu/shaders/record_intersect.glsl, written in
// the same operation order and tested to give bit-identical answers (tests/gpu_test.cpp).
//
// Operation order, pinned because two evaluations of "the same" formula must agree bit for bit:
//   dot(a, b) = (a0 b0 + a1 b1) + a2 b2, each product and sum rounded to float32 (no FMA: the
//   project builds with -ffp-contract=off, the GLSL uses `precise`); IVM9's q' = (r0 + r1) + r2;
//   p_k = o_k + t d_k; the b_k are tested in the order b0, b1, b2.
#pragma once

#include <cstdint>

namespace ivm {

// Why a record test failed, or kRecordHit. The GLSL returns the same numbers.
enum RecordTest : uint32_t {
    kRecordHit = 0,
    kRecordParallel = 1,    // q'.d == 0: the ray is parallel to the plane, or the record is all zero
    kRecordOutOfRange = 2,  // t is not in (tnear, tfar), or is NaN
    kRecordOutside0 = 3,    // b0 < 0 (or NaN)
    kRecordOutside1 = 4,
    kRecordOutside2 = 5,
};

struct RecordHit {
    float t = 0, b1 = 0, b2 = 0;  // b1, b2: the weights of vertices 1 and 2 (the Hit's u, v)
};

inline float recordDot(const float* a, const float* b) {
    const float ab0 = a[0] * b[0], ab1 = a[1] * b[1], ab2 = a[2] * b[2];
    return (ab0 + ab1) + ab2;
}

// `rec` is one IVMR element: 12 floats (IVM12, rows (r_k, q'_k)) or 9 (IVM9, rows r_k).
inline RecordTest intersectRecord(const float* rec, bool ivm12, const float o[3], const float d[3], float tnear,
                                  float tfar, RecordHit* hit) {
    const float *r0, *r1, *r2;
    float q[3];
    if (ivm12) {
        r0 = rec;
        r1 = rec + 4;
        r2 = rec + 8;
        q[0] = rec[3];
        q[1] = rec[7];
        q[2] = rec[11];
    } else {
        r0 = rec;
        r1 = rec + 3;
        r2 = rec + 6;
        for (int k = 0; k < 3; ++k) q[k] = (r0[k] + r1[k]) + r2[k];
    }
    const float qd = recordDot(q, d);
    if (qd == 0.0f) return kRecordParallel;
    const float t = (1.0f - recordDot(q, o)) / qd;
    if (!(t > tnear && t < tfar)) return kRecordOutOfRange;
    float p[3];
    for (int k = 0; k < 3; ++k) p[k] = o[k] + t * d[k];
    const float b0 = recordDot(r0, p);
    if (!(b0 >= 0.0f)) return kRecordOutside0;
    const float b1 = recordDot(r1, p);
    if (!(b1 >= 0.0f)) return kRecordOutside1;
    const float b2 = recordDot(r2, p);
    if (!(b2 >= 0.0f)) return kRecordOutside2;
    hit->t = t;
    hit->b1 = b1;
    hit->b2 = b2;
    return kRecordHit;
}

}  // namespace ivm
