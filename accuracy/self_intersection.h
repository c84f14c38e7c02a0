// The self-intersection metric: pbrt-v4's re-intersection protocol (its Triangle.Reintersect test),
// adapted to the study's triangles at world scale R/s.
//
// pbrt-v4 draws triangle corners and ray origins with coordinates log-uniform in 1e-8 .. 1e8, hits the
// triangle, and from every hit spawns many rays that must not hit it again: SpawnRay(w) with w uniform
// on the sphere, and SpawnRayTo(p2) to targets p2 drawn the same way (a segment, t < 1 - 1e-4). The
// spawned origin is the hit point moved along the normal, to w's side, by a bound on the hit point's
// error, and rounded away from it. Here the triangles are the study's terrain at R/s (s = 1); the
// primary ray starts at a distance from its target drawn log-uniformly in 1e-8 .. 1e8 (pbrt's origins
// span that range), and the SpawnRayTo rays go to targets at distances log-uniform in 1e-8 .. 1e8
// along a random direction (direction lengths 1e-8 .. 1e8, t < 1 - 1e-4). Each variant spawns with its
// own rule (variants.h Spawn): its own hit point and a bound derived for how that point was computed
// (self_intersection.cpp). Counted: spawned rays that the variant reports hitting the triangle they
// left, with the derived offset and, for comparison, from the computed hit point itself.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "study.h"
#include "triangle_set.h"
#include "variants.h"

namespace ivm::accuracy {

// A variant's hit point in the frame its rule works in, and the derived bound it is offset by.
struct SpawnPoint {
    bool local = false;   // cluster frame (world = (x + C) + T) rather than world
    bool float32 = true;  // the point and the offset origin are float32 values
    double p[3];          // the recomputed hit point (the variant's own arithmetic)
    double n[3];          // unit normal of the plane the variant tests against
    double offset = 0;    // derived: how far along n a spawned origin must move
};

// False when the rule does not reproduce the variant's hit (a defect; the tests check it never happens).
bool spawnPoint(Spawn rule, const TriangleInputs& tri, const StudyRay& primary, const VariantHit& hit, SpawnPoint* out);

// The world origin of a ray spawned towards w: the hit point moved by `offset` along n to w's side and
// rounded away from the point, component by component (with offset false: the hit point itself).
void spawnOrigin(const SpawnPoint& sp, const TriangleInputs& tri, const double w[3], bool offset, double o_world[3]);

struct SelfIntersectionOptions {
    size_t primaries = 1000;  // primary rays (at random triangles); rays are spawned from those that hit
    int rays_per_hit = 128;   // half SpawnRay (unit directions), half SpawnRayTo (segments)
    uint64_t seed = 1;
    double offset_scale = 1;  // < 1 only to show how much of the derived offset is needed (tests)
};

struct SelfIntersectionResult {
    size_t primaries = 0, hits = 0;  // primary rays, and those the variant hit
    size_t spawned = 0;              // spawned rays per mode
    size_t self_hits = 0;            // with the derived offset: rays that hit the triangle they left
    size_t self_hits_raw = 0;        // the same rays started at the computed hit point (no offset)
    size_t not_reproduced = 0;       // hits the spawn rule could not recompute (must be 0)
    ErrorStats offset;               // the derived offset, in units of the triangle size s
};

// The primary rays: aimed at random points (weights >= 1e-3) of random triangles from random
// directions, starting 1e-8 .. 1e8 (log-uniform) away; direction = target - origin (pbrt's form).
RaySet spawnPrimaries(const TriangleSet& set, size_t count, uint64_t seed);

SelfIntersectionResult measureSelfIntersection(const Variant& variant, const TriangleSet& set, const RaySet& primaries,
                                               const SelfIntersectionOptions& options);

}  // namespace ivm::accuracy
