// The AVX2 kernels carry __attribute__((target("avx2"))) (the rest of the file, and the inline functions it
// shares with other files, stay baseline x86-64); they are only called after cpuHasAvx2().
// Every kernel evaluates the same expressions in the same order as its scalar variant (no FMA: the
// build has -ffp-contract=off and the intrinsics used are separate multiplies and adds), so results
// agree bit for bit.
#include "simd_kernels.h"

#include <immintrin.h>

#include <cmath>
#include <utility>

namespace ivm::accuracy {
namespace {

inline float dot3(float a0, float a1, float a2, float b0, float b1, float b2) {
    const float x = a0 * b0, y = a1 * b1, z = a2 * b2;
    return (x + y) + z;
}

template <int Floats>
KernelResult scalarIvm(const PairBatch& b) {
    KernelResult r;
    const std::vector<float>* rec = Floats == 12 ? b.ivm12 : b.ivm9;
    const int s = Floats == 12 ? 4 : 3;
    for (size_t i = 0; i < b.n; ++i) {
        float q0, q1, q2;
        if (Floats == 12) {
            q0 = rec[3][i], q1 = rec[7][i], q2 = rec[11][i];
        } else {
            q0 = (rec[0][i] + rec[3][i]) + rec[6][i];
            q1 = (rec[1][i] + rec[4][i]) + rec[7][i];
            q2 = (rec[2][i] + rec[5][i]) + rec[8][i];
        }
        const float ox = b.lo[0][i], oy = b.lo[1][i], oz = b.lo[2][i];
        const float dx = b.ld[0][i], dy = b.ld[1][i], dz = b.ld[2][i];
        const float qd = dot3(q0, q1, q2, dx, dy, dz);
        if (qd == 0.0f) continue;
        const float t = (1.0f - dot3(q0, q1, q2, ox, oy, oz)) / qd;
        if (!(t > 0.0f)) continue;
        const float px = ox + t * dx, py = oy + t * dy, pz = oz + t * dz;
        const float b0 = dot3(rec[0][i], rec[1][i], rec[2][i], px, py, pz);
        const float b1 = dot3(rec[s][i], rec[s + 1][i], rec[s + 2][i], px, py, pz);
        const float b2 = dot3(rec[2 * s][i], rec[2 * s + 1][i], rec[2 * s + 2][i], px, py, pz);
        if (b0 >= 0.0f && b1 >= 0.0f && b2 >= 0.0f) {
            ++r.hits;
            r.t_sum += t;
        }
    }
    return r;
}

#define IVM_AVX2 __attribute__((target("avx2")))

IVM_AVX2 inline __m256 dot3v(__m256 a0, __m256 a1, __m256 a2, __m256 b0, __m256 b1, __m256 b2) {
    return _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(a0, b0), _mm256_mul_ps(a1, b1)), _mm256_mul_ps(a2, b2));
}
IVM_AVX2 inline __m256 ld(const std::vector<float>& v, size_t i) { return _mm256_loadu_ps(v.data() + i); }
// Branch-free tallies (a data-dependent branch per lane would time the branch predictor, not the test).
struct Tally {
    __m256 count, t_sum;
};
IVM_AVX2 inline Tally tallyStart() { return {_mm256_setzero_ps(), _mm256_setzero_ps()}; }
IVM_AVX2 inline void tallyAdd(Tally* a, __m256 mask, __m256 t) {
    a->count = _mm256_add_ps(a->count, _mm256_and_ps(mask, _mm256_set1_ps(1.0f)));
    a->t_sum = _mm256_add_ps(a->t_sum, _mm256_and_ps(mask, t));
}
IVM_AVX2 inline void tallyEnd(const Tally& a, KernelResult* r) {
    alignas(32) float c[8], t[8];
    _mm256_store_ps(c, a.count);
    _mm256_store_ps(t, a.t_sum);
    for (int l = 0; l < 8; ++l) {
        r->hits += static_cast<uint64_t>(c[l]);
        r->t_sum += t[l];
    }
}

