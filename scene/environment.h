// An environment map: an equirectangular (latitude-longitude) radiance image around the scene, +y up.
// Direction d maps to column (atan2(d.x, -d.z) / 2pi + 1/2) * W and row acos(d.y) / pi * H; the
// radiance is constant over each texel (nearest texel), which makes the sampling density below exact.
//
// At load it is (1) turned into a sampling distribution proportional to texel luminance times texel
// solid angle (plus a small floor so every direction can be drawn), and (2) projected onto real
// spherical harmonics of bands l <= 2 (9 coefficients per channel): the analytic approximation whose
// cosine-weighted integral (irradiance, Ramamoorthi & Hanrahan 2001) the correlated estimator uses.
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

    // The spherical-harmonic approximation of the radiance, and its exact clamped-cosine integral
    // over the hemisphere around unit n: integral of shRadiance(w) max(0, n.w) dw.
    Vec3 shRadiance(Vec3 dir) const;
    Vec3 shIrradiance(Vec3 n) const;

    uint32_t width() const { return image_.width; }
    uint32_t height() const { return image_.height; }

private:
    size_t texelOf(Vec3 dir) const;
    double texelSolidAngle(uint32_t row) const;

    FloatImage image_;
    std::vector<double> row_cdf_;     // height + 1
    std::vector<double> column_cdf_;  // height * (width + 1), per row
    std::vector<double> texel_pdf_;   // per texel: probability / solid angle
    std::array<Vec3, 9> sh_{};        // L_lm, index l * l + l + m
};

// Reads a Radiance .hdr (stb_image) or an uncompressed OpenEXR file (exr.h), decided from the bytes.
bool loadEnvironmentImage(const std::string& path, FloatImage* out, std::string* error);

// The nine real SH basis functions at unit d (the usual constants, e.g. Sloan, "Stupid SH tricks").
std::array<double, 9> shBasis(Vec3 d);

}  // namespace ivm::scene
