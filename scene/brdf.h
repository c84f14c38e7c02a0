// The specular lobe of glTF 2.0's metallic-roughness BRDF (the specification's appendix B): a
// Trowbridge-Reitz (GGX) microfacet distribution with alpha = roughness^2, the height-correlated
// Smith visibility term, and Schlick's Fresnel approximation. A metal's f0 is its base colour, so
//   f(v, l) = F(v.h) * D(n.h) * V(n.l, n.v),  h = unit(v + l),
//   D = alpha^2 / (pi ((n.h)^2 (alpha^2 - 1) + 1)^2),
//   V = 1/2 / (n.l sqrt((n.v)^2 (1 - alpha^2) + alpha^2) + n.v sqrt((n.l)^2 (1 - alpha^2) + alpha^2)),
//   F = f0 + (1 - f0) (1 - v.h)^5.
// Sampling draws the microfacet normal from the distribution of normals visible from v (Heitz 2018,
// "Sampling the GGX distribution of visible normals") and reflects v about it, so a sample's weight
// f cos / pdf is F * G2 / G1(v) <= 1: no sample can carry more energy than it was given.
// All vectors are unit, in world space, v and l pointing away from the surface.
#pragma once

#include <algorithm>
#include <cmath>

#include "math.h"

namespace ivm::scene::ggx {

// The spec's alpha, kept above 1e-6 so that D stays finite for roughness 0 (the renderer draws
// that as a mirror anyway, Material::kMirrorRoughness).
inline double alphaOf(double roughness) { return std::max(1e-6, roughness * roughness); }

inline double distribution(double n_dot_h, double alpha) {
    if (n_dot_h <= 0) return 0;
    const double a2 = alpha * alpha, k = n_dot_h * n_dot_h * (a2 - 1) + 1;
    return a2 / (kPi * k * k);
}

// Smith's masking of one direction (the separable G1 the visible-normal density is made of).
inline double smithG1(double n_dot_w, double alpha) {
    if (n_dot_w <= 0) return 0;
    const double a2 = alpha * alpha;
    return 2 * n_dot_w / (n_dot_w + std::sqrt(a2 + (1 - a2) * n_dot_w * n_dot_w));
}

// The height-correlated G2 / (4 n.l n.v) of the spec.
inline double visibility(double n_dot_l, double n_dot_v, double alpha) {
    if (n_dot_l <= 0 || n_dot_v <= 0) return 0;
    const double a2 = alpha * alpha;
    const double gv = n_dot_l * std::sqrt(n_dot_v * n_dot_v * (1 - a2) + a2);
    const double gl = n_dot_v * std::sqrt(n_dot_l * n_dot_l * (1 - a2) + a2);
    return 0.5 / (gv + gl);
}

inline Vec3 schlick(Vec3 f0, double v_dot_h) {
    const double m = std::clamp(1 - v_dot_h, 0.0, 1.0), m5 = (m * m) * (m * m) * m;
    return f0 + (Vec3{1, 1, 1} - f0) * m5;
}

// f(v, l), without the cosine; zero when either direction is below the surface.
inline Vec3 evaluate(Vec3 n, Vec3 v, Vec3 l, Vec3 f0, double alpha) {
    const double n_dot_l = dot(n, l), n_dot_v = dot(n, v);
    if (n_dot_l <= 0 || n_dot_v <= 0) return {};
    const Vec3 h = normalized(v + l);
    return schlick(f0, dot(v, h)) * (distribution(dot(n, h), alpha) * visibility(n_dot_l, n_dot_v, alpha));
}

// The density (solid angle) of sampleDirection returning l: D_v(h) / (4 v.h) = G1(v) D(h) / (4 n.v).
// Defined over the whole sphere (a reflected direction may fall below the surface; its f is zero),
// so it integrates to 1 there.
inline double pdf(Vec3 n, Vec3 v, Vec3 l, double alpha) {
    const double n_dot_v = dot(n, v);
    if (n_dot_v <= 0) return 0;
    const Vec3 sum = v + l;
    if (!(length(sum) > 0)) return 0;
    const Vec3 h = normalized(sum);
    return smithG1(n_dot_v, alpha) * distribution(dot(n, h), alpha) / (4 * n_dot_v);
}

// A direction l reflected about a visible microfacet normal drawn with (u1, u2) in [0, 1)^2; n.v > 0.
inline Vec3 sampleDirection(Vec3 n, Vec3 v, double alpha, double u1, double u2) {
    Vec3 t, b;
    basisAround(n, &t, &b);
    const Vec3 vl{dot(v, t), dot(v, b), dot(v, n)};
    // The view direction in the frame where the distribution is the unit hemisphere.
    const Vec3 vh = normalized({alpha * vl.x, alpha * vl.y, vl.z});
    const double lensq = vh.x * vh.x + vh.y * vh.y;
    const Vec3 t1 = lensq > 0 ? Vec3{-vh.y, vh.x, 0} * (1 / std::sqrt(lensq)) : Vec3{1, 0, 0};
    const Vec3 t2 = cross(vh, t1);
    // A uniform disk point, its second coordinate squeezed onto the part of the disk the projected
    // hemisphere seen from vh covers.
    const double r = std::sqrt(u1), phi = 2 * kPi * u2;
    const double p1 = r * std::cos(phi), s = 0.5 * (1 + vh.z);
    const double p2 = (1 - s) * std::sqrt(std::max(0.0, 1 - p1 * p1)) + s * (r * std::sin(phi));
    const Vec3 nh = t1 * p1 + t2 * p2 + vh * std::sqrt(std::max(0.0, 1 - p1 * p1 - p2 * p2));
    const Vec3 hl = normalized({alpha * nh.x, alpha * nh.y, std::max(0.0, nh.z)});
    const Vec3 h = normalized(t * hl.x + b * hl.y + n * hl.z);
    return normalized(h * (2 * dot(v, h)) - v);
}

}  // namespace ivm::scene::ggx