// intersectRecord's arithmetic on eight (record, ray) pairs, in its order: q'.d, t = (1 - q'.o) / q'.d,
// p = o + t d and the weights b_k = r_k . p, with the rows r_k at floats 0, s and 2 s of the record
// and q' given (stored for IVM12, summed from the rows for IVM9).
struct RecordLanes {
    __m256 qd, t, b0, b1, b2;
};
IVM_AVX2 inline RecordLanes recordLanes(const std::vector<float>* rec, int s, __m256 q0, __m256 q1, __m256 q2,
                                        const std::vector<float>* o, const std::vector<float>* d, size_t i) {
    const __m256 ox = ld(o[0], i), oy = ld(o[1], i), oz = ld(o[2], i);
    const __m256 dx = ld(d[0], i), dy = ld(d[1], i), dz = ld(d[2], i);
    RecordLanes l;
    l.qd = dot3v(q0, q1, q2, dx, dy, dz);
    l.t = _mm256_div_ps(_mm256_sub_ps(_mm256_set1_ps(1.0f), dot3v(q0, q1, q2, ox, oy, oz)), l.qd);
    const __m256 px = _mm256_add_ps(ox, _mm256_mul_ps(l.t, dx));
    const __m256 py = _mm256_add_ps(oy, _mm256_mul_ps(l.t, dy));
    const __m256 pz = _mm256_add_ps(oz, _mm256_mul_ps(l.t, dz));
    l.b0 = dot3v(ld(rec[0], i), ld(rec[1], i), ld(rec[2], i), px, py, pz);
    l.b1 = dot3v(ld(rec[s], i), ld(rec[s + 1], i), ld(rec[s + 2], i), px, py, pz);
    l.b2 = dot3v(ld(rec[2 * s], i), ld(rec[2 * s + 1], i), ld(rec[2 * s + 2], i), px, py, pz);
    return l;
}
IVM_AVX2 inline RecordLanes ivm12Lanes(const std::vector<float>* rec, const std::vector<float>* o,
                                       const std::vector<float>* d, size_t i) {
    return recordLanes(rec, 4, ld(rec[3], i), ld(rec[7], i), ld(rec[11], i), o, d, i);
}

template <int Floats>
IVM_AVX2 KernelResult avx2Ivm(const PairBatch& b) {
    KernelResult r;
    Tally tally = tallyStart();
    const std::vector<float>* rec = Floats == 12 ? b.ivm12 : b.ivm9;
    const int s = Floats == 12 ? 4 : 3;
    const __m256 zero = _mm256_setzero_ps();
    for (size_t i = 0; i < b.n; i += 8) {
        __m256 q0, q1, q2;
        if (Floats == 12) {
            q0 = ld(rec[3], i), q1 = ld(rec[7], i), q2 = ld(rec[11], i);
        } else {
            q0 = _mm256_add_ps(_mm256_add_ps(ld(rec[0], i), ld(rec[3], i)), ld(rec[6], i));
            q1 = _mm256_add_ps(_mm256_add_ps(ld(rec[1], i), ld(rec[4], i)), ld(rec[7], i));
            q2 = _mm256_add_ps(_mm256_add_ps(ld(rec[2], i), ld(rec[5], i)), ld(rec[8], i));
        }
        const RecordLanes l = recordLanes(rec, s, q0, q1, q2, b.lo, b.ld, i);
        const __m256 qd = l.qd, t = l.t, b0 = l.b0, b1 = l.b1, b2 = l.b2;
        __m256 m = _mm256_cmp_ps(qd, zero, _CMP_NEQ_OQ);
        m = _mm256_and_ps(m, _mm256_cmp_ps(t, zero, _CMP_GT_OQ));
        m = _mm256_and_ps(m, _mm256_cmp_ps(b0, zero, _CMP_GE_OQ));
        m = _mm256_and_ps(m, _mm256_cmp_ps(b1, zero, _CMP_GE_OQ));
        m = _mm256_and_ps(m, _mm256_cmp_ps(b2, zero, _CMP_GE_OQ));
        tallyAdd(&tally, m, t);
    }
    tallyEnd(tally, &r);
    return r;
}

KernelResult scalarMt(const PairBatch& b) {
    KernelResult r;
    for (size_t i = 0; i < b.n; ++i) {
        float v0[3], e1[3], e2[3], o[3], d[3];
        for (int k = 0; k < 3; ++k) {
            v0[k] = b.corners[k][i];
            e1[k] = b.corners[3 + k][i] - v0[k];
            e2[k] = b.corners[6 + k][i] - v0[k];
            o[k] = b.wo[k][i];
            d[k] = b.wd[k][i];
        }
        const float P0 = d[1] * e2[2] - d[2] * e2[1], P1 = d[2] * e2[0] - d[0] * e2[2], P2 = d[0] * e2[1] - d[1] * e2[0];
        const float det = dot3(e1[0], e1[1], e1[2], P0, P1, P2);
        if (det == 0.0f) continue;
        const float inv = 1.0f / det;
        const float s0 = o[0] - v0[0], s1 = o[1] - v0[1], s2 = o[2] - v0[2];
        const float u = dot3(s0, s1, s2, P0, P1, P2) * inv;
        if (!(u >= 0.0f && u <= 1.0f)) continue;
        const float Q0 = s1 * e1[2] - s2 * e1[1], Q1 = s2 * e1[0] - s0 * e1[2], Q2 = s0 * e1[1] - s1 * e1[0];
        const float v = dot3(d[0], d[1], d[2], Q0, Q1, Q2) * inv;
        if (!(v >= 0.0f && u + v <= 1.0f)) continue;
        const float t = dot3(e2[0], e2[1], e2[2], Q0, Q1, Q2) * inv;
        if (!(t > 0.0f)) continue;
        ++r.hits;
        r.t_sum += t;
    }
    return r;
}

