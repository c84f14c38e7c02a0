// IVM stage: the inverse vertex matrix of every non-degenerate triangle, from the stored float32
// local coordinates, rounded once to float32.
//
// With M = [v0 v1 v2] (columns), the rows of M^-1 are r0 = (v1 x v2)/det, r1 = (v2 x v0)/det,
// r2 = (v0 x v1)/det with det = v0 . (v1 x v2), and q' = r0 + r1 + r2 = ((v1-v0) x (v2-v0))/det.
//
// Precision: everything is computed in long double (x87 80-bit, 64-bit significand). Why that is
// enough: the corners are float32 (24-bit significands), so every product in a cross product is exact
// in 64 bits and each cross-product component is a single rounding of its exact value (relative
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

}  // namespace

bool computeRecord(const float* f0, const float* f1, const float* f2, uint32_t format, float* record,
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
    // kappa_inf(M) = max row sum of |M| times max row sum of |M^-1|; M's rows are (v0_j, v1_j, v2_j).
    double norm_m = 0, norm_inv = 0;
    for (int j = 0; j < 3; ++j)
        norm_m = std::max(norm_m, std::fabs(double(f0[j])) + std::fabs(double(f1[j])) + std::fabs(double(f2[j])));
    for (int k = 0; k < 3; ++k)
        norm_inv = std::max(norm_inv, mag[width * k] + mag[width * k + 1] + mag[width * k + 2]);
    const double bound = norm_m * norm_inv * FLT_EPSILON;
    *error_bound = bound > FLT_MAX ? FLT_MAX : static_cast<float>(bound);
    return true;
}

void computeIvms(PreparedMesh* out, ConvertStats* stats) {
    const size_t n = out->triangleCount();
    const uint32_t floats = out->recordFloats();
    assignLarge(&out->records, floats * n, 0.f);
    assignLarge(&out->error_bounds, n, 0.f);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i) {
            uint8_t& flags = out->triangle_flags[i];
            if (flags & IVM_TRI_DEGENERATE) continue;
            const uint32_t* v = &out->indices[3 * i];
            float* record = &out->records[floats * i];
            if (!computeRecord(&out->positions[3ull * v[0]], &out->positions[3ull * v[1]], &out->positions[3ull * v[2]],
                               out->record_format, record, &out->error_bounds[i])) {
                flags |= IVM_TRI_DEGENERATE | IVM_TRI_UNREPRESENTABLE;
                std::fill(record, record + floats, 0.f);
                out->error_bounds[i] = 0.f;
                continue;
            }
            if (out->error_bounds[i] > kIllConditioned) flags |= IVM_TRI_ILL_CONDITIONED;
        }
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
