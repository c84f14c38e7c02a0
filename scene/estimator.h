// The seed's combined estimator of direct illumination, per pixel.
//
// Each light sample i of a pixel gives two numbers (per colour channel), both already multiplied by
// the path throughput and the diffuse BRDF:
//   h_i = V_i f_i / p_i            the importance-sampling term (V: visibility, f: unoccluded integrand)
//   d_i = g_i / p_i - G            the analytic approximation g sampled at the same point, minus its
//                                  exact integral G (so E[d_i] = 0)
// For a polygonal light g = f (G from Lambert's formula); for an environment map g is its
// approximation (band-2 SH plus its bright texels, environment.h) times the cosine (G its exact integral).
//   importance sampling:  mean(h)
//   correlated sampling:  mean(h - d)         (= G + mean(h - g): only the difference is sampled)
//   combined:             mean(h) - beta mean(d), beta = Cov(h, d) / Var(d)
// The combined estimator is the minimum-variance mix of the two (beta = 0 is importance sampling,
// beta = 1 correlated sampling). beta is clamped to [0, 1], so the result is always a convex mix of
// the two estimates: with a handful of samples an unclamped beta (say 5, from a sample that hit a
// bright spot the approximation misses) costs more than it saves (measured in docs/RENDERING.md).
//
// Unbiasedness. E[h_i - beta_i d_i] = E[h_i] whenever E[d_i | beta_i] = 0, i.e. whenever beta_i is a
// function of random numbers independent of the light sample u_i that d_i is drawn with (d_i's mean is
// zero for every shading point, and u_i is independent of the shading point, which the pixel's own
// path numbers decide). Where beta comes from:
//   * area light (pooledCorrection): from the pixel's neighbourhood, pooled. The pixel's samples are
//     kept as two halves (even and odd pixel-sample index), each reduced to its centred co-moments
//     (PixelMoments); beta is the pooled within-half regression slope sum Cov / sum Var over halves
//     that share no light sample with the half it multiplies:
//       - independent light samples: every pixel draws its own, so the halves of the 8 neighbours
//         (3 x 3 without the pixel) are independent of all its samples; one beta for both halves;
//       - dependent light samples: sample index s uses the same numbers u_s in every pixel, so a
//         neighbour's sample s is NOT independent of the pixel's sample s. Cross-fitting: the even
//         half uses the beta of the odd halves of the 3 x 3 (pixel included), and vice versa; the
//         odd samples use other u's than the even ones, in every pixel.
//     With independent samples pooling gives beta from 16x the samples of a pixel's half: it was the
//     noise of an 8-sample cross-fitted beta that put the combination above correlated sampling.
//     With dependent samples the neighbours add shading points but no new light sample numbers, so
//     beta stays about as noisy as one half's; it is shrunk the more towards the unoccluded optimum
//     1 (g = f: where nothing is occluded h - d is constant per pixel and the slope is exactly 1),
//     see kShrinkSamples. Any such beta keeps the estimate unbiased: it is still a function of the
//     other light samples only.
//   * environment map: beta is a function of the shading normal, tabulated with the map
//     (Environment::combinedBeta: the unoccluded optimum, from map samples of a stream of its own),
//     and applied per sample (LightSamples::beta_applied).
// Where nothing is occluded h = g/p for an area light, beta is 1 and the estimate is exactly G: the
// noise that is not due to occlusion vanishes.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "math.h"

namespace ivm::scene {

enum class Estimator { kImportance, kCorrelated, kCombined };
const char* estimatorName(Estimator e);

// The samples of one pixel for one kind of light.
struct LightSamples {
    std::vector<Vec3> h, d;
    std::vector<uint8_t> odd;  // per sample: the parity of its pixel-sample index (its half)
    bool beta_applied = false;
    // d already holds beta * d, with a beta that depends on the shading point only (an environment
    // map's Environment::combinedBeta): the combination is then mean(h - d). Kept by clear().
    void add(Vec3 hi, Vec3 di, uint32_t pixel_sample) {
        h.push_back(hi);
        d.push_back(di);
        odd.push_back(uint8_t(pixel_sample & 1));
    }
    void clear() {
        h.clear();
        d.clear();
        odd.clear();
    }
};

// The estimate of the pixel's direct illumination from its samples divided by `pixel_samples` (the
// number of pixel samples, of which some may have drawn no light sample: they count as zero), for
// importance and correlated sampling, and for the combination when s.beta_applied. (An area light's
// combination needs the neighbours: correlated estimate plus pooledCorrection.)
Vec3 estimate(const LightSamples& s, Estimator e, size_t pixel_samples);

// What the pooled beta needs of one half of a pixel's samples, per channel: its size, the sum of d,
// and the centred co-moments sum (d - mean d)^2 and sum (d - mean d)(m - mean m) of d with
// m = d - h, the part of the approximation the sample did not see (zero mean where nothing is
// occluded: for an area light, h - d is then constant per shading point). The slope is
// 1 - sum cov_dm / sum var_d, kept in this form so that float storage rounds the (small) distance
// from 1, not cov(h, d) itself: an unoccluded pixel stays Lambert's formula to double precision.
// Float: an image's worth is 80 bytes a pixel.
struct HalfMoments {
    float count = 0;
    std::array<float, 3> sum_d{}, var_d{}, cov_dm{};
};
struct PixelMoments {
    HalfMoments half[2];  // even, odd pixel-sample index
};
PixelMoments momentsOf(const LightSamples& s);

// The neighbourhood: (2 kPoolRadius + 1)^2 pixels.
constexpr int kPoolRadius = 1;
// The pooled slope b is shrunk to beta = 1 - w (1 - b), w = n / (n + kShrinkSamples), n the number of
// independent light samples behind b: a prior worth kShrinkSamples samples on the unoccluded optimum 1.
// Measured (bench_scenes, area light with occluders, 16 seeds; MSE of correlated sampling over the
// combination's): 8 -> 1.099 independent / 1.027 dependent, 16 -> 1.098 / 1.024, 32 -> 1.094 / 1.017;
// without shrinkage, 1.099 / 0.989 (dependent worse than correlated sampling).
constexpr double kShrinkSamples = 16;

// ((1 - beta_even) sum_even d + (1 - beta_odd) sum_odd d) / pixel_samples for pixel (x, y) of a
// row-major grid of moments: added to the correlated estimate mean(h - d) it gives the area light's
// combined estimate mean(h) - (beta_even sum_even d + beta_odd sum_odd d) / pixel_samples.
Vec3 pooledCorrection(const std::vector<PixelMoments>& grid, uint32_t width, uint32_t height, uint32_t x, uint32_t y,
                      bool dependent, size_t pixel_samples);

}  // namespace ivm::scene
