// Area and punctual lights (see lights.h).
#include "lights.h"

#include <algorithm>
#include <limits>

namespace ivm::scene {

double polygonIrradiance(Vec3 x, Vec3 n, const AreaTriangle& light) {
    if (!light.double_sided && dot(x - light.v[0], light.normal) <= 0) return 0;
    // Sutherland-Hodgman against the tangent plane: a triangle gives at most four corners.
    Vec3 clipped[4];
    int count = 0;
    for (int i = 0; i < 3; ++i) {
        const Vec3 a = light.v[i] - x, b = light.v[(i + 1) % 3] - x;
        const double da = dot(a, n), db = dot(b, n);
        if (da >= 0) clipped[count++] = a;
        if ((da >= 0) != (db >= 0)) clipped[count++] = a + (b - a) * (da / (da - db));
    }
    if (count < 3) return 0;
    double sum = 0;
    for (int i = 0; i < count; ++i) {
        const Vec3 a = normalized(clipped[i]), b = normalized(clipped[(i + 1) % count]);
        const Vec3 c = cross(a, b);
        const double s = length(c);
        if (!(s > 0)) continue;
        sum += std::atan2(s, dot(a, b)) * dot(n, c * (1.0 / s));
    }
    return 0.5 * std::fabs(sum);
}

AreaLights::AreaLights(const std::vector<AreaTriangle>& lights) : lights_(lights) {
    cdf_.assign(lights.size() + 1, 0.0);
    for (size_t i = 0; i < lights.size(); ++i)
        cdf_[i + 1] = cdf_[i] + lights[i].area * std::max(1e-12, luminance(lights[i].radiance));
    for (double& c : cdf_) c /= cdf_.back() > 0 ? cdf_.back() : 1.0;
}

size_t AreaLights::pick(double u, double* probability) const {
    size_t i = size_t(std::upper_bound(cdf_.begin(), cdf_.end(), u) - cdf_.begin());
    i = std::clamp<size_t>(i, 1, lights_.size()) - 1;
    *probability = cdf_[i + 1] - cdf_[i];
    return i;
}

namespace {
Vec3 pointOn(const AreaTriangle& t, double u1, double u2) {
    const double su = std::sqrt(u1);
    return t.v[0] * (1 - su) + t.v[1] * (su * (1 - u2)) + t.v[2] * (su * u2);
}
}  // namespace

AreaSample AreaLights::sample(Vec3 x, Vec3 n, double u_light, double u1, double u2) const {
    AreaSample s = sampleFromPoint(x, u_light, u1, u2);
    const double cos_x = dot(n, s.dir);
    s.contribution = cos_x > 0 ? s.contribution * cos_x : Vec3{};
    return s;
}

AreaSample AreaLights::sampleFromPoint(Vec3 x, double u_light, double u1, double u2) const {
    AreaSample s;
    double probability = 0;
    const AreaTriangle& t = lights_[pick(u_light, &probability)];
    const Vec3 to = pointOn(t, u1, u2) - x;
    const double r2 = dot(to, to);
    s.distance = std::sqrt(r2);
    s.dir = to * (1.0 / s.distance);
    double cos_l = -dot(t.normal, s.dir);
    if (t.double_sided) cos_l = std::fabs(cos_l);
    if (!(cos_l > 0) || !(r2 > 0) || !(probability > 0)) return s;
    s.contribution = t.radiance * (cos_l * t.area / (r2 * probability));
    return s;
}

Vec3 AreaLights::irradiance(Vec3 x, Vec3 n) const {
    Vec3 e;
    for (const AreaTriangle& t : lights_) e += t.radiance * polygonIrradiance(x, n, t);
    return e;
}

Vec3 punctualIntensity(const PunctualLight& l, Vec3 x, Vec3* to_light, double* distance) {
    if (l.type == PunctualLight::Type::kDirectional) {
        *to_light = -l.direction;
        *distance = std::numeric_limits<double>::infinity();
        return l.intensity;
    }
    const Vec3 to = l.position - x;
    *distance = length(to);
    *to_light = to * (1.0 / *distance);
    double scale = 1;
    // glTF's recommended range window: clamp(1 - (d / range)^4, 0, 1)^2 (KHR_lights_punctual README).
    if (l.range > 0) {
        const double q = *distance / l.range;
        const double w = std::clamp(1 - q * q * q * q, 0.0, 1.0);
        scale *= w * w;
    }
    if (l.type == PunctualLight::Type::kSpot) {
        const double cd = dot(l.direction, -*to_light);
        const double outer = std::cos(l.outer_cone), inner = std::cos(l.inner_cone);
        const double t = inner > outer ? std::clamp((cd - outer) / (inner - outer), 0.0, 1.0) : (cd >= outer ? 1.0 : 0.0);
        scale *= t * t;
    }
    return l.intensity * scale;
}

}  // namespace ivm::scene
