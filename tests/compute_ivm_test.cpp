// compute_ivm.cpp: the stored records against the exact rational inverse of the stored float32
// corners (GMP rationals, linked through CGAL). The claim in compute_ivm.cpp is "rounded once from
// the exact value, at most 1 ulp off in rare double-rounding ties"; this checks it entry by entry.
#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>
#include <cstring>
#include <random>

#include <gmp.h>

#include "stages/stages.h"

namespace {

class Q {
public:
    Q() { mpq_init(v); }
    explicit Q(double d) {
        mpq_init(v);
        mpq_set_d(v, d);  // exact: every double is a dyadic rational
    }
    ~Q() { mpq_clear(v); }
    Q(const Q&) = delete;
    Q& operator=(const Q&) = delete;
    mpq_t v;
};

// a*b - c*d, exactly.
void diffOfProducts(const Q& a, const Q& b, const Q& c, const Q& d, Q* out) {
    Q t;
    mpq_mul(out->v, a.v, b.v);
    mpq_mul(t.v, c.v, d.v);
    mpq_sub(out->v, out->v, t.v);
}

// |f - exact| in units of f's ulp (the spacing of floats at f's magnitude), as a double.
double ulpsOff(float f, const Q& exact) {
    Q qf(static_cast<double>(f)), diff;
    mpq_sub(diff.v, qf.v, exact.v);
    mpq_abs(diff.v, diff.v);
    const float next = std::nextafter(std::fabs(f), HUGE_VALF);
    Q ulp(static_cast<double>(next) - static_cast<double>(std::fabs(f)));
    Q ratio;
    mpq_div(ratio.v, diff.v, ulp.v);
    return mpq_get_d(ratio.v);
}

}  // namespace

TEST(ComputeIvm, RecordsAreTheExactInverseRoundedOnce) {
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<float> coord(-4.f, 4.f);
    size_t entries = 0, correctly_rounded = 0;
    double worst = 0;
    for (int trial = 0; trial < 400; ++trial) {
        float v[3][3];
        for (auto& p : v)
            for (float& x : p) x = coord(rng);
        if (trial % 4 == 0)  // a far-ish, small triangle: strong cancellation in q'
            for (auto& p : v) {
                p[0] = 3.f + p[0] * 1e-3f;
                p[1] = -2.f + p[1] * 1e-3f;
                p[2] = 1.f + p[2] * 1e-3f;
            }
        if (trial % 4 == 1)  // in a plane z = const: two q' components exactly zero (qSumExact)
            for (int k = 1; k < 3; ++k) v[k][2] = v[0][2];
        if (trial % 8 == 2)  // small integers: exact sums, and exact ties the double path refuses
            for (auto& p : v)
                for (float& x : p) x = std::round(x);
        float rec[12], bound;
        if (!ivm::computeRecord(v[0], v[1], v[2], IVM_RECORD_IVM12, rec, &bound)) continue;
        Q m[3][3];
        for (int k = 0; k < 3; ++k)
            for (int j = 0; j < 3; ++j) mpq_set_d(m[k][j].v, v[k][j]);
        // c[k] = v[k+1] x v[k+2] exactly; det = v0 . c0.
        Q c[3][3];
        for (int k = 0; k < 3; ++k) {
            const int a = (k + 1) % 3, b = (k + 2) % 3;
            diffOfProducts(m[a][1], m[b][2], m[a][2], m[b][1], &c[k][0]);
            diffOfProducts(m[a][2], m[b][0], m[a][0], m[b][2], &c[k][1]);
            diffOfProducts(m[a][0], m[b][1], m[a][1], m[b][0], &c[k][2]);
        }
        Q det, t;
        for (int j = 0; j < 3; ++j) {
            mpq_mul(t.v, m[0][j].v, c[0][j].v);
            mpq_add(det.v, det.v, t.v);
        }
        ASSERT_NE(mpq_sgn(det.v), 0);
        for (int k = 0; k < 3; ++k) {
            for (int j = 0; j < 3; ++j) {
                Q exact;
                mpq_div(exact.v, c[k][j].v, det.v);
                const double off = ulpsOff(rec[4 * k + j], exact);
                worst = std::max(worst, off);
                correctly_rounded += off <= 0.5;
                ++entries;
            }
            Q q;
            for (int r = 0; r < 3; ++r) mpq_add(q.v, q.v, c[r][k].v);
            mpq_div(q.v, q.v, det.v);
            const double off = ulpsOff(rec[4 * k + 3], q);
            worst = std::max(worst, off);
            correctly_rounded += off <= 0.5;
            ++entries;
        }
    }
    EXPECT_GT(entries, 4000u);
    EXPECT_LE(worst, 1.0);  // never more than one ulp from the exact value
    EXPECT_GE(static_cast<double>(correctly_rounded), 0.999 * static_cast<double>(entries));
    RecordProperty("entries", std::to_string(entries));
    RecordProperty("correctly_rounded", std::to_string(correctly_rounded));
    RecordProperty("worst_ulps", std::to_string(worst));
}

