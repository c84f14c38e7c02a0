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
// occlusion vanishes. Fewer than 4 samples, or a half without variance in d: beta = 1. When the
// samples carry pilot pairs (environment maps, see BetaPilot), beta comes from those instead.
#pragma once

#include <vector>

#include "math.h"

namespace ivm::scene {

enum class Estimator { kImportance, kCorrelated, kCombined };
const char* estimatorName(Estimator e);

// Pilot pairs for beta that are not among the samples it multiplies: (a, b) = (f/p, g/p) of extra
// directions independent of the light samples (renderer.cpp: a table drawn once per render, read
// from an offset of the pixel's own, also under dependent sampling), without a shadow ray. beta = Cov(a, b) / Var(b) is then the unoccluded optimum, estimated from many pairs;
// being independent of the light samples given the shading points, it leaves the estimate unbiased.
struct BetaPilot {
    Vec3 sa, sb, sab, sbb;
    size_t n = 0;
    void add(Vec3 a, Vec3 b) {
        sa += a;
        sb += b;
        sab += a * b;
        sbb += b * b;
        ++n;
    }
};

// The samples of one pixel for one kind of light.
struct LightSamples {
    std::vector<Vec3> h, d;
    BetaPilot pilot;  // empty: beta from the samples themselves, cross-fitted
    void add(Vec3 hi, Vec3 di) {
        h.push_back(hi);
        d.push_back(di);
    }
    void clear() {
        h.clear();
        d.clear();
        pilot = BetaPilot{};
    }
};

// The estimate of the pixel's direct illumination from those samples divided by `pixel_samples`
// (the number of pixel samples, of which some may have drawn no light sample: they count as zero).
Vec3 estimate(const LightSamples& s, Estimator e, size_t pixel_samples);

}  // namespace ivm::scene