IVM_AVX2 KernelResult avx2Mt(const PairBatch& b) {
    KernelResult r;
    Tally tally = tallyStart();
    const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f);
    for (size_t i = 0; i < b.n; i += 8) {
        const __m256 v0x = ld(b.corners[0], i), v0y = ld(b.corners[1], i), v0z = ld(b.corners[2], i);
        const __m256 e1x = _mm256_sub_ps(ld(b.corners[3], i), v0x), e1y = _mm256_sub_ps(ld(b.corners[4], i), v0y),
                     e1z = _mm256_sub_ps(ld(b.corners[5], i), v0z);
        const __m256 e2x = _mm256_sub_ps(ld(b.corners[6], i), v0x), e2y = _mm256_sub_ps(ld(b.corners[7], i), v0y),
                     e2z = _mm256_sub_ps(ld(b.corners[8], i), v0z);
        const __m256 dx = ld(b.wd[0], i), dy = ld(b.wd[1], i), dz = ld(b.wd[2], i);
        const __m256 P0 = _mm256_sub_ps(_mm256_mul_ps(dy, e2z), _mm256_mul_ps(dz, e2y));
        const __m256 P1 = _mm256_sub_ps(_mm256_mul_ps(dz, e2x), _mm256_mul_ps(dx, e2z));
        const __m256 P2 = _mm256_sub_ps(_mm256_mul_ps(dx, e2y), _mm256_mul_ps(dy, e2x));
        const __m256 det = dot3v(e1x, e1y, e1z, P0, P1, P2);
        const __m256 inv = _mm256_div_ps(one, det);
        const __m256 s0 = _mm256_sub_ps(ld(b.wo[0], i), v0x), s1 = _mm256_sub_ps(ld(b.wo[1], i), v0y),
                     s2 = _mm256_sub_ps(ld(b.wo[2], i), v0z);
        const __m256 u = _mm256_mul_ps(dot3v(s0, s1, s2, P0, P1, P2), inv);
        const __m256 Q0 = _mm256_sub_ps(_mm256_mul_ps(s1, e1z), _mm256_mul_ps(s2, e1y));
        const __m256 Q1 = _mm256_sub_ps(_mm256_mul_ps(s2, e1x), _mm256_mul_ps(s0, e1z));
        const __m256 Q2 = _mm256_sub_ps(_mm256_mul_ps(s0, e1y), _mm256_mul_ps(s1, e1x));
        const __m256 v = _mm256_mul_ps(dot3v(dx, dy, dz, Q0, Q1, Q2), inv);
        const __m256 t = _mm256_mul_ps(dot3v(e2x, e2y, e2z, Q0, Q1, Q2), inv);
        __m256 m = _mm256_cmp_ps(det, zero, _CMP_NEQ_OQ);
        m = _mm256_and_ps(m, _mm256_cmp_ps(u, zero, _CMP_GE_OQ));
        m = _mm256_and_ps(m, _mm256_cmp_ps(u, one, _CMP_LE_OQ));
        m = _mm256_and_ps(m, _mm256_cmp_ps(v, zero, _CMP_GE_OQ));
        m = _mm256_and_ps(m, _mm256_cmp_ps(_mm256_add_ps(u, v), one, _CMP_LE_OQ));
        m = _mm256_and_ps(m, _mm256_cmp_ps(t, zero, _CMP_GT_OQ));
        tallyAdd(&tally, m, t);
    }
    tallyEnd(tally, &r);
    return r;
}

KernelResult scalarIvmDouble(const PairBatch& b) {
    KernelResult r;
    for (size_t i = 0; i < b.n; ++i) {
        const auto d3 = [](double a0, double a1, double a2, double b0, double b1, double b2) {
            const double x = a0 * b0, y = a1 * b1, z = a2 * b2;
            return (x + y) + z;
        };
        const std::vector<double>* rec = b.ivm64;
        const double qd = d3(rec[3][i], rec[7][i], rec[11][i], b.ld64[0][i], b.ld64[1][i], b.ld64[2][i]);
        if (qd == 0.0) continue;
        const double t = (1.0 - d3(rec[3][i], rec[7][i], rec[11][i], b.lo64[0][i], b.lo64[1][i], b.lo64[2][i])) / qd;
        if (!(t > 0.0)) continue;
        const double px = b.lo64[0][i] + t * b.ld64[0][i], py = b.lo64[1][i] + t * b.ld64[1][i],
                     pz = b.lo64[2][i] + t * b.ld64[2][i];
        if (d3(rec[0][i], rec[1][i], rec[2][i], px, py, pz) >= 0 && d3(rec[4][i], rec[5][i], rec[6][i], px, py, pz) >= 0 &&
            d3(rec[8][i], rec[9][i], rec[10][i], px, py, pz) >= 0) {
            ++r.hits;
            r.t_sum += t;
        }
    }
    return r;
}

