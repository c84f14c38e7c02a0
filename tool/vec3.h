// Difference, cross and dot product of three-component arrays (double, float or long double), for
// the geometry code that works on plain coordinate arrays: the converter's stages, the tracer's
// renderer, the accuracy study and the test references. One definition, so that every copy rounds
// alike: each is written out in a fixed order (dot is (x + y) + z) and, with -ffp-contract=off, gives
// the same bits wherever it is used. The loader (loader/ivm.h) does not use it.
#pragma once

namespace ivm::vec3 {

template <class Real>
inline void sub(const Real* a, const Real* b, Real* out) {
    for (int k = 0; k < 3; ++k) out[k] = a[k] - b[k];
}

template <class Real>
inline void cross(const Real* a, const Real* b, Real* out) {
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

template <class Real>
inline Real dot(const Real* a, const Real* b) {
    return (a[0] * b[0] + a[1] * b[1]) + a[2] * b[2];
}

}  // namespace ivm::vec3
