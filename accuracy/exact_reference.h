// The exact reference: ray-triangle intersection in rational arithmetic (GMP mpq) on the very values a
// variant was given. Every float and double is a dyadic rational, so each input is exact; points may be
// given as sums of doubles (T + C + local) and the sum is exact too. Nothing is rounded until the
// results are turned into doubles at the end.
#pragma once

#include <cstdint>

namespace ivm::accuracy {

// A point (or vector) whose coordinates are exact sums of up to three doubles each.
struct ExactPoint {
    double part[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};  // part[term][axis]
    int terms = 1;
};
ExactPoint exactPoint(const double p[3]);
ExactPoint exactPoint(const double a[3], const double b[3]);                     // a + b
ExactPoint exactPoint(const double a[3], const double b[3], const double c[3]);  // a + b + c

struct ExactHit {
    bool parallel = false;  // d . n == 0 exactly (or a zero-area triangle): no unique plane point
    bool hit = false;       // t > 0 and every barycentric >= 0 (closed triangle)
    bool on_boundary = false;  // hit with some barycentric exactly 0
    double t = 0, u = 0, v = 0;  // u, v: weights of corners 1 and 2; t in units of |d|
    double min_barycentric = 0;  // min(1-u-v, u, v), rounded
    double cosine = 0;  // |n . d| / (|n| |d|), the condition of t: its error grows as 1 / cosine
};

// The plane point of the ray o + t d and the triangle (v0, v1, v2), exactly.
ExactHit exactIntersect(const ExactPoint& v0, const ExactPoint& v1, const ExactPoint& v2, const ExactPoint& o,
                        const ExactPoint& d);

}  // namespace ivm::accuracy