KernelResult scalarWatertight(const PairBatch& b) {
    KernelResult r;
    for (size_t i = 0; i < b.n; ++i) {
        WatertightHit h;
        if (!intersectWatertight(&b.ivm12_aos[12 * i], true, b.wray[i], b.wtnear[i], INFINITY, &h)) continue;
        const double tw = b.t0[i] + double(h.t);  // as ivmWatertight12
        if (tw > 0.0) {
            ++r.hits;
            r.t_sum += tw;
        }
    }
    return r;
}

KernelResult scalarBw(const PairBatch& b) {
    KernelResult r;
    for (size_t i = 0; i < b.n; ++i) {
        const std::vector<float>* m = b.bw;
        const float ox = b.wo[0][i], oy = b.wo[1][i], oz = b.wo[2][i], dx = b.wd[0][i], dy = b.wd[1][i], dz = b.wd[2][i];
        const float tz = dot3(m[8][i], m[9][i], m[10][i], ox, oy, oz) + m[11][i];
        const float dd = dot3(m[8][i], m[9][i], m[10][i], dx, dy, dz);
        if (dd == 0.0f) continue;
        const float t = -tz / dd;
        if (!(t > 0.0f)) continue;
        const float px = ox + t * dx, py = oy + t * dy, pz = oz + t * dz;
        const float u = dot3(m[0][i], m[1][i], m[2][i], px, py, pz) + m[3][i];
        if (!(u >= 0.0f && u <= 1.0f)) continue;
        const float v = dot3(m[4][i], m[5][i], m[6][i], px, py, pz) + m[7][i];
        if (!(v >= 0.0f && u + v <= 1.0f)) continue;
        ++r.hits;
        r.t_sum += t;
    }
    return r;
}

// ---- IVM12 with the ray moved to its closest approach to the cluster origin (ivmLocal12Reorigin) ----

KernelResult scalarIvmReorigin(const PairBatch& b) {
    KernelResult r;
    const std::vector<float>* rec = b.ivm12;
    for (size_t i = 0; i < b.n; ++i) {
        const float q0 = rec[3][i], q1 = rec[7][i], q2 = rec[11][i];
        const float ox = b.ro[0][i], oy = b.ro[1][i], oz = b.ro[2][i];
        const float dx = b.ld[0][i], dy = b.ld[1][i], dz = b.ld[2][i];
        const float qd = dot3(q0, q1, q2, dx, dy, dz);
        if (qd == 0.0f) continue;
        const float t = (1.0f - dot3(q0, q1, q2, ox, oy, oz)) / qd;
        const double tw = b.t0[i] + double(t);
        if (!(tw > 0.0)) continue;
        const float px = ox + t * dx, py = oy + t * dy, pz = oz + t * dz;
        const float b0 = dot3(rec[0][i], rec[1][i], rec[2][i], px, py, pz);
        const float b1 = dot3(rec[4][i], rec[5][i], rec[6][i], px, py, pz);
        const float b2 = dot3(rec[8][i], rec[9][i], rec[10][i], px, py, pz);
        if (b0 >= 0.0f && b1 >= 0.0f && b2 >= 0.0f) {
            ++r.hits;
            r.t_sum += tw;
        }
    }
    return r;
}

// t_world = t0 + t' in float64 (as the scalar form), four lanes per half; back to one 8-lane mask.
IVM_AVX2 inline __m256 positiveWorldT(const PairBatch& b, size_t i, __m256 t, __m256* t_world) {
    const __m256d zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0);
    const __m256d lo = _mm256_add_pd(_mm256_loadu_pd(b.t0.data() + i), _mm256_cvtps_pd(_mm256_castps256_ps128(t)));
    const __m256d hi = _mm256_add_pd(_mm256_loadu_pd(b.t0.data() + i + 4), _mm256_cvtps_pd(_mm256_extractf128_ps(t, 1)));
    const __m128 m_lo = _mm256_cvtpd_ps(_mm256_and_pd(_mm256_cmp_pd(lo, zero, _CMP_GT_OQ), one));
    const __m128 m_hi = _mm256_cvtpd_ps(_mm256_and_pd(_mm256_cmp_pd(hi, zero, _CMP_GT_OQ), one));
    *t_world = _mm256_set_m128(_mm256_cvtpd_ps(hi), _mm256_cvtpd_ps(lo));
    return _mm256_cmp_ps(_mm256_set_m128(m_hi, m_lo), _mm256_setzero_ps(), _CMP_NEQ_OQ);
}

