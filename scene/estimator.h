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
// beta = 1 correlated sampling); beta comes from the pixel's own samples and is clamped to [0, 1], so
// the result is always a convex mix of the two estimates: with a handful of samples per pixel an
// unclamped beta (say 5, from a sample that hit a bright spot the approximation misses) costs more
// than it saves (measured in docs/RENDERING.md). For an area light, to keep it unbiased the
// samples are split in two halves (even, odd) and each half's estimate uses the beta of the other
// half (cross-fitting: beta is then independent of the samples it multiplies). Where nothing is
// occluded h = g/p, so beta = 1 and the estimate is exactly G: the noise that is not due to
// occlusion vanishes. Fewer than 4 samples, or a half without variance in d: beta = 1. For an
// environment map beta is instead a function of the shading normal, tabulated with the map
// (Environment::combinedBeta: the unoccluded optimum, from map samples of a stream of its own), and
// applied per sample (LightSamples::beta_applied).
#pragma once

#include <vector>

#include "math.h"

namespace ivm::scene {

enum class Estimator { kImportance, kCorrelated, kCombined };
const char* estimatorName(Estimator e);

// The samples of one pixel for one kind of light.
struct LightSamples {
    std::vector<Vec3> h, d;
    bool beta_applied = false;
    // d already holds beta * d, with a beta that depends on the shading point only (an environment
    // map's Environment::combinedBeta): the combination is then mean(h - d). Otherwise beta comes
    // from the samples themselves, cross-fitted. Kept by clear().
    void add(Vec3 hi, Vec3 di) {
        h.push_back(hi);
        d.push_back(di);
    }
    void clear() {
        h.clear();
        d.clear();
    }
};

// The estimate of the pixel's direct illumination from those samples divided by `pixel_samples`
// (the number of pixel samples, of which some may have drawn no light sample: they count as zero).
Vec3 estimate(const LightSamples& s, Estimator e, size_t pixel_samples);

}  // namespace ivm::scene
