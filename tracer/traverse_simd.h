// The SIMD kernels of traverse.h (traverse_simd.h): a node's eight slots in the eight lanes of one 256-bit register,
// a leaf's records (IVM12, up to eight) transposed into eight lanes. Per lane they compute exactly
// ScalarKernel's operations in the same order (see traverse.h). Included by tracer_avx2.cpp (AVX2
// compare + movemask) and tracer_avx512.cpp (AVX-512VL compares into mask registers).
#pragma once

#include <immintrin.h>

#include <cstddef>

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

// Four float64 lanes rounded to float32 towards +inf (roundUp4) and -inf (roundDown4): per lane
// trace_data.h's roundUp / roundDown (the IEEE directed roundings, so the same bits). AVX-512: the
// rounding mode in the conversion ({ru-sae} / {rd-sae}, on a 512-bit register, the only width that
// takes one). AVX2: the nearest float, stepped one ulp in its bits where it lies on the wrong side.
#ifdef IVM_SIMD_AVX512
// (Lanes 4..7 of the cast are undefined: the mask leaves them out. The unmasked conversion reads an
// undefined register in GCC 12 and warns.)
inline __m128 roundUp4(__m256d x) {
    return _mm256_castps256_ps128(
        _mm512_maskz_cvt_roundpd_ps(0x0F, _mm512_castpd256_pd512(x), _MM_FROUND_TO_POS_INF | _MM_FROUND_NO_EXC));
}
inline __m128 roundDown4(__m256d x) {
    return _mm256_castps256_ps128(
        _mm512_maskz_cvt_roundpd_ps(0x0F, _mm512_castpd256_pd512(x), _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC));
}
#else
inline __m128i wrongSide(__m256d wrong) {  // the four 64-bit compare masks as four 32-bit ones
    return _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(wrong), _mm256_setr_epi32(0, 2, 4, 6, 0, 0, 0, 0)));
}
inline __m128 roundUp4(__m256d x) {
    const __m128 f = _mm256_cvtpd_ps(x);
    const __m128i bits = _mm_castps_si128(f);
    const __m128i away = _mm_or_si128(_mm_set1_epi32(1), _mm_srai_epi32(bits, 31));  // +1 or -1
    const __m128i step = wrongSide(_mm256_cmp_pd(_mm256_cvtps_pd(f), x, _CMP_LT_OQ));
    return _mm_castsi128_ps(_mm_add_epi32(bits, _mm_and_si128(away, step)));
}
inline __m128 roundDown4(__m256d x) {
    const __m128 f = _mm256_cvtpd_ps(x);
    const __m128i bits = _mm_castps_si128(f);
    const __m128i away = _mm_or_si128(_mm_set1_epi32(1), _mm_srai_epi32(bits, 31));
    const __m128i step = wrongSide(_mm256_cmp_pd(_mm256_cvtps_pd(f), x, _CMP_GT_OQ));
    return _mm_castsi128_ps(_mm_sub_epi32(bits, _mm_and_si128(away, step)));
}
#endif

// kLeafRows.at[n][i]: where lane i of an n-record leaf (1 <= n <= 8) reads its record, in units of
// 8 bytes from the first (48 bytes a record: one scaled index): record i, or the last, n - 1, for the
// lanes past n.
struct LeafRows {
    uint8_t at[9][8];
};
constexpr LeafRows makeLeafRows() {
    LeafRows r{};
    for (uint32_t n = 1; n <= 8; ++n)
        for (uint32_t i = 0; i < 8; ++i) r.at[n][i] = static_cast<uint8_t>(6 * (i < n ? i : n - 1));
    return r;
}
constexpr LeafRows kLeafRows = makeLeafRows();

struct SimdKernel {
    static void roundLanes(const double* x, size_t n, float* up, float* down) {
        for (size_t i = 0; i < n; i += 4) {
            double in[4] = {0, 0, 0, 0};
            float u[4], d[4];
            std::memcpy(in, x + i, (n - i < 4 ? n - i : 4) * sizeof(double));
            _mm_storeu_ps(u, roundUp4(_mm256_loadu_pd(in)));
            _mm_storeu_ps(d, roundDown4(_mm256_loadu_pd(in)));
            std::memcpy(up + i, u, (n - i < 4 ? n - i : 4) * sizeof(float));
            std::memcpy(down + i, d, (n - i < 4 ? n - i : 4) * sizeof(float));
        }
    }