IVM_AVX2 KernelResult avx2IvmReorigin(const PairBatch& b) {
    KernelResult r;
    Tally tally = tallyStart();
    const std::vector<float>* rec = b.ivm12;
    const __m256 zero = _mm256_setzero_ps();
    for (size_t i = 0; i < b.n; i += 8) {
        const RecordLanes l = ivm12Lanes(rec, b.ro, b.ld, i);
        const __m256 qd = l.qd, t = l.t, b0 = l.b0, b1 = l.b1, b2 = l.b2;
        __m256 tw;
        __m256 m = _mm256_cmp_ps(qd, zero, _CMP_NEQ_OQ);
        m = _mm256_and_ps(m, positiveWorldT(b, i, t, &tw));
        m = _mm256_and_ps(m, _mm256_cmp_ps(b0, zero, _CMP_GE_OQ));
        m = _mm256_and_ps(m, _mm256_cmp_ps(b1, zero, _CMP_GE_OQ));
        m = _mm256_and_ps(m, _mm256_cmp_ps(b2, zero, _CMP_GE_OQ));
        tallyAdd(&tally, m, tw);
    }
    tallyEnd(tally, &r);
    return r;
}

// ---- Baldwin-Weber ----

IVM_AVX2 KernelResult avx2Bw(const PairBatch& b) {
    KernelResult r;
    Tally tally = tallyStart();
    const std::vector<float>* m = b.bw;
    const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f), sign = _mm256_set1_ps(-0.0f);
    for (size_t i = 0; i < b.n; i += 8) {
        const __m256 ox = ld(b.wo[0], i), oy = ld(b.wo[1], i), oz = ld(b.wo[2], i);
        const __m256 dx = ld(b.wd[0], i), dy = ld(b.wd[1], i), dz = ld(b.wd[2], i);
        const __m256 m8 = ld(m[8], i), m9 = ld(m[9], i), m10 = ld(m[10], i);
        const __m256 tz = _mm256_add_ps(dot3v(m8, m9, m10, ox, oy, oz), ld(m[11], i));
        const __m256 dd = dot3v(m8, m9, m10, dx, dy, dz);
        const __m256 t = _mm256_div_ps(_mm256_xor_ps(tz, sign), dd);  // -tz / dd, the negation exact
        const __m256 px = _mm256_add_ps(ox, _mm256_mul_ps(t, dx));
        const __m256 py = _mm256_add_ps(oy, _mm256_mul_ps(t, dy));
        const __m256 pz = _mm256_add_ps(oz, _mm256_mul_ps(t, dz));
        const __m256 u = _mm256_add_ps(dot3v(ld(m[0], i), ld(m[1], i), ld(m[2], i), px, py, pz), ld(m[3], i));
        const __m256 v = _mm256_add_ps(dot3v(ld(m[4], i), ld(m[5], i), ld(m[6], i), px, py, pz), ld(m[7], i));
        __m256 k = _mm256_cmp_ps(dd, zero, _CMP_NEQ_OQ);
        k = _mm256_and_ps(k, _mm256_cmp_ps(t, zero, _CMP_GT_OQ));
        k = _mm256_and_ps(k, _mm256_cmp_ps(u, zero, _CMP_GE_OQ));
        k = _mm256_and_ps(k, _mm256_cmp_ps(u, one, _CMP_LE_OQ));
        k = _mm256_and_ps(k, _mm256_cmp_ps(v, zero, _CMP_GE_OQ));
        k = _mm256_and_ps(k, _mm256_cmp_ps(_mm256_add_ps(u, v), one, _CMP_LE_OQ));
        tallyAdd(&tally, k, t);
    }
    tallyEnd(tally, &r);
    return r;
}

// ---- Woop-Benthin-Wald, with the per-ray set-up precomputed (makePairBatch) ----

// Exact signs for edge functions that came out zero: products of floats are exact in double.
inline float edgeInDouble(float a, float b, float c, float d) {
    return static_cast<float>(double(a) * double(b) - double(c) * double(d));
}

