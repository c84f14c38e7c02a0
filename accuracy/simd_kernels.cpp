// The AVX2 kernels carry __attribute__((target("avx2"))) (the rest of the file, and the inline functions it
// shares with other files, stay baseline x86-64); they are only called after cpuHasAvx2().
// Every kernel evaluates the same expressions in the same order as its scalar variant (no FMA: the
// build has -ffp-contract=off and the intrinsics used are separate multiplies and adds), so results
// agree bit for bit.
#include "simd_kernels.h"

#include <immintrin.h>

#include <cmath>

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

template <int Floats>
IVM_AVX2 KernelResult avx2Ivm(const PairBatch& b) {
    KernelResult r;
    Tally tally = tallyStart();
    const std::vector<float>* rec = Floats == 12 ? b.ivm12 : b.ivm9;
    const int s = Floats == 12 ? 4 : 3;
    const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f);
    for (size_t i = 0; i < b.n; i += 8) {
        __m256 q0, q1, q2;
        if (Floats == 12) {
            q0 = ld(rec[3], i), q1 = ld(rec[7], i), q2 = ld(rec[11], i);
        } else {
            q0 = _mm256_add_ps(_mm256_add_ps(ld(rec[0], i), ld(rec[3], i)), ld(rec[6], i));
            q1 = _mm256_add_ps(_mm256_add_ps(ld(rec[1], i), ld(rec[4], i)), ld(rec[7], i));
            q2 = _mm256_add_ps(_mm256_add_ps(ld(rec[2], i), ld(rec[5], i)), ld(rec[8], i));
        }
        const __m256 ox = ld(b.lo[0], i), oy = ld(b.lo[1], i), oz = ld(b.lo[2], i);
        const __m256 dx = ld(b.ld[0], i), dy = ld(b.ld[1], i), dz = ld(b.ld[2], i);
        const __m256 qd = dot3v(q0, q1, q2, dx, dy, dz);
        const __m256 t = _mm256_div_ps(_mm256_sub_ps(one, dot3v(q0, q1, q2, ox, oy, oz)), qd);
        const __m256 px = _mm256_add_ps(ox, _mm256_mul_ps(t, dx));
        const __m256 py = _mm256_add_ps(oy, _mm256_mul_ps(t, dy));
        const __m256 pz = _mm256_add_ps(oz, _mm256_mul_ps(t, dz));
        const __m256 b0 = dot3v(ld(rec[0], i), ld(rec[1], i), ld(rec[2], i), px, py, pz);
        const __m256 b1 = dot3v(ld(rec[s], i), ld(rec[s + 1], i), ld(rec[s + 2], i), px, py, pz);
        const __m256 b2 = dot3v(ld(rec[2 * s], i), ld(rec[2 * s + 1], i), ld(rec[2 * s + 2], i), px, py, pz);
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
        if (intersectWatertight(&b.ivm12_aos[12 * i], true, b.wray[i], 0.0f, INFINITY, &h)) {
            ++r.hits;
            r.t_sum += h.t;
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

KernelResult scalarWbw(const PairBatch& b) {
    KernelResult r;
    TriangleInputs tri{};
    for (size_t i = 0; i < b.n; ++i) {
        for (int k = 0; k < 9; ++k) tri.world32[k] = b.corners[k][i];
        StudyRay ray;
        for (int k = 0; k < 3; ++k) {
            ray.o[k] = b.wo[k][i];
            ray.d[k] = b.wd[k][i];
        }
        const VariantHit h = woopBenthinWald(tri, ray);
        if (h.hit) {
            ++r.hits;
            r.t_sum += static_cast<float>(h.t);
        }
    }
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
    b.ivm12_aos.resize(12 * b.n);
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
        b.wray[i] = watertightRay(ray.o, ray.d, t.T, t.C, t.cluster_extent);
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
        {"woop_watertight", "scalar", scalarWbw},
        {"baldwin_weber", "scalar", scalarBw},
    };
    if (cpuHasAvx2()) {
        k.push_back({"ivm12_local", "avx2x8", avx2Ivm<12>});
        k.push_back({"ivm9_local", "avx2x8", avx2Ivm<9>});
        k.push_back({"moller_trumbore", "avx2x8", avx2Mt});
    }
    return k;
}

}  // namespace ivm::accuracy