    // ScalarKernel::roundOut: roundDown(lo), roundUp(hi). AVX-512: one instruction each (trace_data.h).
    // AVX2: both in one two-lane roundUp4 step, roundDown(lo) as -roundUp(-lo) (the directed roundings
    // are symmetric, and negation is exact: the same bits), about 20 instructions instead of 36. (A NaN
    // lo gives a NaN, its sign perhaps flipped; no caller has one: t0 is finite.)
    static void roundOut(double lo, double hi, float* lo_down, float* hi_up) {
#ifdef IVM_SIMD_AVX512
        *lo_down = roundDown(lo);
        *hi_up = roundUp(hi);
#else
        const __m128d x = _mm_set_pd(hi, -lo);
        const __m128 f = _mm_cvtpd_ps(x);  // lanes 0, 1 to nearest (2, 3: zero)
        const __m128i bits = _mm_castps_si128(f);
        const __m128i away = _mm_or_si128(_mm_set1_epi32(1), _mm_srai_epi32(bits, 31));  // +1 or -1
        const __m128i below = _mm_castpd_si128(_mm_cmplt_pd(_mm_cvtps_pd(f), x));     // 64-bit masks
        const __m128i step = _mm_shuffle_epi32(below, _MM_SHUFFLE(3, 3, 2, 0));       // as 32-bit lanes 0, 1
        const __m128 up = _mm_castsi128_ps(_mm_add_epi32(bits, _mm_and_si128(away, step)));
        *lo_down = -_mm_cvtss_f32(up);
        *hi_up = _mm_cvtss_f32(_mm_shuffle_ps(up, up, _MM_SHUFFLE(1, 1, 1, 1)));
#endif
    }

    // ScalarKernel::enter's operations (enterCluster), the axes in the lanes of one register (lane 3:
    // 0). rd keeps the scalar loop's sum from 0 ((0 + p0) + p1) + p2 (0 + -0 is +0).
    static void enter(const TraceRay& R, const double* origin, double* t0, LeafRay* lr) {
        const __m256d rel = _mm256_sub_pd(_mm256_loadu_pd(R.o_mesh), _mm256_maskload_pd(origin, _mm256_setr_epi64x(-1, -1, -1, 0)));
        const __m128 d = _mm_loadu_ps(R.d);
        const __m256d d64 = _mm256_cvtps_pd(d);
        const __m256d p = _mm256_mul_pd(rel, d64);
        const __m128d p01 = _mm256_castpd256_pd128(p);
        const double rd = ((0.0 + _mm_cvtsd_f64(p01)) + _mm_cvtsd_f64(_mm_unpackhi_pd(p01, p01))) +
                          _mm_cvtsd_f64(_mm256_extractf128_pd(p, 1));
        double t = R.dd > 0 ? -rd / R.dd : 0.0;
        if (!std::isfinite(t)) t = 0.0;
        *t0 = t;
        _mm_storeu_ps(lr->o, _mm256_cvtpd_ps(_mm256_add_pd(rel, _mm256_mul_pd(_mm256_set1_pd(t), d64))));
        _mm_storeu_ps(lr->d, d);
    }