KernelResult scalarWbwPrecomputed(const PairBatch& b) {
    KernelResult r;
    for (size_t i = 0; i < b.n; ++i) {
        if (!b.wbw_ok[i]) continue;
        const int kx = b.wbw_k[0][i], ky = b.wbw_k[1][i], kz = b.wbw_k[2][i];
        const float Sx = b.wbw_s[0][i], Sy = b.wbw_s[1][i], Sz = b.wbw_s[2][i];
        float A[3], B[3], C[3];
        for (int k = 0; k < 3; ++k) {
            A[k] = b.corners[k][i] - b.wo[k][i];
            B[k] = b.corners[3 + k][i] - b.wo[k][i];
            C[k] = b.corners[6 + k][i] - b.wo[k][i];
        }
        const float Ax = A[kx] - Sx * A[kz], Ay = A[ky] - Sy * A[kz];
        const float Bx = B[kx] - Sx * B[kz], By = B[ky] - Sy * B[kz];
        const float Cx = C[kx] - Sx * C[kz], Cy = C[ky] - Sy * C[kz];
        float U = Cx * By - Cy * Bx, V = Ax * Cy - Ay * Cx, W = Bx * Ay - By * Ax;
        if (U == 0.0f || V == 0.0f || W == 0.0f) {
            U = edgeInDouble(Cx, By, Cy, Bx);
            V = edgeInDouble(Ax, Cy, Ay, Cx);
            W = edgeInDouble(Bx, Ay, By, Ax);
        }
        if ((U < 0.0f || V < 0.0f || W < 0.0f) && (U > 0.0f || V > 0.0f || W > 0.0f)) continue;
        const float det = U + V + W;
        if (det == 0.0f) continue;
        const float T = (U * (Sz * A[kz]) + V * (Sz * B[kz])) + W * (Sz * C[kz]);
        const float t = T * (1.0f / det);
        if (!(t > 0.0f)) continue;
        ++r.hits;
        r.t_sum += t;
    }
    return r;
}

// Lane-wise choice of component k[lane] of (x0, x1, x2).
IVM_AVX2 inline __m256 pick(__m256i k, __m256 x0, __m256 x1, __m256 x2) {
    const __m256 is0 = _mm256_castsi256_ps(_mm256_cmpeq_epi32(k, _mm256_setzero_si256()));
    const __m256 is1 = _mm256_castsi256_ps(_mm256_cmpeq_epi32(k, _mm256_set1_epi32(1)));
    return _mm256_blendv_ps(_mm256_blendv_ps(x2, x1, is1), x0, is0);
}
IVM_AVX2 inline __m256i ldi(const std::vector<int32_t>& v, size_t i) {
    return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(v.data() + i));
}
IVM_AVX2 inline __m256 edge(__m256 a, __m256 b, __m256 c, __m256 d) {
    return _mm256_sub_ps(_mm256_mul_ps(a, b), _mm256_mul_ps(c, d));
}

IVM_AVX2 KernelResult avx2Wbw(const PairBatch& b) {
    KernelResult r;
    Tally tally = tallyStart();
    const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f);
    for (size_t i = 0; i < b.n; i += 8) {
        const __m256i kx = ldi(b.wbw_k[0], i), ky = ldi(b.wbw_k[1], i), kz = ldi(b.wbw_k[2], i);
        const __m256 Sx = ld(b.wbw_s[0], i), Sy = ld(b.wbw_s[1], i), Sz = ld(b.wbw_s[2], i);
        const __m256 o0 = ld(b.wo[0], i), o1 = ld(b.wo[1], i), o2 = ld(b.wo[2], i);
        __m256 P[3][3];  // corner j - origin, component k
        for (int j = 0; j < 3; ++j) {
            P[j][0] = _mm256_sub_ps(ld(b.corners[3 * j], i), o0);
            P[j][1] = _mm256_sub_ps(ld(b.corners[3 * j + 1], i), o1);
            P[j][2] = _mm256_sub_ps(ld(b.corners[3 * j + 2], i), o2);
        }
        __m256 X[3], Y[3], Z[3];
        for (int j = 0; j < 3; ++j) {
            Z[j] = pick(kz, P[j][0], P[j][1], P[j][2]);
            X[j] = _mm256_sub_ps(pick(kx, P[j][0], P[j][1], P[j][2]), _mm256_mul_ps(Sx, Z[j]));
            Y[j] = _mm256_sub_ps(pick(ky, P[j][0], P[j][1], P[j][2]), _mm256_mul_ps(Sy, Z[j]));
        }
        __m256 U = edge(X[2], Y[1], Y[2], X[1]), V = edge(X[0], Y[2], Y[0], X[2]), W = edge(X[1], Y[0], Y[1], X[0]);
        const __m256 any_zero = _mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps(U, zero, _CMP_EQ_OQ), _mm256_cmp_ps(V, zero, _CMP_EQ_OQ)),
                                             _mm256_cmp_ps(W, zero, _CMP_EQ_OQ));
        if (_mm256_movemask_ps(any_zero)) {  // rare: redo those lanes' edge functions in double
            alignas(32) float x[3][8], y[3][8], u[8], v[8], w[8], z[8];
            for (int j = 0; j < 3; ++j) {
                _mm256_store_ps(x[j], X[j]);
                _mm256_store_ps(y[j], Y[j]);
            }
            _mm256_store_ps(u, U);
            _mm256_store_ps(v, V);
            _mm256_store_ps(w, W);
            _mm256_store_ps(z, any_zero);
            for (int l = 0; l < 8; ++l)
                if (z[l] != 0.0f) {  // a set mask lane is a NaN pattern: not equal to zero
                    u[l] = edgeInDouble(x[2][l], y[1][l], y[2][l], x[1][l]);
                    v[l] = edgeInDouble(x[0][l], y[2][l], y[0][l], x[2][l]);
                    w[l] = edgeInDouble(x[1][l], y[0][l], y[1][l], x[0][l]);
                }
            U = _mm256_load_ps(u);
            V = _mm256_load_ps(v);
            W = _mm256_load_ps(w);
        }
        const __m256 neg = _mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps(U, zero, _CMP_LT_OQ), _mm256_cmp_ps(V, zero, _CMP_LT_OQ)),
                                        _mm256_cmp_ps(W, zero, _CMP_LT_OQ));
        const __m256 pos = _mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps(U, zero, _CMP_GT_OQ), _mm256_cmp_ps(V, zero, _CMP_GT_OQ)),
                                        _mm256_cmp_ps(W, zero, _CMP_GT_OQ));
        const __m256 det = _mm256_add_ps(_mm256_add_ps(U, V), W);
        const __m256 T = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(U, _mm256_mul_ps(Sz, Z[0])), _mm256_mul_ps(V, _mm256_mul_ps(Sz, Z[1]))),
                                       _mm256_mul_ps(W, _mm256_mul_ps(Sz, Z[2])));
        const __m256 t = _mm256_mul_ps(T, _mm256_div_ps(one, det));
        __m256 m = _mm256_castsi256_ps(_mm256_cmpeq_epi32(ldi(b.wbw_ok, i), _mm256_set1_epi32(1)));
        m = _mm256_andnot_ps(_mm256_and_ps(neg, pos), m);
        m = _mm256_and_ps(m, _mm256_cmp_ps(det, zero, _CMP_NEQ_OQ));
        m = _mm256_and_ps(m, _mm256_cmp_ps(t, zero, _CMP_GT_OQ));
        tallyAdd(&tally, m, t);
    }
    tallyEnd(tally, &r);
    return r;
}

