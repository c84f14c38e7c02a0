// IVM stage: the inverse vertex matrix of every non-degenerate triangle, from the stored float32
// local coordinates, rounded once to float32.
//
// With M = [v0 v1 v2] (columns), the rows of M^-1 are r0 = (v1 x v2)/det, r1 = (v2 x v0)/det,
// r2 = (v0 x v1)/det with det = v0 . (v1 x v2), and q' = r0 + r1 + r2 = ((v1-v0) x (v2-v0))/det.
//
// Precision: each triangle first goes through double with an a-posteriori error bound per entry
// (computeRecordDouble; computeIvms runs it on four triangles at once with AVX2 where the CPU has it,
// the same operations lane by lane, so the same bits). Where the bound proves that rounding the
// double value to float32 gives the same float as rounding the exact value, that float is stored:
// correctly rounded, with no double-rounding tie left open. The rest goes through the long double
// path below, unchanged: triangles with an entry the bound cannot place (0.16% of the dragon's, 28%
// of 2CylinderEngine's before the exactness test below, 0.08% and 16% with it: q' components
// computed as zero whose sums are not provably exact, entries at or next to a float32 tie), and any
// triangle with an entry near a representability threshold. So
// the stored bytes are the old ones wherever the old rounding was right, which on the dragon,
// bun_zipper and 2CylinderEngine is everywhere (same file hashes). The kappa bound comes from the
// double entries' magnitudes instead of the long double ones (a few 2^-53 apart, below the bound's
// float32 rounding; no stored bound changed on those meshes).
//
// The long double path (x87 80-bit, 64-bit significand). Why that is enough: the corners are
// float32 (24-bit significands), so every product in a cross product is exact in 64 bits and each cross-product component is a single rounding of its exact value (relative
// error 2^-64). The determinant and q' sums can cancel, by a factor of about D/h and D/s (distance
// over plane clearance, over triangle size); the re-origin stage keeps those near 1..100, and even at
// 1e7 the error stays around 1e-12 relative, far below float32's 2^-24. So the float32 result is the
// correctly rounded exact inverse except in rare double-rounding ties (at most 1 ulp off). Exact
// rationals (CGAL::Gmpq) would cost ~100x more for that last half ulp.
//
// Representability: an entry beyond float32's range, or one that underflows to zero/subnormal while
// mattering (bigger than 2^-24 of the record's largest entry), makes the triangle UNREPRESENTABLE:
// degenerate, zero record.
//
// Conditioning: error bound estimate = kappa_inf(M) * FLT_EPSILON with kappa_inf = ||M||_inf *
// ||M^-1||_inf, the usual first-order bound on the relative error of solving with a rounded M^-1.
// Above 1e-5 the triangle is flagged ILL_CONDITIONED (informative; it is still traced).
//
// The rounded values go straight into float arrays (records, error_bounds): the store is the
// rounding, so no compiler transformation can keep a wider intermediate in their place.
#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <functional>

#include <immintrin.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "stages/stages.h"
#include "large_buffer.h"
#include "vec3.h"

