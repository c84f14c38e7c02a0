// Environment map lookup, importance sampling and the spherical-harmonic approximation (see .h).
#include "environment.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>

#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_HDR
#define STBI_NO_STDIO
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#include <stb/stb_image.h>
#pragma GCC diagnostic pop

namespace ivm::scene {

std::array<double, 9> shBasis(Vec3 d) {
    return {0.282094791773878,
            0.488602511902920 * d.y,
            0.488602511902920 * d.z,
            0.488602511902920 * d.x,
            1.092548430592079 * d.x * d.y,
            1.092548430592079 * d.y * d.z,
            0.315391565252520 * (3 * d.z * d.z - 1),
            1.092548430592079 * d.x * d.z,
            0.546274215296340 * (d.x * d.x - d.y * d.y)};
}

double Environment::texelSolidAngle(uint32_t row) const {
    const double t0 = kPi * row / image_.height, t1 = kPi * (row + 1) / image_.height;
    return 2 * kPi / image_.width * (std::cos(t0) - std::cos(t1));
}

Environment::Environment(FloatImage image) : image_(std::move(image)) {
    const uint32_t w = image_.width, h = image_.height;
    // Sampling weights: luminance times solid angle, with a floor of 1e-3 of the mean luminance so
    // that no direction has zero density (the estimator must be able to draw any lit direction).
    double mean = 0;
    for (size_t i = 0; i < size_t(w) * h; ++i)
        mean += std::max(0.0, luminance({image_.rgb[3 * i], image_.rgb[3 * i + 1], image_.rgb[3 * i + 2]}));
    mean /= double(w) * h;
    const double floor = mean > 0 ? 1e-3 * mean : 1.0;
    std::vector<double> weight(size_t(w) * h);
    for (uint32_t y = 0; y < h; ++y)
        for (uint32_t x = 0; x < w; ++x) {
            const size_t i = size_t(y) * w + x;
            const double lum = std::max(0.0, luminance({image_.rgb[3 * i], image_.rgb[3 * i + 1], image_.rgb[3 * i + 2]}));
            weight[i] = (lum + floor) * texelSolidAngle(y);
        }
    row_cdf_.assign(h + 1, 0.0);
    column_cdf_.assign(size_t(h) * (w + 1), 0.0);
    for (uint32_t y = 0; y < h; ++y) {
        double* c = &column_cdf_[size_t(y) * (w + 1)];
        for (uint32_t x = 0; x < w; ++x) c[x + 1] = c[x] + weight[size_t(y) * w + x];
        row_cdf_[y + 1] = row_cdf_[y] + c[w];
    }
    const double total = row_cdf_[h];
    texel_pdf_.resize(size_t(w) * h);
    for (uint32_t y = 0; y < h; ++y)
        for (uint32_t x = 0; x < w; ++x) texel_pdf_[size_t(y) * w + x] = weight[size_t(y) * w + x] / total / texelSolidAngle(y);

    findBrightTexels();
    // SH projection: each texel's radiance (a bright texel's row mean instead) times the basis at the
    // texel centre times its solid angle (midpoint quadrature). The estimator stays unbiased however
    // rough this is: it only needs the exact integral of the approximation it samples against, which
    // shIrradiance gives.
    for (uint32_t y = 0; y < h; ++y) {
        const double theta = kPi * (y + 0.5) / h;
        for (uint32_t x = 0; x < w; ++x) {
            const double phi = 2 * kPi * (x + 0.5) / w - kPi;
            const Vec3 d{std::sin(theta) * std::sin(phi), std::cos(theta), -std::sin(theta) * std::cos(phi)};
            const auto basis = shBasis(d);
            const size_t i = size_t(y) * w + x;
            Vec3 l{image_.rgb[3 * i], image_.rgb[3 * i + 1], image_.rgb[3 * i + 2]};
            if (!bright_of_texel_.empty() && bright_of_texel_[i] >= 0) l = l - bright_[bright_of_texel_[i]].excess;
            const double dw = texelSolidAngle(y);
            for (int k = 0; k < 9; ++k) sh_[k] += l * (basis[k] * dw);
        }
    }
    tabulateBeta();
}

void Environment::findBrightTexels() {
    const uint32_t w = image_.width, h = image_.height;
    const size_t count = size_t(w) * h;
    std::vector<double> lum(count);
    for (size_t i = 0; i < count; ++i) lum[i] = luminance({image_.rgb[3 * i], image_.rgb[3 * i + 1], image_.rgb[3 * i + 2]});
    std::vector<double> sorted = lum;
    std::nth_element(sorted.begin(), sorted.begin() + count / 2, sorted.end());
    const double threshold = kBrightOverMedian * sorted[count / 2];
    std::vector<size_t> bright;
    for (size_t i = 0; i < count; ++i)
        if (lum[i] > threshold && lum[i] > 0) bright.push_back(i);
    if (bright.empty()) return;
    if (bright.size() > kMaxBrightTexels) {
        // The brightest ones (ties by index, so the choice is deterministic).
        std::sort(bright.begin(), bright.end(), [&](size_t a, size_t b) { return lum[a] != lum[b] ? lum[a] > lum[b] : a < b; });
        bright.resize(kMaxBrightTexels);
        std::sort(bright.begin(), bright.end());
    }
    bright_of_texel_.assign(count, -1);
    for (size_t k = 0; k < bright.size(); ++k) bright_of_texel_[bright[k]] = int32_t(k);
    // Row means of the texels that are not bright: what the smooth part (SH) carries in their place.
    std::vector<Vec3> row_mean(h);
    for (uint32_t y = 0; y < h; ++y) {
        size_t n = 0;
        for (uint32_t x = 0; x < w; ++x) {
            const size_t i = size_t(y) * w + x;
            if (bright_of_texel_[i] >= 0) continue;
            row_mean[y] += Vec3{image_.rgb[3 * i], image_.rgb[3 * i + 1], image_.rgb[3 * i + 2]};
            ++n;
        }
        if (n) row_mean[y] = row_mean[y] * (1.0 / n);
    }
    const double dtheta = kPi / h, dphi = 2 * kPi / w;
    Vec3 axis;
    for (size_t i : bright) {
        const uint32_t y = uint32_t(i / w), x = uint32_t(i % w);
        const double t0 = dtheta * y, t1 = dtheta * (y + 1), p0 = dphi * x - kPi, p1 = dphi * (x + 1) - kPi;
        const double tc = dtheta * (y + 0.5), pc = dphi * (x + 0.5) - kPi;
        BrightTexel b;
        b.excess = Vec3{image_.rgb[3 * i], image_.rgb[3 * i + 1], image_.rgb[3 * i + 2]} - row_mean[y];
        b.centre = {std::sin(tc) * std::sin(pc), std::cos(tc), -std::sin(tc) * std::cos(pc)};
        // w = (sin t sin p, cos t, -sin t cos p), dw = sin t dt dp.
        const double a = 0.5 * ((t1 - std::sin(t1) * std::cos(t1)) - (t0 - std::sin(t0) * std::cos(t0)));  // int sin^2 t
        const double c = 0.5 * (std::sin(t1) * std::sin(t1) - std::sin(t0) * std::sin(t0));               // int sin t cos t
        b.moment = {a * (std::cos(p0) - std::cos(p1)), c * (p1 - p0), -a * (std::sin(p1) - std::sin(p0))};
        // From the centre, along the meridian (at most dtheta / 2), then along the latitude circle (at
        // most sin t * dphi / 2, longer than the great circle): a bound on the angle to any point.
        const double widest = (t0 <= kPi / 2 && t1 >= kPi / 2) ? 1.0 : std::max(std::sin(t0), std::sin(t1));
        const double reach = 0.5 * dtheta + 0.5 * widest * dphi;
        b.sin_reach = reach < kPi / 2 ? std::sin(reach) : 2.0;
        bright_.push_back(b);
        axis += b.centre;
        for (int k = 0; k < 3; ++k) bright_moment_[k] += b.moment * b.excess[k];
    }
    if (length(axis) > 0) {
        cone_axis_ = normalized(axis);
        double half = 0;
        for (const BrightTexel& b : bright_)
            half = std::max(half, std::acos(std::clamp(dot(cone_axis_, b.centre), -1.0, 1.0)) + std::asin(std::min(1.0, b.sin_reach)));
        // A margin of 1e-9 rad covers the rounding of the angles above.
        if (half + 1e-9 < kPi / 2) cone_sin_ = std::sin(half + 1e-9);
    }
}

size_t Environment::betaBin(Vec3 n) {
    // Cube-map face by the major axis, then the other two coordinates over the major one in [-1, 1].
    const double a[3] = {std::fabs(n.x), std::fabs(n.y), std::fabs(n.z)};
    const int major = a[0] >= a[1] && a[0] >= a[2] ? 0 : a[1] >= a[2] ? 1 : 2;
    const int face = 2 * major + (n[major] < 0 ? 1 : 0);
    const double inv = a[major] > 0 ? 1.0 / a[major] : 0.0;
    const double u = n[(major + 1) % 3] * inv, v = n[(major + 2) % 3] * inv;
    const auto cell = [](double c) { return std::min(kBetaFace - 1, uint32_t(std::max(0.0, (c + 1) * 0.5 * kBetaFace))); };
    return (size_t(face) * kBetaFace + cell(u)) * kBetaFace + cell(v);
}

void Environment::tabulateBeta() {
    struct Pilot {
        Vec3 dir, f, sh, excess;  // radiance, SH value and bright excess, each over the density
        int32_t bright = -1;
    };
    std::vector<Pilot> pilots;
    pilots.reserve(kBetaPilots);
    for (uint32_t k = 0; k < kBetaPilots; ++k) {
        Rng r(0x62657461, k);  // "beta": a stream of its own, the same for every render
        const double u1 = r.next(), u2 = r.next();
        double p = 0;
        Pilot e;
        e.dir = sample(u1, u2, &p);
        if (p > 0) {
            e.f = radiance(e.dir) * (1.0 / p);
            e.sh = shRadiance(e.dir) * (1.0 / p);
            e.bright = brightTexelOf(e.dir);
            if (e.bright >= 0) e.excess = bright_[e.bright].excess * (1.0 / p);
        }
        pilots.push_back(e);
    }
    beta_.assign(6 * size_t(kBetaFace) * kBetaFace, Vec3{1, 1, 1});
    for (int face = 0; face < 6; ++face)
        for (uint32_t i = 0; i < kBetaFace; ++i)
            for (uint32_t j = 0; j < kBetaFace; ++j) {
                const int major = face / 2;
                Vec3 n;
                n[major] = face % 2 ? -1.0 : 1.0;
                n[(major + 1) % 3] = (i + 0.5) * 2.0 / kBetaFace - 1;
                n[(major + 2) % 3] = (j + 0.5) * 2.0 / kBetaFace - 1;
                n = normalized(n);
                const int cone = coneSide(n);
                Vec3 sa, sb, sab, sbb;
                for (const Pilot& e : pilots) {
                    const double c = dot(n, e.dir);
                    if (!(c > 0)) continue;  // a (0, 0) pair: counts in the means below
                    const Vec3 a = e.f * c;
                    Vec3 b = e.sh * c;
                    if (e.bright >= 0 && brightCounts(bright_[e.bright], n, cone)) b += e.excess * c;
                    sa += a;
                    sb += b;
                    sab += a * b;
                    sbb += b * b;
                }
                Vec3& beta = beta_[(size_t(face) * kBetaFace + i) * kBetaFace + j];
                const double inv = 1.0 / kBetaPilots;
                for (int k = 0; k < 3; ++k) {
                    const double ma = sa[k] * inv, mb = sb[k] * inv;
                    const double cov = sab[k] * inv - ma * mb, var = sbb[k] * inv - mb * mb;
                    if (var > 1e-12 * sbb[k] * inv && var > 0) beta[k] = std::clamp(cov / var, 0.0, 1.0);
                }
            }
}

int Environment::coneSide(Vec3 n) const {
    if (cone_sin_ > 1) return 0;
    const double c = dot(n, cone_axis_);
    return c > cone_sin_ ? 1 : c < -cone_sin_ ? -1 : 0;
}

bool Environment::brightCounts(const BrightTexel& b, Vec3 n, int cone) const {
    return cone > 0 || (cone == 0 && dot(n, b.centre) > b.sin_reach);
}

Vec3 Environment::approxRadiance(Vec3 dir, Vec3 n) const {
    Vec3 r = shRadiance(dir);
    if (bright_of_texel_.empty()) return r;
    const int32_t k = bright_of_texel_[texelOf(dir)];
    if (k >= 0 && brightCounts(bright_[k], n, coneSide(n))) r += bright_[k].excess;
    return r;
}

Vec3 Environment::approxIrradiance(Vec3 n) const {
    Vec3 e = shIrradiance(n);
    if (bright_.empty()) return e;
    const int cone = coneSide(n);
    if (cone > 0) return e + Vec3{dot(n, bright_moment_[0]), dot(n, bright_moment_[1]), dot(n, bright_moment_[2])};
    if (cone < 0) return e;
    for (const BrightTexel& b : bright_)
        if (brightCounts(b, n, 0)) e += b.excess * dot(n, b.moment);
    return e;
}

size_t Environment::texelOf(Vec3 d) const {
    const double u = std::atan2(d.x, -d.z) / (2 * kPi) + 0.5;
    const double v = std::acos(std::clamp(d.y, -1.0, 1.0)) / kPi;
    const uint32_t x = std::min(image_.width - 1, uint32_t(std::max(0.0, u * image_.width)));
    const uint32_t y = std::min(image_.height - 1, uint32_t(std::max(0.0, v * image_.height)));
    return size_t(y) * image_.width + x;
}

Vec3 Environment::radiance(Vec3 d) const {
    const size_t i = texelOf(d);
    return {image_.rgb[3 * i], image_.rgb[3 * i + 1], image_.rgb[3 * i + 2]};
}

double Environment::pdf(Vec3 d) const { return texel_pdf_[texelOf(d)]; }

Vec3 Environment::sample(double u1, double u2, double* pdf) const {
    const uint32_t w = image_.width, h = image_.height;
    const double total = row_cdf_[h];
    // Row by the marginal, then column by the row's conditional; the remainders place the direction
    // uniformly in solid angle inside the texel (uniform in phi and in cos theta).
    double target = u1 * total;
    uint32_t y = uint32_t(std::upper_bound(row_cdf_.begin(), row_cdf_.end(), target) - row_cdf_.begin()) - 1;
    y = std::min(y, h - 1);
    const double row_weight = row_cdf_[y + 1] - row_cdf_[y];
    const double fy = row_weight > 0 ? std::clamp((target - row_cdf_[y]) / row_weight, 0.0, 1.0) : 0.5;
    const double* c = &column_cdf_[size_t(y) * (w + 1)];
    target = u2 * c[w];
    uint32_t x = uint32_t(std::upper_bound(c, c + w + 1, target) - c) - 1;
    x = std::min(x, w - 1);
    const double cell = c[x + 1] - c[x];
    const double fx = cell > 0 ? std::clamp((target - c[x]) / cell, 0.0, 1.0) : 0.5;
    const double cos0 = std::cos(kPi * y / h), cos1 = std::cos(kPi * (y + 1) / h);
    const double cos_theta = cos0 + (cos1 - cos0) * fy;
    const double sin_theta = std::sqrt(std::max(0.0, 1 - cos_theta * cos_theta));
    const double phi = 2 * kPi * (x + fx) / w - kPi;
    *pdf = texel_pdf_[size_t(y) * w + x];
    return {sin_theta * std::sin(phi), cos_theta, -sin_theta * std::cos(phi)};
}

Vec3 Environment::shRadiance(Vec3 d) const {
    const auto basis = shBasis(d);
    Vec3 r;
    for (int k = 0; k < 9; ++k) r += sh_[k] * basis[k];
    return r;
}

Vec3 Environment::shIrradiance(Vec3 n) const {
    // Convolution with the clamped cosine: A_0 = pi, A_1 = 2pi/3, A_2 = pi/4; exact for a radiance
    // that has no bands above 2, since the other bands are orthogonal to it.
    const auto basis = shBasis(n);
    const double a[9] = {kPi, 2 * kPi / 3, 2 * kPi / 3, 2 * kPi / 3, kPi / 4, kPi / 4, kPi / 4, kPi / 4, kPi / 4};
    Vec3 r;
    for (int k = 0; k < 9; ++k) r += sh_[k] * (a[k] * basis[k]);
    return r;
}

bool loadEnvironmentImage(const std::string& path, FloatImage* out, std::string* error) {
    std::ifstream in(path, std::ios::binary);
    if (!in) {
        *error = "cannot read the environment map";
        return false;
    }
    const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (bytes.size() >= 4 && bytes[0] == 0x76 && bytes[1] == 0x2f && bytes[2] == 0x31 && bytes[3] == 0x01) {
        if (!decodeExr(bytes.data(), bytes.size(), out, error)) return false;
    } else if (bytes.size() >= 2 && bytes[0] == '#' && bytes[1] == '?') {
        int w = 0, h = 0, n = 0;
        float* pixels = stbi_loadf_from_memory(bytes.data(), int(bytes.size()), &w, &h, &n, 3);
        if (!pixels) {
            *error = std::string("broken Radiance HDR file (") + stbi_failure_reason() + ")";
            return false;
        }
        out->width = uint32_t(w);
        out->height = uint32_t(h);
        out->rgb.assign(pixels, pixels + 3 * size_t(w) * h);
        stbi_image_free(pixels);
    } else {
        *error = "the environment map is neither a Radiance .hdr nor an OpenEXR file";
        return false;
    }
    if (!out->width || !out->height) {
        *error = "the environment map is empty";
        return false;
    }
    for (float f : out->rgb)
        if (!std::isfinite(f) || f < 0) {
            *error = "the environment map has negative or non-finite radiance";
            return false;
        }
    return true;
}

}  // namespace ivm::scene
