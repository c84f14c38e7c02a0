// Area lights (emissive triangles): the closed-form unoccluded irradiance (Lambert's polygon
// formula, after clipping the triangle to the hemisphere above the surface) and area sampling of a
// point on them. Punctual lights (KHR_lights_punctual): their radiant intensity towards a point.
#pragma once

#include <vector>

#include "math.h"
#include "scene.h"

namespace ivm::scene {

// Irradiance at x with unit normal n from a triangle of uniform radiance 1 on its emitting side:
// E = 1/2 * | sum_i acos(u_i . u_i+1) * n . unit(u_i x u_i+1) |, u_i unit vectors to the corners of
// the triangle clipped to {y : n.(y - x) >= 0}. Zero when x is behind a one-sided light.
double polygonIrradiance(Vec3 x, Vec3 n, const AreaTriangle& light);

// One light sample for the irradiance at x: a triangle chosen by power (area * luminance of the
// radiance), a point uniform on it. `contribution` is the unoccluded integrand over its density
// (radiance * cos_x * cos_light / r^2 / pdf), towards `dir` (unit) at distance `distance`.
struct AreaSample {
    Vec3 dir;
    double distance = 0;
    Vec3 contribution;  // zero when the point is below the horizon or behind the light
};

class AreaLights {
public:
    explicit AreaLights(const std::vector<AreaTriangle>& lights);
    bool empty() const { return lights_.empty(); }
    AreaSample sample(Vec3 x, Vec3 n, double u_light, double u1, double u2) const;
    // The closed-form sum over all lights of radiance * polygonIrradiance.
    Vec3 irradiance(Vec3 x, Vec3 n) const;
    // For a point in a medium (no cosine at x): radiance * cos_light / r^2 / pdf.
    AreaSample sampleFromPoint(Vec3 x, double u_light, double u1, double u2) const;

private:
    const std::vector<AreaTriangle>& lights_;
    std::vector<double> cdf_;  // lights_.size() + 1, normalised
    size_t pick(double u, double* probability) const;
};

// Radiant intensity of a punctual light towards x (direction from x to the light `to_light`, unit,
// distance `distance`; a directional light returns its irradiance, with distance infinite).
Vec3 punctualIntensity(const PunctualLight& light, Vec3 x, Vec3* to_light, double* distance);

}  // namespace ivm::scene