namespace ivm {
namespace {

using Real = long double;

constexpr double kIllConditioned = 1e-5;

using vec3::cross;


// The fast path: the same formulas in double, with an a-posteriori proof that each stored float is
// the correctly rounded exact value. Returns false (and writes nothing that counts) when any entry
// cannot be certified or any representability rule is near its threshold; the caller then uses the
// long double path, so the rules are decided there exactly as before.
//
// Error bounds (u = 2^-53; products of two float32 values are exact in double):
// - c = fl(p - q) with p, q exact: |c - C| <= u |C|, and c = 0 exactly when C = 0.
// - det = (t0 + t1) + t2 with t_j = fl(v0_j c_j): |det - D| <= gamma_4 sum |v0_j C_j|, bounded here by
//   5u S with S = sum |t_j| (margin over gamma_4 (1 + u) / (1 - u)); eps = 5u S / |det| is its relative
//   bound (the first-order form needs eps small: above 2^-20 the long double path takes over).
// - x = fl(c * fl(1/det)): relative error <= 3u + eps (plus second-order terms).
// - q = fl(s * fl(1/det)) with s = (c0 + c1) + c2: |s - Q| <= u A + 2u A (1 + u) <= 3.1u A with
//   A = sum |c|, so |q - Q/D| <= 3.1u A / |det| (1 + eps) + |q| (3u + eps).
// Each bound is doubled (E), which also covers the roundings of E itself and of x -/+ E. Rounding to
// nearest is monotone, so when float(x - E) and float(x + E) are the same float (bit for bit, so the
// sign of a zero counts), the exact value, inside [x - E, x + E], rounds to that float too.
bool certifiedFloat(double x, double e, float* out) {
    const float lo = static_cast<float>(x - e), hi = static_cast<float>(x + e);
    uint32_t lo_bits, hi_bits;
    std::memcpy(&lo_bits, &lo, 4);
    std::memcpy(&hi_bits, &hi, 4);
    *out = lo;
    return lo_bits == hi_bits;
}

// The rounding error of fl(a + b), exactly (Knuth's TwoSum): zero when the sum is exact.
double sumError(double a, double b, double sum) {
    const double b_virtual = sum - a;
    const double a_virtual = sum - b_virtual;
    return (a - a_virtual) + (b - b_virtual);
}

// Whether q'_k's sum s = (c0_k + c1_k) + c2_k is exact: each c_r,k = fl(p - q) exact (p, q the exact
// products) and both additions exact. Then a computed zero is the exact zero, and q = +-0 needs no
// bound (the long double path gives the same signed zero: the same exact values, the same rules).
bool qSumExact(const double (*v)[3], const double (*c)[3], int k) {
    const int k1 = (k + 1) % 3, k2 = (k + 2) % 3;
    for (int r = 0; r < 3; ++r) {
        const double* a = v[(r + 1) % 3];
        const double* b = v[(r + 2) % 3];
        if (sumError(a[k1] * b[k2], -(a[k2] * b[k1]), c[r][k]) != 0) return false;
    }
    const double s01 = c[0][k] + c[1][k];
    return sumError(c[0][k], c[1][k], s01) == 0 && sumError(s01, c[2][k], s01 + c[2][k]) == 0;
}

bool computeRecordDouble(const float* f0, const float* f1, const float* f2, uint32_t floats, float* record,
                         double* mag) {
    constexpr double u = 0x1p-53;
    const int width = floats == 12u ? 4 : 3;
    double v[3][3];
    for (int j = 0; j < 3; ++j) {
        v[0][j] = f0[j];
        v[1][j] = f1[j];
        v[2][j] = f2[j];
    }
    double c[3][3];
    cross(v[1], v[2], c[0]);
    cross(v[2], v[0], c[1]);
    cross(v[0], v[1], c[2]);
    const double t0 = v[0][0] * c[0][0], t1 = v[0][1] * c[0][1], t2 = v[0][2] * c[0][2];
    const double det = (t0 + t1) + t2;
    const double sum_abs = (std::fabs(t0) + std::fabs(t1)) + std::fabs(t2);
    const double eps = 5 * u * sum_abs / std::fabs(det);
    if (!(eps <= 0x1p-20)) return false;  // also det == 0 (eps infinite or NaN)
    const double inv = 1.0 / det;
    bool ok = true;
    for (int k = 0; k < 3; ++k) {
        for (int j = 0; j < 3; ++j) {
            const double x = c[k][j] * inv;
            ok &= certifiedFloat(x, 2 * (3 * u + eps) * std::fabs(x), &record[width * k + j]);
            mag[width * k + j] = std::fabs(x);
        }
        if (width == 4) {
            const double s = (c[0][k] + c[1][k]) + c[2][k];
            const double a = (std::fabs(c[0][k]) + std::fabs(c[1][k])) + std::fabs(c[2][k]);
            const double q = s * inv;
            double e = 2 * (3.1 * u * a * std::fabs(inv) * (1 + eps) + (3 * u + eps) * std::fabs(q));
            if (s == 0 && qSumExact(v, c, k)) e = 0;
            ok &= certifiedFloat(q, e, &record[4 * k + 3]);
            mag[4 * k + 3] = std::fabs(q);
        }
    }
    // Away from every representability threshold: entries normal and well below FLT_MAX, or exactly
    // zero (c = 0 exactly, so the long double path gives the same signed zero).
    for (uint32_t i = 0; i < floats; ++i) {
        const double m = mag[i];
        ok &= m <= 1e38 && (m >= static_cast<double>(FLT_MIN) * 2 || m == 0);
    }
    return ok;
}


#define IVM_AVX2 __attribute__((target("avx2"), always_inline)) inline
IVM_AVX2 __m256d mul(__m256d a, __m256d b) { return _mm256_mul_pd(a, b); }
IVM_AVX2 __m256d add(__m256d a, __m256d b) { return _mm256_add_pd(a, b); }
IVM_AVX2 __m256d sub(__m256d a, __m256d b) { return _mm256_sub_pd(a, b); }
IVM_AVX2 __m256d fabs(__m256d a) { return _mm256_andnot_pd(_mm256_set1_pd(-0.0), a); }

// One entry of four records: the certificate (as in certifiedFloat) and the range test of
// computeRecordDouble, lane by lane, anded into ok.
IVM_AVX2 void certifyEntry(__m256d x, __m256d e, __m256d* ok, float* out, double* mag) {
    const __m128 lo = _mm256_cvtpd_ps(sub(x, e)), hi = _mm256_cvtpd_ps(add(x, e));
    const __m128i same = _mm_cmpeq_epi32(_mm_castps_si128(lo), _mm_castps_si128(hi));
    __m256d good = _mm256_castsi256_pd(_mm256_cvtepi32_epi64(same));
    const __m256d m = fabs(x);
    const __m256d in_range = _mm256_and_pd(
        _mm256_cmp_pd(m, _mm256_set1_pd(1e38), _CMP_LE_OQ),
        _mm256_or_pd(_mm256_cmp_pd(m, _mm256_set1_pd(static_cast<double>(FLT_MIN) * 2), _CMP_GE_OQ),
                     _mm256_cmp_pd(m, _mm256_setzero_pd(), _CMP_EQ_OQ)));
    *ok = _mm256_and_pd(*ok, _mm256_and_pd(good, in_range));
    _mm_store_ps(out, lo);
    _mm256_store_pd(mag, m);
}

// sumError and qSumExact, lane by lane (the same operations); all ones where exact.
IVM_AVX2 __m256d sumError4(__m256d a, __m256d b, __m256d sum) {
    const __m256d b_virtual = sub(sum, a);
    const __m256d a_virtual = sub(sum, b_virtual);
    return add(sub(a, a_virtual), sub(b, b_virtual));
}

IVM_AVX2 __m256d qSumExact4(const __m256d (*v)[3], const __m256d (*c)[3], int k) {
    const int k1 = (k + 1) % 3, k2 = (k + 2) % 3;
    const __m256d zero = _mm256_setzero_pd(), sign = _mm256_set1_pd(-0.0);
    __m256d exact = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    for (int r = 0; r < 3; ++r) {
        const __m256d* a = v[(r + 1) % 3];
        const __m256d* b = v[(r + 2) % 3];
        const __m256d err = sumError4(mul(a[k1], b[k2]), _mm256_xor_pd(sign, mul(a[k2], b[k1])), c[r][k]);
        exact = _mm256_and_pd(exact, _mm256_cmp_pd(err, zero, _CMP_EQ_OQ));
    }
    const __m256d s01 = add(c[0][k], c[1][k]);
    exact = _mm256_and_pd(exact, _mm256_cmp_pd(sumError4(c[0][k], c[1][k], s01), zero, _CMP_EQ_OQ));
    return _mm256_and_pd(exact, _mm256_cmp_pd(sumError4(s01, c[2][k], add(s01, c[2][k])), zero, _CMP_EQ_OQ));
}

// computeRecordDouble for four triangles at once (AVX2, chosen at run time): the same operations in
// the same order, each an IEEE double operation rounded alike in a lane and in scalar code (no FMA,
// no contraction), so every lane's floats, magnitudes and error bound equal the scalar path's. Writes
// the four records and their error bounds; bit t of the result says whether triangle t is certified
// (a triangle that is not goes to computeRecord, whose double path then fails alike and falls back).
// The exactness test of a zero q' sum runs only in a batch with a zero sum (common on CAD meshes).
__attribute__((target("avx2"))) unsigned computeRecordsDouble4(const float* const* corners, uint32_t floats,
                                                                 float* const* records, float* error_bounds) {
    constexpr double u = 0x1p-53;
    const int width = floats == 12u ? 4 : 3;
    __m256d v[3][3];
    for (int k = 0; k < 3; ++k)
        for (int j = 0; j < 3; ++j)
            v[k][j] = _mm256_set_pd(corners[3 * 3 + k][j], corners[2 * 3 + k][j], corners[1 * 3 + k][j],
                                    corners[0 * 3 + k][j]);
    __m256d c[3][3];
    for (int k = 0; k < 3; ++k) {
        const __m256d* a = v[(k + 1) % 3];
        const __m256d* b = v[(k + 2) % 3];
        c[k][0] = sub(mul(a[1], b[2]), mul(a[2], b[1]));
        c[k][1] = sub(mul(a[2], b[0]), mul(a[0], b[2]));
        c[k][2] = sub(mul(a[0], b[1]), mul(a[1], b[0]));
    }
    const __m256d t0 = mul(v[0][0], c[0][0]), t1 = mul(v[0][1], c[0][1]), t2 = mul(v[0][2], c[0][2]);
    const __m256d det = add(add(t0, t1), t2);
    const __m256d sum_abs = add(add(fabs(t0), fabs(t1)), fabs(t2));
    const __m256d eps = _mm256_div_pd(mul(_mm256_set1_pd(5 * u), sum_abs), fabs(det));
    __m256d ok = _mm256_cmp_pd(eps, _mm256_set1_pd(0x1p-20), _CMP_LE_OQ);
    const __m256d inv = _mm256_div_pd(_mm256_set1_pd(1.0), det);
    const __m256d rel = add(_mm256_set1_pd(3 * u), eps);
    const __m256d two = _mm256_set1_pd(2.0);
    alignas(32) float out[12][4];
    alignas(32) double mag[12][4];
    const __m256d q_coef = _mm256_set1_pd(3.1 * u), one = _mm256_set1_pd(1.0);
    for (int k = 0; k < 3; ++k) {
        for (int j = 0; j < 3; ++j) {
            const __m256d x = mul(c[k][j], inv);
            certifyEntry(x, mul(mul(two, rel), fabs(x)), &ok, out[width * k + j], mag[width * k + j]);
        }
        if (width == 4) {
            const __m256d sum = add(add(c[0][k], c[1][k]), c[2][k]);
            const __m256d a = add(add(fabs(c[0][k]), fabs(c[1][k])), fabs(c[2][k]));
            const __m256d q = mul(sum, inv);
            __m256d e = mul(two, add(mul(mul(mul(q_coef, a), fabs(inv)), add(one, eps)), mul(rel, fabs(q))));
            const __m256d zero_sum = _mm256_cmp_pd(sum, _mm256_setzero_pd(), _CMP_EQ_OQ);
            if (_mm256_movemask_pd(zero_sum)) e = _mm256_andnot_pd(_mm256_and_pd(zero_sum, qSumExact4(v, c, k)), e);
            certifyEntry(q, e, &ok, out[4 * k + 3], mag[4 * k + 3]);
        }
    }
    // errorBound, lane by lane in the same order: (|v0_j| + |v1_j|) + |v2_j| and the rows' magnitudes.
    __m256d norm_m = _mm256_setzero_pd(), norm_inv = _mm256_setzero_pd();
    for (int j = 0; j < 3; ++j)
        norm_m = _mm256_max_pd(norm_m, add(add(fabs(v[0][j]), fabs(v[1][j])), fabs(v[2][j])));
    for (int k = 0; k < 3; ++k) {
        const __m256d row = add(add(_mm256_load_pd(mag[width * k]), _mm256_load_pd(mag[width * k + 1])),
                                _mm256_load_pd(mag[width * k + 2]));
        norm_inv = _mm256_max_pd(norm_inv, row);
    }
    const __m256d bound = mul(mul(norm_m, norm_inv), _mm256_set1_pd(FLT_EPSILON));
    alignas(16) float bounds[4];
    _mm_store_ps(bounds, _mm256_cvtpd_ps(_mm256_min_pd(bound, _mm256_set1_pd(FLT_MAX))));
    for (int t = 0; t < 4; ++t) {
        for (uint32_t i = 0; i < floats; ++i) records[t][i] = out[i][t];
        error_bounds[t] = bounds[t];
    }
    return static_cast<unsigned>(_mm256_movemask_pd(ok));
}

// kappa_inf(M) * FLT_EPSILON (see the header comment) from the entries' magnitudes.
float errorBound(const float* f0, const float* f1, const float* f2, int width, const double* mag) {
    double norm_m = 0, norm_inv = 0;
    for (int j = 0; j < 3; ++j)
        norm_m = std::max(norm_m, std::fabs(double(f0[j])) + std::fabs(double(f1[j])) + std::fabs(double(f2[j])));
    for (int k = 0; k < 3; ++k)
        norm_inv = std::max(norm_inv, mag[width * k] + mag[width * k + 1] + mag[width * k + 2]);
    const double bound = norm_m * norm_inv * FLT_EPSILON;
    return bound > FLT_MAX ? FLT_MAX : static_cast<float>(bound);
}

// The reference path: long double throughout (see the header comment). Used for every triangle the
// double path below cannot certify.
bool computeRecordLongDouble(const float* f0, const float* f1, const float* f2, uint32_t format, float* record,
                   float* error_bound) {
    const uint32_t floats = format == IVM_RECORD_IVM9 ? 9u : 12u;
    const int width = floats == 12u ? 4 : 3;
    *error_bound = 0.f;
    const auto reject = [&]() {
        std::fill(record, record + floats, 0.f);
        return false;
    };
    Real v[3][3];
    for (int j = 0; j < 3; ++j) {
        v[0][j] = f0[j];
        v[1][j] = f1[j];
        v[2][j] = f2[j];
    }
    Real c[3][3];  // c[k] = cross product giving row k before division
    cross(v[1], v[2], c[0]);
    cross(v[2], v[0], c[1]);
    cross(v[0], v[1], c[2]);
    const Real det = v[0][0] * c[0][0] + v[0][1] * c[0][1] + v[0][2] * c[0][2];
    // Finite float32 inputs give a finite det; zero is excluded by the exact check, but a det that
    // rounds to zero in 64 bits (never seen) is refused rather than divided by.
    if (det == 0) return reject();
    // One division; each entry then has two roundings in 64 bits (2^-63), still far below float32's.
    const Real inv = 1.0L / det;
    // Each entry is rounded once to float32 by the store into `record`. The largest magnitude, kept in
    // double, decides whether a flushed-to-zero or subnormal entry matters.
    double mag[12];
    double largest = 0;
    for (int k = 0; k < 3; ++k) {
        for (int j = 0; j < 3; ++j) {
            const Real x = c[k][j] * inv;
            record[width * k + j] = static_cast<float>(x);
            mag[width * k + j] = std::fabs(static_cast<double>(x));
        }
        if (width == 4) {
            // q'_k from the sum of the three cross products (one rounding), not from rounded rows.
            const Real q = (c[0][k] + c[1][k] + c[2][k]) * inv;
            record[4 * k + 3] = static_cast<float>(q);
            mag[4 * k + 3] = std::fabs(static_cast<double>(q));
        }
    }
    for (uint32_t i = 0; i < floats; ++i) largest = std::max(largest, mag[i]);
    if (!(largest <= static_cast<double>(FLT_MAX))) return reject();  // overflow (or NaN)
    for (uint32_t i = 0; i < floats; ++i) {
        if (!std::isfinite(record[i])) return reject();  // rounded up past FLT_MAX
        // An entry that matters (above 2^-24 of the largest) but lands below FLT_MIN loses digits.
        if (std::fabs(record[i]) < FLT_MIN && mag[i] != 0 && mag[i] > largest * (0.5 * FLT_EPSILON)) return reject();
    }
    *error_bound = errorBound(f0, f1, f2, width, mag);
    return true;
}

}  // namespace

bool computeRecord(const float* f0, const float* f1, const float* f2, uint32_t format, float* record,
                   float* error_bound) {
    const uint32_t floats = format == IVM_RECORD_IVM9 ? 9u : 12u;
    double mag[12];
    if (computeRecordDouble(f0, f1, f2, floats, record, mag)) {
        *error_bound = errorBound(f0, f1, f2, floats == 12u ? 4 : 3, mag);
        return true;
    }
    return computeRecordLongDouble(f0, f1, f2, format, record, error_bound);
}

void computeIvms(PreparedMesh* out, ConvertStats* stats) {
    const size_t n = out->triangleCount();
    const uint32_t floats = out->recordFloats();
    assignLarge(&out->records, floats * n, 0.f);
    assignLarge(&out->error_bounds, n, 0.f);
    const bool avx2 = __builtin_cpu_supports("avx2");
    const auto corner = [&](size_t i, int k) { return &out->positions[3ull * out->indices[3 * i + k]]; };
    const auto finish = [&](size_t i, bool ok) {
        uint8_t& flags = out->triangle_flags[i];
        if (!ok) {
            flags |= IVM_TRI_DEGENERATE | IVM_TRI_UNREPRESENTABLE;
            std::fill(&out->records[floats * i], &out->records[floats * (i + 1)], 0.f);
            out->error_bounds[i] = 0.f;
        } else if (out->error_bounds[i] > kIllConditioned) {
            flags |= IVM_TRI_ILL_CONDITIONED;
        }
    };
    const auto one = [&](size_t i) {
        finish(i, computeRecord(corner(i, 0), corner(i, 1), corner(i, 2), out->record_format, &out->records[floats * i],
                                &out->error_bounds[i]));
    };
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const tbb::blocked_range<size_t>& r) {
        // Non-degenerate triangles in groups of four through the AVX2 path (same results as one at a
        // time); what it cannot certify, and the last few, one at a time.
        size_t group[4];
        int filled = 0;
        for (size_t i = r.begin(); i < r.end(); ++i) {
            if (out->triangle_flags[i] & IVM_TRI_DEGENERATE) continue;
            if (!avx2) {
                one(i);
                continue;
            }
            group[filled++] = i;
            if (filled < 4) continue;
            filled = 0;
            const float* corners[12];
            float* records[4];
            float bounds[4];
            for (int t = 0; t < 4; ++t) {
                for (int k = 0; k < 3; ++k) corners[3 * t + k] = corner(group[t], k);
                records[t] = &out->records[floats * group[t]];
            }
            const unsigned certified = computeRecordsDouble4(corners, floats, records, bounds);
            for (int t = 0; t < 4; ++t) {
                if (certified >> t & 1) {
                    out->error_bounds[group[t]] = bounds[t];
                    finish(group[t], true);
                } else {
                    one(group[t]);
                }
            }
        }
        for (int t = 0; t < filled; ++t) one(group[t]);
    });

    // Statistics over the non-degenerate triangles. Each (bound, source triangle) is packed in one
    // uint64: a non-negative float's bits order like its value, and the inverted source index makes
    // "larger key" mean "worse bound, then smaller source index", so the order is total and unique.
    // Built by all threads in file order: each chunk counts its keys, a prefix sum gives where they
    // go (the serial loop over every triangle was most of this stage's time outside parallel loops).
    constexpr size_t kChunk = 16384;
    const size_t chunks = (n + kChunk - 1) / kChunk;
    std::vector<size_t> chunk_first(chunks + 1, 0), chunk_ill(chunks, 0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, chunks, 1), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t c = r.begin(); c < r.end(); ++c) {
            size_t count = 0, ill = 0;
            for (size_t i = c * kChunk; i < std::min(n, (c + 1) * kChunk); ++i) {
                const uint8_t f = out->triangle_flags[i];
                count += (f & IVM_TRI_DEGENERATE) == 0;
                ill += (f & (IVM_TRI_DEGENERATE | IVM_TRI_ILL_CONDITIONED)) == IVM_TRI_ILL_CONDITIONED;
            }
            chunk_first[c + 1] = count;
            chunk_ill[c] = ill;
        }
    });
    stats->ill_conditioned = 0;
    for (size_t c = 0; c < chunks; ++c) {
        chunk_first[c + 1] += chunk_first[c];
        stats->ill_conditioned += chunk_ill[c];
    }
    std::vector<uint64_t> keys;
    resizeLarge(&keys, chunk_first[chunks]);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, chunks, 1), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t c = r.begin(); c < r.end(); ++c) {
            size_t at = chunk_first[c];
            for (size_t i = c * kChunk; i < std::min(n, (c + 1) * kChunk); ++i) {
                if (out->triangle_flags[i] & IVM_TRI_DEGENERATE) continue;
                uint32_t bits;
                std::memcpy(&bits, &out->error_bounds[i], 4);
                keys[at++] = uint64_t{bits} << 32 | (0xFFFFFFFFu - out->source_triangles[i]);
            }
        }
    });
    stats->error_bound_max = 0;
    stats->error_bound_p99 = 0;
    stats->worst_triangles.clear();
    if (keys.empty()) return;
    const auto bound = [](uint64_t key) {
        const uint32_t bits = static_cast<uint32_t>(key >> 32);
        float f;
        std::memcpy(&f, &bits, 4);
        return static_cast<double>(f);
    };
    const size_t worst = std::min<size_t>(10, keys.size());
    std::partial_sort(keys.begin(), keys.begin() + worst, keys.end(), std::greater<uint64_t>());
    stats->error_bound_max = bound(keys[0]);
    for (size_t i = 0; i < worst; ++i)
        stats->worst_triangles.emplace_back(0xFFFFFFFFu - static_cast<uint32_t>(keys[i]), bound(keys[i]));
    // p99 by nearest rank: the ceil(0.99 n)-th smallest bound, i.e. index n - ceil(0.99 n) from the top.
    const size_t rank = keys.size() - (99 * keys.size() + 99) / 100;
    std::nth_element(keys.begin(), keys.begin() + rank, keys.end(), std::greater<uint64_t>());
    stats->error_bound_p99 = bound(keys[rank]);
}

}  // namespace ivm
