// The SIMD kernels of traverse.h (traverse_simd.h): a node's eight slots in the eight lanes of one 256-bit register,
// a leaf's records (IVM12, up to eight) transposed into eight lanes. Per lane they compute exactly
// ScalarKernel's operations in the same order (see traverse.h). Included by tracer_avx2.cpp (AVX2
// compare + movemask) and tracer_avx512.cpp (AVX-512VL compares into mask registers).
#pragma once

#include <immintrin.h>

#include "traverse.h"

namespace ivm {
namespace {

#ifdef IVM_SIMD_AVX512
inline uint32_t lessEqual(__m256 a, __m256 b) { return _mm256_cmp_ps_mask(a, b, _CMP_LE_OQ); }
inline uint32_t greaterEqualZero(__m256 a) { return _mm256_cmp_ps_mask(a, _mm256_setzero_ps(), _CMP_GE_OQ); }
inline uint32_t between(__m256 t, __m256 lo, __m256 hi) {
    return _mm256_mask_cmp_ps_mask(_mm256_cmp_ps_mask(t, lo, _CMP_GT_OQ), t, hi, _CMP_LT_OQ);
}
inline uint32_t usedSlots(const ivm_bvh_node* n) {
    return _mm256_cmpneq_epi32_mask(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(n->child)),
                                    _mm256_set1_epi32(-1));
}
#else
inline uint32_t lessEqual(__m256 a, __m256 b) {
    return static_cast<uint32_t>(_mm256_movemask_ps(_mm256_cmp_ps(a, b, _CMP_LE_OQ)));
}
inline uint32_t greaterEqualZero(__m256 a) {
    return static_cast<uint32_t>(_mm256_movemask_ps(_mm256_cmp_ps(a, _mm256_setzero_ps(), _CMP_GE_OQ)));
}
inline uint32_t between(__m256 t, __m256 lo, __m256 hi) {
    return static_cast<uint32_t>(
        _mm256_movemask_ps(_mm256_and_ps(_mm256_cmp_ps(t, lo, _CMP_GT_OQ), _mm256_cmp_ps(t, hi, _CMP_LT_OQ))));
}
inline uint32_t usedSlots(const ivm_bvh_node* n) {
    const __m256i empty = _mm256_cmpeq_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(n->child)),
                                             _mm256_set1_epi32(-1));
    return ~static_cast<uint32_t>(_mm256_movemask_ps(_mm256_castsi256_ps(empty))) & 0xFFu;
}
#endif

struct SimdKernel {
    static uint32_t node(const ivm_bvh_node* n, const NodeRay& r, float tnear, float tfar, float* entry) {
        const float* f = reinterpret_cast<const float*>(n);
        __m256 tn[3], tf[3];
        for (int k = 0; k < 3; ++k) {
            const __m256 inv = _mm256_set1_ps(r.inv[k]);
            tn[k] = _mm256_mul_ps(_mm256_sub_ps(_mm256_loadu_ps(f + r.near_off[k]), _mm256_set1_ps(r.on[k])), inv);
            tf[k] = _mm256_mul_ps(_mm256_sub_ps(_mm256_loadu_ps(f + r.far_off[k]), _mm256_set1_ps(r.of[k])), inv);
        }
        const __m256 en = _mm256_max_ps(_mm256_max_ps(_mm256_max_ps(tn[0], tn[1]), tn[2]), _mm256_set1_ps(tnear));
        __m256 ex = _mm256_min_ps(_mm256_min_ps(tf[0], tf[1]), tf[2]);
        ex = _mm256_max_ps(ex, _mm256_set1_ps(-FLT_MAX));
        const __m256 magnitude = _mm256_andnot_ps(_mm256_set1_ps(-0.0f), ex);
        ex = _mm256_add_ps(ex, _mm256_mul_ps(magnitude, _mm256_set1_ps(kRobustWidening)));
        ex = _mm256_min_ps(ex, _mm256_set1_ps(tfar));
        _mm256_storeu_ps(entry, en);
        return lessEqual(en, ex) & usedSlots(n);
    }

    // IVM12 records, n <= 8 (the builder's leaves; longer ones go eight at a time).
    static uint32_t leaf(const float* recs, uint32_t n, bool, const LeafRay& r, float tnear, float tfar, float* t_out,
                         float* u_out, float* v_out) {
        uint32_t mask = 0;
        for (uint32_t first = 0; first < n; first += 8) {
            const uint32_t lanes = n - first < 8 ? n - first : 8;
            mask |= leaf8(recs + 12ull * first, lanes, r, tnear, tfar, t_out + first, u_out + first, v_out + first)
                    << first;
        }
        return mask;
    }