    // ScalarKernel::boxRay's operations, the six roundings in two four-lane ones.
    static void boxRay(const NodeRay& top, const LeafRay& lr, const float* cp, double extra, NodeRay* br) {
        const __m256d o = _mm256_cvtps_pd(_mm_loadu_ps(lr.o));
        const __m256d a = _mm256_and_pd(o, _mm256_castsi256_pd(_mm256_set1_epi64x(0x7FFFFFFFFFFFFFFF)));
        const __m128d a01 = _mm256_castpd256_pd128(a);
        const double o1 = (_mm_cvtsd_f64(a01) + _mm_cvtsd_f64(_mm_unpackhi_pd(a01, a01))) +
                          _mm_cvtsd_f64(_mm256_extractf128_pd(a, 1));
        double pad = double(cp[0]) * (o1 + double(cp[1]));
        pad += extra;
        const __m256d pv = _mm256_set1_pd(pad);
        const __m128 up = roundUp4(_mm256_add_pd(o, pv)), down = roundDown4(_mm256_sub_pd(o, pv));
        const __m128 inv = _mm_loadu_ps(top.inv);
        const __m128 near_lo = _mm_cmpge_ps(inv, _mm_setzero_ps());
        _mm_storeu_ps(br->on, _mm_blendv_ps(down, up, near_lo));
        _mm_storeu_ps(br->of, _mm_blendv_ps(up, down, near_lo));
        _mm_storeu_ps(br->inv, inv);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(br->near_off), _mm_loadu_si128(reinterpret_cast<const __m128i*>(top.near_off)));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(br->far_off), _mm_loadu_si128(reinterpret_cast<const __m128i*>(top.far_off)));
    }

    // ScalarKernel::makeTraceRay's operations, the three axes in the lanes of one register (lane 3
    // padding): the same bits (TracerPaths.TheRaySetUpIsTheSameOnEveryPath).
    static bool makeTraceRay(const TraceData& D, const Ray& ray, TraceRay* r) {
        static_assert(sizeof(Ray) == 8 * sizeof(double) && offsetof(Ray, dir) == 3 * sizeof(double) &&
                          offsetof(Ray, tnear) == 6 * sizeof(double), "Ray is 8 doubles: o, d, tnear, tfar");
        // The eight doubles in two registers from eight 8-byte loads, not two 32-byte ones: the caller
        // has typically just stored the Ray (intersectBatch: in four 16-byte stores), and a load
        // spanning several fresh stores cannot take its data from them; it waits until they reach
        // the cache (a third of this function's samples on bunny primary rays, perf record -F 10000).
        // An 8-byte load inside one store can. (volatile: else the compiler merges them again.)
        const volatile double* rd = reinterpret_cast<const volatile double*>(&ray);
        const __m256d lo = _mm256_setr_pd(rd[0], rd[1], rd[2], rd[3]);  // o0 o1 o2 d0
        const __m256d hi = _mm256_setr_pd(rd[4], rd[5], rd[6], rd[7]);  // d1 d2 tnear tfar
        return setUpRay(D, lo, hi, r);
    }

    // The same for a ray record of 8 float32 (batch.h RayRecord), widened exactly to float64 as toRay
    // does, straight from the record (a 32-byte load of memory that was not just written).
    static bool makeTraceRay(const TraceData& D, const float* rec, TraceRay* r) {
        const __m256 f = _mm256_loadu_ps(rec);
        return setUpRay(D, _mm256_cvtps_pd(_mm256_castps256_ps128(f)), _mm256_cvtps_pd(_mm256_extractf128_ps(f, 1)), r);
    }

    // makeTraceRay from the ray's doubles: lo = (o0 o1 o2 d0), hi = (d1 d2 tnear tfar).
    static bool setUpRay(const TraceData& D, __m256d lo, __m256d hi, TraceRay* r) {
        const __m128d bounds = _mm256_extractf128_pd(hi, 1);
        const double tnear = _mm_cvtsd_f64(bounds), tfar = _mm_cvtsd_f64(_mm_unpackhi_pd(bounds, bounds));
        const __m256d abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7FFFFFFFFFFFFFFF));
        const __m256d inf = _mm256_set1_pd(INFINITY);
        // toMeshFrame's checks: every o and d component finite (|x| < inf fails for inf and NaN), and
        // tnear < tfar (false for a NaN bound).
        const int finite_lo = _mm256_movemask_pd(_mm256_cmp_pd(_mm256_and_pd(lo, abs_mask), inf, _CMP_LT_OQ));
        const int finite_hi = _mm256_movemask_pd(_mm256_cmp_pd(_mm256_and_pd(hi, abs_mask), inf, _CMP_LT_OQ));
        if (((finite_lo | finite_hi << 4) & 0x3F) != 0x3F) return false;  // lanes o0 o1 o2 d0 d1 d2
        if (!(tnear < tfar)) return false;
        const __m256d t = _mm256_maskload_pd(D.translation, _mm256_setr_epi64x(-1, -1, -1, 0));
        const __m256d om = _mm256_blend_pd(_mm256_sub_pd(lo, t), _mm256_setzero_pd(), 0x8);  // lane 3: 0
        // d = (d0 d1 d2 tnear) from (d1 d2 tnear d0), rounded to float32, lane 3 zeroed.
        const __m256d d64 = _mm256_permute4x64_pd(_mm256_blend_pd(lo, hi, 0x7), 0x93);
        const __m128 d = _mm_blend_ps(_mm256_cvtpd_ps(d64), _mm_setzero_ps(), 0x8);
        _mm256_storeu_pd(r->o_mesh, om);
        _mm_storeu_ps(r->d, d);
        // |o_mesh|_1 as ((0 + |o0|) + |o1|) + |o2| (0 + x = x for x >= 0).
        const __m256d a = _mm256_and_pd(om, abs_mask);
        const __m128d a01 = _mm256_castpd256_pd128(a);
        const double o1 = (_mm_cvtsd_f64(a01) + _mm_cvtsd_f64(_mm_unpackhi_pd(a01, a01))) +
                          _mm_cvtsd_f64(_mm256_extractf128_pd(a, 1));
        const double pad = double(D.top_pad[0]) * ((o1 + double(D.top_pad[1])) * kTopPadMargin);
        __m256d pk = _mm256_set1_pd(pad);
        if (D.wt_top_pad > 0)
            pk = _mm256_add_pd(pk, _mm256_add_pd(_mm256_set1_pd(D.wt_top_pad), _mm256_mul_pd(_mm256_set1_pd(0x1p-52), a)));
        const __m128 up = roundUp4(_mm256_add_pd(om, pk)), down = roundDown4(_mm256_sub_pd(om, pk));
        // safeInverse: |d| < tiny becomes +-tiny (the sign of d), then 1 / d.
        const __m128 sign = _mm_set1_ps(-0.0f), tiny = _mm_set1_ps(1e-30f);
        const __m128 small = _mm_cmplt_ps(_mm_andnot_ps(sign, d), tiny);
        const __m128 d_safe = _mm_blendv_ps(d, _mm_or_ps(_mm_and_ps(d, sign), tiny), small);
        const __m128 inv = _mm_div_ps(_mm_set1_ps(1.0f), d_safe);
        const __m128 near_lo = _mm_cmpge_ps(inv, _mm_setzero_ps());  // lo planes are near: d >= 0
        const __m128 lo_off = _mm_castsi128_ps(_mm_setr_epi32(0, 8, 16, 0)), hi_off = _mm_castsi128_ps(_mm_setr_epi32(24, 32, 40, 0));
        const __m128 on = _mm_blendv_ps(down, up, near_lo), of = _mm_blendv_ps(up, down, near_lo);
        _mm_storeu_ps(r->top.inv, inv);
        _mm_storeu_ps(r->top.on, on);
        _mm_storeu_ps(r->top.of, of);
        // The ahead test's factors (traverse.h aheadInverses: towards zero for near, away for far,
        // so down / up where d > 0) and c_near up, c_far down, of the exact float64 products.
        const __m256d q = _mm256_div_pd(_mm256_set1_pd(1.0), _mm256_cvtps_pd(d_safe));
        const __m256d qn = _mm256_mul_pd(q, _mm256_set1_pd(1 - 0x1p-22)), qf = _mm256_mul_pd(q, _mm256_set1_pd(1 + 0x1p-22));
        const __m128 inv_near = _mm_blendv_ps(roundUp4(qn), roundDown4(qn), near_lo);
        const __m128 inv_far = _mm_blendv_ps(roundDown4(qf), roundUp4(qf), near_lo);
        _mm_storeu_ps(r->top.inv_near, inv_near);
        _mm_storeu_ps(r->top.inv_far, inv_far);
        _mm_storeu_ps(r->top.c_near, roundUp4(_mm256_mul_pd(_mm256_cvtps_pd(on), _mm256_cvtps_pd(inv_near))));
        _mm_storeu_ps(r->top.c_far, roundDown4(_mm256_mul_pd(_mm256_cvtps_pd(of), _mm256_cvtps_pd(inv_far))));
        _mm_storeu_ps(reinterpret_cast<float*>(r->top.near_off), _mm_blendv_ps(hi_off, lo_off, near_lo));
        _mm_storeu_ps(reinterpret_cast<float*>(r->top.far_off), _mm_blendv_ps(lo_off, hi_off, near_lo));
        r->dd = directionDot(r->d);
        r->tnear = static_cast<float>(tnear);
        r->tfar = roundDown(tfar);
        return true;
    }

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

    // ScalarKernel::nodeAhead's operations (trace_data.h NodeRay): one fmsub a plane, so the entry and
    // exit of a slot are two operations after the plane's load instead of five (sub, mul; the exit's
    // clamp, |x| and widening).
    static uint32_t nodeAhead(const ivm_bvh_node* n, const NodeRay& r, float tnear, float tfar, float* entry) {
        const float* f = reinterpret_cast<const float*>(n);
        __m256 tn[3], tf[3];
        for (int k = 0; k < 3; ++k) {
            tn[k] = _mm256_fmsub_ps(_mm256_loadu_ps(f + r.near_off[k]), _mm256_set1_ps(r.inv_near[k]), _mm256_set1_ps(r.c_near[k]));
            tf[k] = _mm256_fmsub_ps(_mm256_loadu_ps(f + r.far_off[k]), _mm256_set1_ps(r.inv_far[k]), _mm256_set1_ps(r.c_far[k]));
        }
        const __m256 en = _mm256_max_ps(_mm256_max_ps(_mm256_max_ps(tn[0], tn[1]), tn[2]), _mm256_set1_ps(tnear));
        const __m256 ex = _mm256_min_ps(_mm256_min_ps(_mm256_min_ps(tf[0], tf[1]), tf[2]), _mm256_set1_ps(tfar));
        _mm256_storeu_ps(entry, en);
        return lessEqual(en, ex) & usedSlots(n);
    }

    // pushHits' order without its data-dependent branches. A hit slot s goes to base + rank[s], where
    // rank[s] counts the hit slots pushHits puts deeper: those with a greater entry, and those with an
    // equal one and a later slot. Lane s meets slot j = (s + r) mod 8 in the rotation by r; j > s is
    // s < 8 - r, a constant lane set per r, where j counts when e_j >= e_s, elsewhere when e_j > e_s
    // (ordered compares: -0 and +0 equal; missed lanes set to NaN never count). Distinct (entry, slot)
    // keys give the hit slots distinct ranks 0 .. n - 1, so the eight stores, one per slot in a fixed
    // order, fill base .. base + n - 1 exactly; a missed slot stores to base + 7, above the new top
    // (kPushSlack): base + 7 is a hit slot's place only when all eight are hit.
    static void push(const ivm_bvh_node* n, uint32_t mask, const float* entry, StackItem* stack, int* sp) {
        const __m256i bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
        const __m256i hit = _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(static_cast<int>(mask)), bit), bit);
        const __m256 e = _mm256_blendv_ps(_mm256_set1_ps(NAN), _mm256_loadu_ps(entry), _mm256_castsi256_ps(hit));
        const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        __m256i rank = _mm256_setzero_si256();
