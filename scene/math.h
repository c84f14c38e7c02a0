// Small double-precision vector and affine-transform helpers and the counter-based random numbers the
// scene renderer uses. Header-only: every stage of scene/ shares them.
#pragma once

#include <cmath>
#include <cstdint>

namespace ivm::scene {

constexpr double kPi = 3.14159265358979323846;

struct Vec3 {
    double x = 0, y = 0, z = 0;
    double operator[](int k) const { return k == 0 ? x : k == 1 ? y : z; }
    double& operator[](int k) { return k == 0 ? x : k == 1 ? y : z; }
};
inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
inline Vec3 operator*(Vec3 a, double s) { return {a.x * s, a.y * s, a.z * s}; }
inline Vec3 operator*(double s, Vec3 a) { return a * s; }
inline Vec3 operator*(Vec3 a, Vec3 b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
inline Vec3& operator+=(Vec3& a, Vec3 b) { return a = a + b; }
inline double dot(Vec3 a, Vec3 b) { return (a.x * b.x + a.y * b.y) + a.z * b.z; }
inline Vec3 cross(Vec3 a, Vec3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
inline double length(Vec3 a) { return std::sqrt(dot(a, a)); }
inline Vec3 normalized(Vec3 a) {
    const double l = length(a);
    return l > 0 ? a * (1.0 / l) : a;
}
inline double luminance(Vec3 c) { return (0.2126 * c.x + 0.7152 * c.y) + 0.0722 * c.z; }
inline double maxComponent(Vec3 c) { return std::fmax(c.x, std::fmax(c.y, c.z)); }

// Two unit vectors completing n to an orthonormal basis (Duff et al., "Building an orthonormal basis,
// revisited").
inline void basisAround(Vec3 n, Vec3* t, Vec3* b) {
    const double s = n.z >= 0 ? 1.0 : -1.0;
    const double a = -1.0 / (s + n.z), c = n.x * n.y * a;
    *t = {1.0 + s * n.x * n.x * a, s * c, -s * n.x};
    *b = {c, s + n.y * n.y * a, -n.y};
}

// Affine transform: p' = m * p + t, row-major 3x3 `m`.
struct Affine {
    double m[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    Vec3 t;
    Vec3 point(Vec3 p) const { return vector(p) + t; }
    Vec3 vector(Vec3 v) const {
        return {(m[0] * v.x + m[1] * v.y) + m[2] * v.z, (m[3] * v.x + m[4] * v.y) + m[5] * v.z,
                (m[6] * v.x + m[7] * v.y) + m[8] * v.z};
    }
    // The transpose of m applied to v (for normals: transposeVector of the inverse).
    Vec3 transposeVector(Vec3 v) const {
        return {(m[0] * v.x + m[3] * v.y) + m[6] * v.z, (m[1] * v.x + m[4] * v.y) + m[7] * v.z,
                (m[2] * v.x + m[5] * v.y) + m[8] * v.z};
    }
    double determinant() const {
        return m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
               m[2] * (m[3] * m[7] - m[4] * m[6]);
    }
    Affine operator*(const Affine& b) const {
        Affine r;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j)
                r.m[3 * i + j] = (m[3 * i] * b.m[j] + m[3 * i + 1] * b.m[3 + j]) + m[3 * i + 2] * b.m[6 + j];
        r.t = point(b.t);
        return r;
    }
    // False when singular.
    bool inverse(Affine* out) const {
        const double det = determinant();
        if (!(std::fabs(det) > 1e-300) || !std::isfinite(det)) return false;
        const double d = 1.0 / det;
        Affine r;
        r.m[0] = (m[4] * m[8] - m[5] * m[7]) * d;
        r.m[1] = (m[2] * m[7] - m[1] * m[8]) * d;
        r.m[2] = (m[1] * m[5] - m[2] * m[4]) * d;
        r.m[3] = (m[5] * m[6] - m[3] * m[8]) * d;
        r.m[4] = (m[0] * m[8] - m[2] * m[6]) * d;
        r.m[5] = (m[2] * m[3] - m[0] * m[5]) * d;
        r.m[6] = (m[3] * m[7] - m[4] * m[6]) * d;
        r.m[7] = (m[1] * m[6] - m[0] * m[7]) * d;
        r.m[8] = (m[0] * m[4] - m[1] * m[3]) * d;
        r.t = -r.vector(t);
        *out = r;
        return true;
    }
};

// splitmix64's finaliser: a bijective 64-bit mix.
inline uint64_t mix64(uint64_t z) {
    z += 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

// A random stream named by (seed, a, b, c): the numbers depend only on those, never on which thread
// asks or in which order pixels are done, so pictures are the same for any thread count.
class Rng {
public:
    Rng(uint64_t seed, uint64_t a, uint64_t b = 0, uint64_t c = 0)
        : state_(mix64(mix64(mix64(mix64(seed) ^ a) ^ b) ^ c)) {}
    uint64_t nextBits() { return mix64(state_ += 0x9E3779B97F4A7C15ull); }
    // Uniform in [0, 1).
    double next() { return double(nextBits() >> 11) * (1.0 / 9007199254740992.0); }

private:
    uint64_t state_;
};

}  // namespace ivm::scene