// ---- the watertight IVM12: the plain test eight at a time, lanes that need the bound in scalar ----

IVM_AVX2 KernelResult avx2Watertight(const PairBatch& b) {
    // ivmWatertight12 eight at a time: the closest-approach ray (as avx2IvmReorigin), the plain test with
    // t' > wtnear and t0 + t' > 0 (float64), and the lanes whose weights are not all >= 0 through
    // intersectWatertight in scalar (its fast path is this plain test, so the split changes nothing).
    KernelResult r;
    Tally tally = tallyStart();
    const std::vector<float>* rec = b.ivm12;
    const __m256 zero = _mm256_setzero_ps(), inf = _mm256_set1_ps(INFINITY);
    for (size_t i = 0; i < b.n; i += 8) {
        const RecordLanes l = ivm12Lanes(rec, b.ro, b.ld, i);
        const __m256 qd = l.qd, t = l.t, b0 = l.b0, b1 = l.b1, b2 = l.b2;
        __m256 valid = _mm256_cmp_ps(qd, zero, _CMP_NEQ_OQ);
        valid = _mm256_and_ps(valid, _mm256_cmp_ps(t, ld(b.wtnear, i), _CMP_GT_OQ));
        valid = _mm256_and_ps(valid, _mm256_cmp_ps(t, inf, _CMP_LT_OQ));
        __m256 inside = _mm256_and_ps(_mm256_cmp_ps(b0, zero, _CMP_GE_OQ), _mm256_cmp_ps(b1, zero, _CMP_GE_OQ));
        inside = _mm256_and_ps(inside, _mm256_cmp_ps(b2, zero, _CMP_GE_OQ));
        __m256 tw;
        const __m256 world = positiveWorldT(b, i, t, &tw);
        tallyAdd(&tally, _mm256_and_ps(_mm256_and_ps(valid, inside), world), tw);
        const int slow = _mm256_movemask_ps(_mm256_andnot_ps(inside, valid));
        for (int l = 0; l < 8; ++l)
            if (slow & (1 << l)) {
                WatertightHit h;
                if (!intersectWatertight(&b.ivm12_aos[12 * (i + l)], true, b.wray[i + l], b.wtnear[i + l], INFINITY, &h))
                    continue;
                const double tl = b.t0[i + l] + double(h.t);
                if (tl > 0.0) {
                    ++r.hits;
                    r.t_sum += tl;
                }
            }
    }
    tallyEnd(tally, &r);
    return r;
}
}  // namespace

bool cpuHasAvx2() { return __builtin_cpu_supports("avx2"); }

