// The accuracy study: ray sets over generated meshes at a given world scale, every variant run on
// them, and the metrics against the exact reference. `ivm bench accuracy` runs it over R/s = 1..1e7
// and writes the report; the tests run small pieces of it with bounds.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "exact_reference.h"
#include "triangle_set.h"
#include "variants.h"

namespace ivm::accuracy {

// A ray set: queries with their candidate triangles, and per query what it is for.
enum class RayKind {
    kGeneric,  // aimed at a random point inside one triangle (weights >= 1e-3), from a random direction
    kGrazing,  // passes just outside one triangle, nearly parallel to its plane: must not hit
    kParallel, // exactly parallel to the plane (in float64): must not hit, never NaN
    kEdge,     // from inside a closed mesh, aimed at a point of a shared edge: candidates = its 2 triangles
    kVertex,   // aimed at a shared vertex: candidates = its fan
};

struct RaySet {
    std::string name;
    RayKind kind;
    std::vector<Query> queries;
    std::vector<uint32_t> candidates;
};

// World scale of a generated case: triangles of size s at distance R from the world origin.
struct Scale {
    double ratio;  // R / s
    double size;   // s
};

// Terrain (n x n cells of size s) centred at distance R = ratio * s from the origin.
TriangleSet terrainAt(const Scale& scale, int cells);
// Closed icosphere whose edges are about s long, centred at distance R = ratio * s from the origin.
TriangleSet sphereAt(const Scale& scale, int subdivisions);
// The Embree-style far sphere: radius 1000 at (148376, 1234, -223423).
TriangleSet farSphere(int subdivisions);

RaySet genericRays(const TriangleSet& set, size_t count, uint64_t seed);
// Rays tilted out of the plane by tilt_lo .. tilt_hi radians (log-uniform), crossing it just outside
// the triangle (by 1e-4 .. 1e-1 of its longest edge).
RaySet grazingRays(const TriangleSet& set, size_t count, uint64_t seed, double tilt_lo, double tilt_hi);
RaySet parallelRays(const TriangleSet& set, size_t count, uint64_t seed);
// From `inside` (the sphere's centre), `per_edge` rays at random points of every shared edge.
RaySet edgeRays(const TriangleSet& set, const double inside[3], int per_edge, uint64_t seed);
RaySet vertexRays(const TriangleSet& set, const double inside[3]);

// Distribution of one error over the rays where it is defined.
struct ErrorStats {
    size_t count = 0;
    double max = 0, p999 = 0, median = 0;
};
ErrorStats summarize(std::vector<double> values);

// Everything measured for one variant on one ray set.
struct SetResult {
    size_t rays = 0;
    size_t expected_hits = 0;  // queries the exact reference says hit a candidate
    size_t false_misses = 0;   // generic: exact hit, variant miss
    size_t false_hits = 0;     // grazing/parallel: exact miss, variant hit
    size_t cracks = 0;         // edge/vertex: no candidate hit
    size_t multiple_hits = 0;  // edge: both candidates hit
    size_t non_finite = 0;     // a hit with a NaN or infinite t, u or v
    ErrorStats t_rel, bary, t_rel_cos;  // against the float64 truth (end to end)
    ErrorStats t_rel_own, bary_own;     // against the exact result on the variant's own stored values
    // The end-to-end errors again, binned by each ray's condition 1 / cos (cos between ray and normal,
    // exact): t's error grows as 1 / cos for every method, so a bin compares methods on equally hard rays.
    static constexpr int kConditionBins = 4;  // [1, 10), [10, 100), [100, 1e3), [1e3, inf)
    ErrorStats t_rel_by_condition[kConditionBins], bary_by_condition[kConditionBins];
};
// The bin of a ray with this exact cosine (SetResult::kConditionBins).
int conditionBin(double cosine);

// The exact reference of one query's first candidate: against the truth and against each stored form.
struct ExactRefs {
    ExactHit truth, world32, local, local64;
};
std::vector<ExactRefs> exactReferences(const TriangleSet& set, const RaySet& rays);

SetResult evaluate(const Variant& variant, const TriangleSet& set, const RaySet& rays,
                   const std::vector<ExactRefs>* refs);

}  // namespace ivm::accuracy
