// Random test rays around a mesh: from a sphere around it towards random points of a box around it
// (about half miss) or towards random points on its triangles (nearly all hit), as tracer Rays or
// as the float32 RAYS records `ivm trace` reads. One generator for the tracer, GPU, batch and trace
// command tests; every function is deterministic in its seed.
#pragma once

#include <cstddef>
#include <cstdint>
#include <random>
#include <vector>

#include "batch.h"
#include "ivm.h"
#include "tracer.h"

namespace ivm::test {

// A point at distance `reach` from `center` in a uniformly random direction (rejection sampling in
// the cube [-1, 1]^3, refusing points too near its centre to give a direction).
void randomPointOnSphere(std::mt19937_64& rng, const double center[3], double reach, double out[3]);
// A uniformly random point of the box `center` +- `half` on every axis.
void randomPointInBox(std::mt19937_64& rng, const double center[3], double half, double out[3]);
// A ray from `origin` with the unit direction towards `target`; tnear = 0, tfar = +inf.
Ray rayTowards(const double origin[3], const double target[3]);

// The non-degenerate triangles of a file, to aim rays at.
class TriangleTargets {
  public:
    explicit TriangleTargets(const ivm_file& file);
    bool empty() const { return slots_.empty(); }
    // A uniformly random point (world coordinates) of a uniformly chosen triangle; needs !empty().
    void randomPoint(std::mt19937_64& rng, double out[3]) const;

  private:
    const ivm_file& file_;
    std::vector<uint32_t> slots_, clusters_;  // triangle slot and its cluster
};

// The sphere the test rays of a mesh are drawn around: the centre of the box lo..hi and half its
// diagonal, (sum of the squared extents, then 0.5 sqrt).
void boxSphere(const double lo[3], const double hi[3], double center[3], double* radius);

// Rays from a sphere of radius `spread` x `radius` around `center` towards random points of a box
// 1.3 x `radius` around it, so that about half of them miss.
std::vector<Ray> randomRays(const double center[3], double radius, size_t count, uint32_t seed, double spread = 3.0);

// The origins of randomRays(center, radius, count, seed), each aimed at a random point of a random
// non-degenerate triangle of `file` instead: nearly all of them hit something.
std::vector<Ray> raysAtTriangles(const ivm_file& file, const double center[3], double radius, size_t count,
                                 uint32_t seed);

// Rays from a sphere of 3 x `radius` around `center`: the even ones at points of random
// non-degenerate triangles (nearly all hit), the odd ones (all, for a file without such triangles) at
// random points of the box 1.3 x `radius` around it.
std::vector<Ray> raysHalfAtTriangles(const ivm_file& file, const double center[3], double radius, size_t count,
                                     uint32_t seed);

// randomRays(center, radius, count, seed) as RAYS records: tmin = 0, tmax = +inf. The origin is
// rounded to float32 before the direction is taken from it, so that the float64 reference traces
// exactly the ray the record holds.
std::vector<RayRecord> randomRayRecords(const double center[3], double radius, size_t count, uint32_t seed);

}  // namespace ivm::test