PairBatch makePairBatch(const TriangleSet& set, const std::vector<StudyRay>& rays, const std::vector<uint32_t>& targets) {
    PairBatch b;
    b.n = rays.size() / 8 * 8;
    auto resize = [&](auto* arrays, int count) {
        for (int k = 0; k < count; ++k) arrays[k].resize(b.n);
    };
    resize(b.ivm12, 12);
    resize(b.ivm9, 9);
    resize(b.corners, 9);
    resize(b.bw, 12);
    resize(b.ivm64, 12);
    resize(b.lo, 3);
    resize(b.ld, 3);
    resize(b.wo, 3);
    resize(b.wd, 3);
    resize(b.lo64, 3);
    resize(b.ld64, 3);
    b.wray.resize(b.n);
    b.wtnear.resize(b.n);
    b.ivm12_aos.resize(12 * b.n);
    resize(b.ro, 3);
    b.t0.resize(b.n);
    for (int k = 0; k < 3; ++k) {
        b.wbw_k[k].resize(b.n);
        b.wbw_s[k].resize(b.n);
    }
    b.wbw_ok.resize(b.n);
    for (size_t i = 0; i < b.n; ++i) {
        const TriangleInputs& t = set.tris[targets[i]];
        const StudyRay& ray = rays[i];
        float bw[12];
        baldwinWeberTransform(t.world32, bw);
        for (int k = 0; k < 12; ++k) {
            b.ivm12[k][i] = t.rec12[k];
            b.bw[k][i] = bw[k];
            b.ivm64[k][i] = t.rec64[k];
            b.ivm12_aos[12 * i + k] = t.rec12[k];
        }
        for (int k = 0; k < 9; ++k) {
            b.ivm9[k][i] = t.rec9[k];
            b.corners[k][i] = t.world32[k];
        }
        for (int k = 0; k < 3; ++k) {
            b.lo64[k][i] = (ray.o[k] - t.T[k]) - t.C[k];
            b.ld64[k][i] = ray.d[k];
            b.lo[k][i] = static_cast<float>(b.lo64[k][i]);
            b.ld[k][i] = static_cast<float>(ray.d[k]);
            b.wo[k][i] = static_cast<float>(ray.o[k]);
            b.wd[k][i] = static_cast<float>(ray.d[k]);
        }
        float ro[3], rd[3];
        closestApproachRay(t, ray, ro, rd, &b.t0[i]);
        for (int k = 0; k < 3; ++k) b.ro[k][i] = ro[k];
        b.wray[i] = watertightMovedRay(t, ray, ro, rd, b.t0[i]);
        b.wtnear[i] = watertightLocalTnear(b.t0[i]);
        // As woopBenthinWald: the dominant axis of the float32 direction, the winding kept.
        const float dv[3] = {b.wd[0][i], b.wd[1][i], b.wd[2][i]};
        int kz = 0;
        for (int k = 1; k < 3; ++k)
            if (std::fabs(dv[k]) > std::fabs(dv[kz])) kz = k;
        int kx = (kz + 1) % 3, ky = (kx + 1) % 3;
        if (dv[kz] < 0.0f) std::swap(kx, ky);
        b.wbw_k[0][i] = kx;
        b.wbw_k[1][i] = ky;
        b.wbw_k[2][i] = kz;
        b.wbw_ok[i] = dv[kz] != 0.0f;
        b.wbw_s[0][i] = b.wbw_ok[i] ? dv[kx] / dv[kz] : 0.0f;
        b.wbw_s[1][i] = b.wbw_ok[i] ? dv[ky] / dv[kz] : 0.0f;
        b.wbw_s[2][i] = b.wbw_ok[i] ? 1.0f / dv[kz] : 0.0f;
    }
    return b;
}

std::vector<Kernel> allKernels() {
    std::vector<Kernel> k = {
        {"ivm12_local", "scalar", scalarIvm<12>},
        {"ivm9_local", "scalar", scalarIvm<9>},
        {"ivm_double", "scalar", scalarIvmDouble},
        {"ivm12_watertight", "scalar", scalarWatertight},
        {"moller_trumbore", "scalar", scalarMt},
        {"ivm12_ray_reorigin", "scalar", scalarIvmReorigin},
        {"woop_watertight", "scalar", scalarWbwPrecomputed},
        {"baldwin_weber", "scalar", scalarBw},
    };
    if (cpuHasAvx2()) {
        k.push_back({"ivm12_local", "avx2x8", avx2Ivm<12>});
        k.push_back({"ivm9_local", "avx2x8", avx2Ivm<9>});
        k.push_back({"moller_trumbore", "avx2x8", avx2Mt});
        k.push_back({"ivm12_ray_reorigin", "avx2x8", avx2IvmReorigin});
        k.push_back({"ivm12_watertight", "avx2x8", avx2Watertight});
        k.push_back({"woop_watertight", "avx2x8", avx2Wbw});
        k.push_back({"baldwin_weber", "avx2x8", avx2Bw});
    }
    return k;
}

}  // namespace ivm::accuracy
