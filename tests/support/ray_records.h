// Random RAYS records (float32, as `ivm trace` reads them) around a mesh, for the batch and trace
// command tests.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "batch.h"

namespace ivm::test {

// Rays from a sphere of radius 3 * `radius` around `center` towards random points of a box 1.3 times
// the mesh's half-size, so that roughly half of them hit; tmin = 0, tmax = +inf. Coordinates are
// rounded to float32 here, so the float64 reference traces exactly the ray the records hold.
inline std::vector<RayRecord> randomRayRecords(const double center[3], double radius, size_t count, uint32_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> uni(-1.0, 1.0);
    std::vector<RayRecord> rays(count);
    for (RayRecord& r : rays) {
        double o[3], l2;
        do {
            for (double& x : o) x = uni(rng);
            l2 = o[0] * o[0] + o[1] * o[1] + o[2] * o[2];
        } while (l2 > 1 || l2 < 1e-3);
        const double l = std::sqrt(l2);
        double d[3], dl = 0;
        for (int k = 0; k < 3; ++k) {
            const double origin = center[k] + 3 * radius * o[k] / l;
            r.origin[k] = static_cast<float>(origin);
            d[k] = center[k] + 1.3 * radius * uni(rng) - r.origin[k];
            dl += d[k] * d[k];
        }
        for (int k = 0; k < 3; ++k) r.dir[k] = static_cast<float>(d[k] / std::sqrt(dl));
        r.tmin = 0;
        r.tmax = std::numeric_limits<float>::infinity();
    }
    return rays;
}

}  // namespace ivm::test
