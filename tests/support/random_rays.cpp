#include "random_rays.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "tracer_meshes.h"

namespace ivm::test {

void randomPointOnSphere(std::mt19937_64& rng, const double center[3], double reach, double out[3]) {
    std::uniform_real_distribution<double> uni(-1.0, 1.0);
    double o[3], l2;
    do {
        for (double& x : o) x = uni(rng);
        l2 = o[0] * o[0] + o[1] * o[1] + o[2] * o[2];
    } while (l2 > 1 || l2 < 1e-3);
    const double l = std::sqrt(l2);
    for (int k = 0; k < 3; ++k) out[k] = center[k] + reach * o[k] / l;
}

void randomPointInBox(std::mt19937_64& rng, const double center[3], double half, double out[3]) {
    std::uniform_real_distribution<double> uni(-1.0, 1.0);
    for (int k = 0; k < 3; ++k) out[k] = center[k] + half * uni(rng);
}

Ray rayTowards(const double origin[3], const double target[3]) {
    Ray r;
    double l2 = 0;
    for (int k = 0; k < 3; ++k) {
        r.origin[k] = origin[k];
        r.dir[k] = target[k] - origin[k];
        l2 += r.dir[k] * r.dir[k];
    }
    const double l = std::sqrt(l2);
    for (double& x : r.dir) x /= l;
    return r;
}

TriangleTargets::TriangleTargets(const ivm_file& file) : file_(file) {
    for (uint32_t c = 0; c < file.cluster_count; ++c)
        for (uint32_t s = file.clusters[c].first_triangle; s < file.clusters[c].first_triangle + file.clusters[c].triangle_count;
             ++s)
            if (!(file.triangle_flags[s] & IVM_TRI_DEGENERATE)) {
                slots_.push_back(s);
                clusters_.push_back(c);
            }
}

void TriangleTargets::randomPoint(std::mt19937_64& rng, double out[3]) const {
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    const size_t i = std::min(slots_.size() - 1, static_cast<size_t>(unit(rng) * slots_.size()));
    double p[3][3], a = unit(rng), b = unit(rng);
    if (a + b > 1) {
        a = 1 - a;
        b = 1 - b;
    }
    for (int j = 0; j < 3; ++j) worldVertex(file_, clusters_[i], file_.indices[3ull * slots_[i] + j], p[j]);
    for (int k = 0; k < 3; ++k) out[k] = (1 - a - b) * p[0][k] + a * p[1][k] + b * p[2][k];
}

void boxSphere(const double lo[3], const double hi[3], double center[3], double* radius) {
    double r2 = 0;
    for (int k = 0; k < 3; ++k) {
        center[k] = 0.5 * (lo[k] + hi[k]);
        r2 += (hi[k] - lo[k]) * (hi[k] - lo[k]);
    }
    *radius = 0.5 * std::sqrt(r2);
}

std::vector<Ray> randomRays(const double center[3], double radius, size_t count, uint32_t seed, double spread) {
    std::mt19937_64 rng(seed);
    std::vector<Ray> rays(count);
    for (Ray& r : rays) {
        double origin[3], target[3];
        randomPointOnSphere(rng, center, spread * radius, origin);
        randomPointInBox(rng, center, 1.3 * radius, target);
        r = rayTowards(origin, target);
    }
    return rays;
}

std::vector<Ray> raysAtTriangles(const ivm_file& file, const double center[3], double radius, size_t count,
                                 uint32_t seed) {
    const TriangleTargets targets(file);
    std::mt19937_64 rng(seed);  // a stream of its own, apart from randomRays' one of the same seed
    std::vector<Ray> rays = randomRays(center, radius, count, seed);
    for (Ray& r : rays) {
        double target[3];
        targets.randomPoint(rng, target);
        r = rayTowards(r.origin, target);
    }
    return rays;
}

std::vector<Ray> raysHalfAtTriangles(const ivm_file& file, const double center[3], double radius, size_t count,
                                     uint32_t seed) {
    const TriangleTargets targets(file);
    std::mt19937_64 rng(seed);
    std::vector<Ray> rays(count);
    for (size_t i = 0; i < count; ++i) {
        double origin[3], target[3];
        randomPointOnSphere(rng, center, 3 * radius, origin);
        if (i % 2 == 0 && !targets.empty())
            targets.randomPoint(rng, target);
        else
            randomPointInBox(rng, center, 1.3 * radius, target);
        rays[i] = rayTowards(origin, target);
    }
    return rays;
}

std::vector<RayRecord> randomRayRecords(const double center[3], double radius, size_t count, uint32_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> uni(-1.0, 1.0);
    std::vector<RayRecord> records(count);
    for (RayRecord& record : records) {
        double origin[3];
        randomPointOnSphere(rng, center, 3 * radius, origin);
        // The target drawn in the loop that rounds the origin, as randomPointInBox would draw it: the
        // same numbers. Not the three steps apart (round a copy of the origin, then rayTowards): GCC
        // 12.2 at -O3 vectorizes them and drops the float32 round trip (seen on this machine; the
        // draw in the loop keeps it from vectorizing).
        double d[3], l2 = 0;
        for (int k = 0; k < 3; ++k) {
            record.origin[k] = static_cast<float>(origin[k]);
            d[k] = center[k] + 1.3 * radius * uni(rng) - record.origin[k];
            l2 += d[k] * d[k];
        }
        for (int k = 0; k < 3; ++k) record.dir[k] = static_cast<float>(d[k] / std::sqrt(l2));
        record.tmin = 0;
        record.tmax = std::numeric_limits<float>::infinity();
    }
    return records;
}

}  // namespace ivm::test
