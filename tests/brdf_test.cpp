// glTF's GGX specular lobe (scene/brdf.h): energy bound in a white furnace, the sampling density
// integrating to 1, agreement of its samples with the density, and reciprocity.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "brdf.h"

namespace ivm {
namespace {

using scene::Rng;
using scene::Vec3;
namespace ggx = scene::ggx;
constexpr double kPi = scene::kPi;

// Monte Carlo mean and its standard error.
struct Mean {
    double sum = 0, sum2 = 0;
    int n = 0;
    void add(double x) {
        sum += x;
        sum2 += x * x;
        ++n;
    }
    double mean() const { return sum / n; }
    double standardError() const { return std::sqrt(std::max(0.0, sum2 / n - mean() * mean()) / (n - 1)); }
};

Vec3 viewAt(double cos_theta) { return {std::sqrt(1 - cos_theta * cos_theta), 0, cos_theta}; }
Vec3 uniformSphere(Rng& rng) {
    const double z = 1 - 2 * rng.next(), phi = 2 * kPi * rng.next(), r = std::sqrt(std::max(0.0, 1 - z * z));
    return {r * std::cos(phi), r * std::sin(phi), z};
}

// A mean of N samples is within 5 standard errors of its expectation except with probability 6e-7
// (normal approximation; N = 2e5 makes the estimate of the error itself good to well under 1 %).
constexpr int kSamples = 200000;
constexpr double kSigmas = 5;
const Vec3 kNormal{0, 0, 1};

TEST(GgxBrdf, WhiteFurnaceAlbedoAtMostOneAndSamplesAgreeWithTheDensity) {
    const Vec3 white{1, 1, 1};  // F = 1: all the lobe can lose is what Smith masking takes
    for (double roughness : {0.3, 0.6, 1.0})
        for (double cos_v : {0.1, 0.5, 1.0}) {
            const double alpha = ggx::alphaOf(roughness);
            const Vec3 v = viewAt(cos_v);
            Rng rng(7, uint64_t(roughness * 100), uint64_t(cos_v * 100));
            Mean uniform, sampled;
            for (int i = 0; i < kSamples; ++i) {
                // Uniform over the sphere (density 1 / 4 pi): the integral of f cos.
                const Vec3 l = uniformSphere(rng);
                uniform.add(ggx::evaluate(kNormal, v, l, white, alpha).x * std::max(0.0, l.z) * 4 * kPi);
                // The same integral from the visible-normal sampler, weighted by f cos / pdf.
                const Vec3 s = ggx::sampleDirection(kNormal, v, alpha, rng.next(), rng.next());
                const double p = ggx::pdf(kNormal, v, s, alpha);
                sampled.add(s.z > 0 && p > 0 ? ggx::evaluate(kNormal, v, s, white, alpha).x * s.z / p : 0.0);
            }
            SCOPED_TRACE(testing::Message() << "roughness " << roughness << ", cos_v " << cos_v);
            EXPECT_LE(uniform.mean(), 1 + kSigmas * uniform.standardError()) << "a passive lobe reflects at most 1";
            EXPECT_LE(sampled.mean(), 1 + kSigmas * sampled.standardError());
            EXPECT_GT(sampled.mean(), 0.3) << "GGX loses well under 70 % to single-scattering masking";
            const double se = std::hypot(uniform.standardError(), sampled.standardError());
            EXPECT_NEAR(uniform.mean(), sampled.mean(), kSigmas * se) << "the sampler draws from pdf()";
        }
}

TEST(GgxBrdf, SamplingDensityIntegratesToOne) {
    for (double roughness : {0.3, 0.6, 1.0})
        for (double cos_v : {0.1, 0.5, 1.0}) {
            const double alpha = ggx::alphaOf(roughness);
            const Vec3 v = viewAt(cos_v);
            Rng rng(11, uint64_t(roughness * 100), uint64_t(cos_v * 100));
            Mean m;
            for (int i = 0; i < kSamples; ++i) m.add(ggx::pdf(kNormal, v, uniformSphere(rng), alpha) * 4 * kPi);
            EXPECT_NEAR(m.mean(), 1.0, kSigmas * m.standardError()) << "roughness " << roughness << ", cos_v " << cos_v;
        }
}

TEST(GgxBrdf, Reciprocal) {
    Rng rng(3, 0);
    const Vec3 f0{0.9, 0.6, 0.3};
    for (int i = 0; i < 10000; ++i) {
        Vec3 v = uniformSphere(rng), l = uniformSphere(rng);
        v.z = std::fabs(v.z);
        l.z = std::fabs(l.z);
        const double alpha = ggx::alphaOf(0.06 + 0.94 * rng.next());
        const Vec3 a = ggx::evaluate(kNormal, v, l, f0, alpha), b = ggx::evaluate(kNormal, l, v, f0, alpha);
        // f is symmetric in exact arithmetic; the two orders round differently in a few operations
        // (h = unit(v + l) is the same sum; visibility's two terms swap): 1e-12 relative is 4500 ulps.
        for (int k = 0; k < 3; ++k) EXPECT_NEAR(a[k], b[k], 1e-12 * std::max(1.0, std::fabs(a[k])));
    }
}

}  // namespace
}  // namespace ivm