    static uint32_t leaf8(const float* recs, uint32_t n, const LeafRay& r, float tnear, float tfar, float* t_out,
                          float* u_out, float* v_out) {
        // Rows of the 8 x 12 matrix of records; lanes past n repeat the last record and are masked off.
        __m256 a[8];
        __m128 b[8];
        for (uint32_t i = 0; i < 8; ++i) {
            const float* rec = recs + 12ull * (i < n ? i : n - 1);
            a[i] = _mm256_loadu_ps(rec);      // r0x r0y r0z q0 r1x r1y r1z q1
            b[i] = _mm_loadu_ps(rec + 8);     // r2x r2y r2z q2
        }
        // 8 x 8 transpose of a: c[j] lane i = a[i][j].
        __m256 t[8], tt[8], c[8];
        for (int i = 0; i < 4; ++i) {
            t[2 * i] = _mm256_unpacklo_ps(a[2 * i], a[2 * i + 1]);
            t[2 * i + 1] = _mm256_unpackhi_ps(a[2 * i], a[2 * i + 1]);
        }
        for (int h = 0; h < 2; ++h) {
            tt[4 * h + 0] = _mm256_shuffle_ps(t[4 * h + 0], t[4 * h + 2], 0x44);
            tt[4 * h + 1] = _mm256_shuffle_ps(t[4 * h + 0], t[4 * h + 2], 0xEE);
            tt[4 * h + 2] = _mm256_shuffle_ps(t[4 * h + 1], t[4 * h + 3], 0x44);
            tt[4 * h + 3] = _mm256_shuffle_ps(t[4 * h + 1], t[4 * h + 3], 0xEE);
        }
        for (int j = 0; j < 4; ++j) {
            c[j] = _mm256_permute2f128_ps(tt[j], tt[4 + j], 0x20);
            c[4 + j] = _mm256_permute2f128_ps(tt[j], tt[4 + j], 0x31);
        }
        // 8 x 4 transpose of b: e[j] lane i = b[i][j].
        __m256 bb[4], u[4], e[4];
        for (int i = 0; i < 4; ++i) bb[i] = _mm256_set_m128(b[i + 4], b[i]);
        u[0] = _mm256_unpacklo_ps(bb[0], bb[1]);
        u[1] = _mm256_unpackhi_ps(bb[0], bb[1]);
        u[2] = _mm256_unpacklo_ps(bb[2], bb[3]);
        u[3] = _mm256_unpackhi_ps(bb[2], bb[3]);
        e[0] = _mm256_shuffle_ps(u[0], u[2], 0x44);
        e[1] = _mm256_shuffle_ps(u[0], u[2], 0xEE);
        e[2] = _mm256_shuffle_ps(u[1], u[3], 0x44);
        e[3] = _mm256_shuffle_ps(u[1], u[3], 0xEE);
        const __m256 r0x = c[0], r0y = c[1], r0z = c[2], q0 = c[3];
        const __m256 r1x = c[4], r1y = c[5], r1z = c[6], q1 = c[7];
        const __m256 r2x = e[0], r2y = e[1], r2z = e[2], q2 = e[3];

        const __m256 ox = _mm256_set1_ps(r.o[0]), oy = _mm256_set1_ps(r.o[1]), oz = _mm256_set1_ps(r.o[2]);
        const __m256 dx = _mm256_set1_ps(r.d[0]), dy = _mm256_set1_ps(r.d[1]), dz = _mm256_set1_ps(r.d[2]);
        const __m256 qd = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(q0, dx), _mm256_mul_ps(q1, dy)), _mm256_mul_ps(q2, dz));
        const __m256 qo = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(q0, ox), _mm256_mul_ps(q1, oy)), _mm256_mul_ps(q2, oz));
        const __m256 t_hit = _mm256_div_ps(_mm256_sub_ps(_mm256_set1_ps(1.0f), qo), qd);
        uint32_t mask = between(t_hit, _mm256_set1_ps(tnear), _mm256_set1_ps(tfar)) & ((1u << n) - 1u);
        if (!mask) return 0;
        const __m256 px = _mm256_add_ps(ox, _mm256_mul_ps(t_hit, dx));
        const __m256 py = _mm256_add_ps(oy, _mm256_mul_ps(t_hit, dy));
        const __m256 pz = _mm256_add_ps(oz, _mm256_mul_ps(t_hit, dz));
        const __m256 b0 = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(r0x, px), _mm256_mul_ps(r0y, py)), _mm256_mul_ps(r0z, pz));
        const __m256 b1 = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(r1x, px), _mm256_mul_ps(r1y, py)), _mm256_mul_ps(r1z, pz));
        const __m256 b2 = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(r2x, px), _mm256_mul_ps(r2y, py)), _mm256_mul_ps(r2z, pz));
        mask &= greaterEqualZero(b0) & greaterEqualZero(b1) & greaterEqualZero(b2);
        if (!mask) return 0;
        _mm256_storeu_ps(t_out, t_hit);
        _mm256_storeu_ps(u_out, b1);
        _mm256_storeu_ps(v_out, b2);
        return mask;
    }
};

}  // namespace
}  // namespace ivm
