// An environment map: an equirectangular (latitude-longitude) radiance image around the scene, +y up.
// Direction d maps to column (atan2(d.x, -d.z) / 2pi + 1/2) * W and row acos(d.y) / pi * H; the
// radiance is constant over each texel (nearest texel), which makes the sampling density below exact.
//
// At load it is (1) turned into a sampling distribution proportional to texel luminance times texel
// solid angle (plus a small floor so every direction can be drawn), and (2) split into the analytic
// approximation the correlated estimator integrates exactly:
//   * bright texels (a sun: luminance above kBrightOverMedian times the map's median) keep their own
//     radiance above their row's other texels ("excess"), texel-exact: over a lat-long texel the
//     clamped cosine's integral is n . (integral of w dw), closed form, as long as the whole texel lies
//     above the horizon of n; a texel that may straddle the horizon is left out of the term for that n
//     (the sampled difference then carries it);
//   * the rest (bright texels replaced by their row's mean) projected onto real spherical harmonics of
//     bands l <= 2 (9 coefficients per channel), whose clamped-cosine integral is the irradiance
//     formula of Ramamoorthi & Hanrahan 2001.
// Band-2 SH alone cannot represent a sun: it smears it over the sky, where the sampling density is
// small, so g/p there is large and the correlated estimator's difference becomes heavy-tailed.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "exr.h"
#include "math.h"

namespace ivm::scene {

class Environment {
public:
    // From linear RGB radiance (already scaled by the scene's intensity). The image must be non-empty.
    explicit Environment(FloatImage image);

    Vec3 radiance(Vec3 dir) const;  // dir unit
    // A direction with density pdf (per steradian) from two uniform numbers.
    Vec3 sample(double u1, double u2, double* pdf) const;
    double pdf(Vec3 dir) const;

    // The spherical-harmonic approximation of the radiance without the bright texels' excess, and
    // its exact clamped-cosine integral over the hemisphere around unit n.
    Vec3 shRadiance(Vec3 dir) const;
    Vec3 shIrradiance(Vec3 n) const;
    // The whole approximation seen from a surface with unit normal n (the bright term depends on n:
    // texels that may straddle its horizon are left out), and its exact integral
    // approxIrradiance(n) = integral of approxRadiance(w, n) max(0, n.w) dw.
    Vec3 approxRadiance(Vec3 dir, Vec3 n) const;
    Vec3 approxIrradiance(Vec3 n) const;
    size_t brightTexels() const { return bright_.size(); }
    // The parts of approxRadiance: the bright texel a direction falls in (-1: none), its excess, and
    // whether it counts for normal n (approxRadiance(dir, n) = shRadiance(dir) + that excess if so).
    int32_t brightTexelOf(Vec3 dir) const { return bright_of_texel_.empty() ? -1 : bright_of_texel_[texelOf(dir)]; }
    Vec3 brightExcess(int32_t k) const { return bright_[k].excess; }
    bool brightCountsFor(int32_t k, Vec3 n) const { return brightCounts(bright_[k], n, coneSide(n)); }

    uint32_t width() const { return image_.width; }
    uint32_t height() const { return image_.height; }

    // The combined estimator's weight beta (estimator.h) for a surface with unit normal n, per
    // channel: Cov(f/p, g/p) / Var(g/p) of one map sample at a point that sees the whole map (the
    // unoccluded optimum), clamped to [0, 1]. Tabulated at load over a cube map of normals
    // (kBetaFace^2 bins per face, odd so that the axes are bin centres) from kBetaPilots map samples
    // of a fixed stream of their own: a deterministic function of n, independent of every light
    // sample of any render, so h - beta(n) d stays unbiased; and a lookup, no per-sample pilots.
    Vec3 combinedBeta(Vec3 n) const { return beta_[betaBin(n)]; }
    static constexpr uint32_t kBetaFace = 9;
    static constexpr uint32_t kBetaPilots = 4096;

    // A texel is bright above this many times the map's median luminance; at most kMaxBrightTexels
    // (the brightest) get the exact term, which bounds the cost of a normal near the sun's horizon.
    static constexpr double kBrightOverMedian = 8;
    static constexpr size_t kMaxBrightTexels = 4096;

private:
    size_t texelOf(Vec3 dir) const;
    void findBrightTexels();
    void tabulateBeta();
    static size_t betaBin(Vec3 n);
    double texelSolidAngle(uint32_t row) const;

    FloatImage image_;
    std::vector<double> row_cdf_;     // height + 1
    std::vector<double> column_cdf_;  // height * (width + 1), per row
    std::vector<double> texel_pdf_;   // per texel: probability / solid angle
    std::array<Vec3, 9> sh_{};        // L_lm, index l * l + l + m

    // The bright texels' term (see the top of this file).
    struct BrightTexel {
        Vec3 excess;         // radiance above the row's mean of the other texels
        Vec3 centre;         // direction of the texel centre
        double sin_reach;    // sin of a bound on the angle from centre to any point of the texel (> 1: never)
        Vec3 moment;         // integral of w dw over the texel
    };
    // Whether bright texel b counts for normal n: the whole texel is above n's horizon. One cone
    // around all bright texels decides for all of them at once where it can.
    bool brightCounts(const BrightTexel& b, Vec3 n, int cone) const;
    int coneSide(Vec3 n) const;  // +1 all above n's horizon, -1 all below, 0 undecided
    std::vector<BrightTexel> bright_;
    std::vector<int32_t> bright_of_texel_;  // texel -> index into bright_, -1; empty without bright texels
    Vec3 cone_axis_;
    double cone_sin_ = 2;                   // sin of the cone's half-angle; > 1: no cone
    std::array<Vec3, 3> bright_moment_{};   // per channel: sum of excess[k] * moment
    std::vector<Vec3> beta_;                // 6 * kBetaFace^2 bins
};

// Reads a Radiance .hdr (stb_image) or an uncompressed OpenEXR file (exr.h), decided from the bytes.
bool loadEnvironmentImage(const std::string& path, FloatImage* out, std::string* error);

// The nine real SH basis functions at unit d (the usual constants, e.g. Sloan, "Stupid SH tricks").
std::array<double, 9> shBasis(Vec3 d);

}  // namespace ivm::scene