#define IVM_PUSH_ROTATION(r)                                                                                   \
        {                                                                                                      \
            const __m256 ej = _mm256_permutevar8x32_ps(e, _mm256_and_si256(_mm256_add_epi32(lane, _mm256_set1_epi32(r)), _mm256_set1_epi32(7))); \
            const __m256 deeper = _mm256_blend_ps(_mm256_cmp_ps(ej, e, _CMP_GT_OQ), _mm256_cmp_ps(ej, e, _CMP_GE_OQ), (1 << (8 - r)) - 1); \
            rank = _mm256_sub_epi32(rank, _mm256_castps_si256(deeper));                                       \
        }
        IVM_PUSH_ROTATION(1) IVM_PUSH_ROTATION(2) IVM_PUSH_ROTATION(3) IVM_PUSH_ROTATION(4)
        IVM_PUSH_ROTATION(5) IVM_PUSH_ROTATION(6) IVM_PUSH_ROTATION(7)
#undef IVM_PUSH_ROTATION
        const int base = *sp;
        rank = _mm256_add_epi32(_mm256_blendv_epi8(_mm256_set1_epi32(7), rank, hit), _mm256_set1_epi32(base));
        alignas(32) int32_t at[8];
        alignas(32) float en[8];
        _mm256_store_si256(reinterpret_cast<__m256i*>(at), rank);
        _mm256_store_ps(en, e);
        for (int s = 0; s < 8; ++s) stack[at[s]] = {n->child[s], n->meta[s], en[s]};
        *sp = base + __builtin_popcount(mask);
    }

    // IVM12 records, n <= 8 (the builder's leaves; longer ones go eight at a time).
    static uint32_t leaf(const float* recs, uint32_t n, bool, const LeafRay& r, float tnear, float tfar, float* t_out,
                         float* u_out, float* v_out) {
        if (n <= 8) return leaf8(recs, n, r, tnear, tfar, t_out, u_out, v_out);  // every leaf the converter writes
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
        // The row of each lane is looked up (kLeafRows), not chosen by `i < n ? i : n - 1`: GCC made that
        // a chain of compares and jumps on n, which varies from leaf to leaf (0.88 mispredictions a
        // leaf on 2CylinderEngine, callgrind --branch-sim).
        __m256 a[8];
        __m128 b[8];
        const uint8_t* rows = kLeafRows.at[n];
        for (uint32_t i = 0; i < 8; ++i) {
            const float* rec = reinterpret_cast<const float*>(reinterpret_cast<const char*>(recs) + 8 * size_t{rows[i]});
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