// computeIvms takes triangles four at a time through a vector path where the CPU has one; it must
// store exactly what computeRecord (one triangle, scalar) gives, bit for bit, for certified triangles
// and for the ones sent back to the long double path alike. The mesh mixes ordinary triangles,
// far-and-small ones (cancellation), planar and integer ones (q' components exactly zero: certified
// only when the sum is proved exact), ones with tiny coordinates (entries near float32's range, so the
// range test sends them back), zero-area ones (refused) and flagged-degenerate ones (skipped), in a
// count that is not a multiple of four.
TEST(ComputeIvm, BatchedStageMatchesOneTriangleAtATime) {
    for (const uint32_t format : {IVM_RECORD_IVM12, IVM_RECORD_IVM9}) {
        std::mt19937_64 rng(5);
        std::uniform_real_distribution<float> coord(-4.f, 4.f);
        ivm::PreparedMesh p;
        p.record_format = format;
        const size_t triangles = 1003;
        for (size_t t = 0; t < triangles; ++t) {
            float v[3][3];
            for (auto& c : v)
                for (float& x : c) x = coord(rng);
            for (auto& c : v)
                for (float& x : c) {
                    if (t % 5 == 1) x = 3.f + x * 1e-5f;  // far and small: strong cancellation
                    if (t % 7 == 2) x *= 1e-37f;          // entries near 1e37..1e38: overflow and range test
                    if (t % 11 == 3) x *= 1e37f;          // entries near 1e-38: subnormal and range test
                }
            if (t % 19 == 6)  // in a plane z = const: q' has two components exactly zero
                for (int k = 1; k < 3; ++k) v[k][2] = v[0][2];
            if (t % 23 == 7)  // small integer coordinates, as CAD meshes often have: exact sums
                for (auto& c : v)
                    for (float& x : c) x = std::round(x);
            if (t % 13 == 4)
                for (int j = 0; j < 3; ++j) v[2][j] = v[1][j];  // zero area: refused
            for (auto& c : v)
                for (float x : c) p.positions.push_back(x);
            for (uint32_t k = 0; k < 3; ++k) p.indices.push_back(static_cast<uint32_t>(3 * t + k));
            p.triangle_flags.push_back(t % 17 == 5 ? IVM_TRI_DEGENERATE : 0);
            p.source_triangles.push_back(static_cast<uint32_t>(t));
        }
        ivm::ConvertStats stats;
        ivm::computeIvms(&p, &stats);
        const uint32_t floats = p.recordFloats();
        size_t refused = 0, compared = 0;
        for (size_t t = 0; t < triangles; ++t) {
            if (t % 17 == 5) {
                EXPECT_EQ(p.triangle_flags[t], IVM_TRI_DEGENERATE);
                continue;
            }
            float rec[12], bound;
            const float* v = &p.positions[9 * t];
            const bool ok = ivm::computeRecord(v, v + 3, v + 6, format, rec, &bound);
            EXPECT_EQ((p.triangle_flags[t] & IVM_TRI_UNREPRESENTABLE) != 0, !ok) << t;
            refused += !ok;
            EXPECT_EQ(std::memcmp(rec, &p.records[floats * t], 4 * floats), 0) << "triangle " << t;
            EXPECT_EQ(std::memcmp(&bound, &p.error_bounds[t], 4), 0) << "triangle " << t;
            ++compared;
        }
        size_t zero_area = 0;
        for (size_t t = 0; t < triangles; ++t) zero_area += t % 13 == 4 && t % 17 != 5;
        EXPECT_GE(refused, zero_area);  // the zero-area ones, and some of the out-of-range ones
        EXPECT_GT(compared, 900u);
    }
}
