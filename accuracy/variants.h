// The intersection variants of the accuracy study, all behind one batch interface so that the harness
// (study.cpp) runs each on exactly the same rays and triangles.
//
// A Query is one world ray (float64) and a list of candidate triangles of a TriangleSet; a variant
// answers, for every candidate, whether the ray hits it and where (t, and the weights u, v of corners 1
// and 2). Scalar variants test the candidates one by one; Embree traces its own BVH over the whole set
// and reports every hit it finds (through a filter callback), of which the candidates' are kept.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "triangle_set.h"
#include "watertight_ivm.h"

namespace ivm::accuracy {

struct StudyRay {
    double o[3], d[3];  // world
};

// A study ray in a triangle's cluster frame as the tracer forms it (the Stored::kLocal and kLocal64
// inputs): origin (o - T) - C in float64, then, with Real = float, both rounded to float32 once.
template <class Real>
inline void clusterFrameRay(const TriangleInputs& tri, const StudyRay& ray, Real o[3], Real d[3]) {
    for (int k = 0; k < 3; ++k) {
        o[k] = static_cast<Real>((ray.o[k] - tri.T[k]) - tri.C[k]);
        d[k] = static_cast<Real>(ray.d[k]);
    }
}

struct Query {
    StudyRay ray;
    uint32_t first = 0, count = 0;  // candidates[first .. first + count)
};

struct VariantHit {
    bool hit = false;
    double t = 0, u = 0, v = 0;
};

// Which stored values a variant computes from, so that its arithmetic error can be measured against
// the exact result on those very values (as well as its end-to-end error against the float64 truth).
enum class Stored {
    kWorld32,  // float32 world corners; ray rounded to float32
    kLocal,    // T + C + float32 local corners; ray origin float32((o - T) - C), direction float32
    kLocal64,  // the same corners; ray origin (o - T) - C and direction in float64
};

// How a ray is spawned off a variant's hit (self_intersection.h): which hit point it recomputes and
// which derived bound of that point's error it offsets by.
enum class Spawn {
    kWorld32,          // pbrt-v4's rule: p from the barycentrics and float32 corners, offset by gamma_7 sum|b_i v_i|
    kIvmLocal,         // p = o + t d in float32 in the cluster frame (ray moved to float32((o - T) - C))
    kIvmLocal9,        // the same with the IVM9 record (q' summed)
    kIvmReorigin,      // the same with the ray moved to its closest approach to the cluster origin
    kIvmLocal64,       // p = o + t d in float64 in the cluster frame
};

struct Variant {
    std::string name;        // stable id (JSON key)
    std::string label;       // for tables
    uint32_t bytes_per_triangle;  // what the test reads per triangle (records or corners, not indices)
    std::string storage;     // what those bytes are
    Stored stored;
    void (*run)(const TriangleSet& set, const std::vector<Query>& queries, const std::vector<uint32_t>& candidates,
                std::vector<VariantHit>* out);  // out: one per candidate entry
    Spawn spawn;
};

// Every variant available in this build (Embree's two only when linked).
std::vector<Variant> allVariants();
const Variant* findVariant(const std::vector<Variant>& variants, const std::string& name);

// Scalar single tests, shared with the SIMD benchmark's checks and the tests.
VariantHit ivmLocal12(const TriangleInputs& tri, const StudyRay& ray);
// The same record, the ray moved first (in float64) to its closest approach to the cluster origin.
VariantHit ivmLocal12Reorigin(const TriangleInputs& tri, const StudyRay& ray);
// Its ray move (the tracer's cluster entry): local origin and direction in float32, and t0 (world t =
// t0 + local t).
void closestApproachRay(const TriangleInputs& tri, const StudyRay& ray, float o[3], float d[3], double* t0);
VariantHit ivmLocal9(const TriangleInputs& tri, const StudyRay& ray);
VariantHit ivmGlobal12(const TriangleInputs& tri, const StudyRay& ray);
VariantHit ivmDouble(const TriangleInputs& tri, const StudyRay& ray);
// The tracer's watertight leaf test (Settings::watertight): the closest-approach entry, then
// intersectWatertight with watertightMovedRay's bounds on t' > watertightLocalTnear(t0).
VariantHit ivmWatertight12(const TriangleInputs& tri, const StudyRay& ray);
// closestApproachRay's o, d, t0 with their error bounds (watertightClusterRay, the cluster's vertex_err).
WatertightRay watertightMovedRay(const TriangleInputs& tri, const StudyRay& ray, const float o[3], const float d[3],
                                 double t0);
// The local interval's lower end for tnear = 0, as the tracer rounds it: float32(-t0) rounded down.
float watertightLocalTnear(double t0);
VariantHit mollerTrumbore(const TriangleInputs& tri, const StudyRay& ray);
VariantHit woopBenthinWald(const TriangleInputs& tri, const StudyRay& ray);
VariantHit baldwinWeber(const TriangleInputs& tri, const StudyRay& ray);

// Baldwin-Weber's 12 floats for a triangle: rows (m_k, c_k) of the affine map taking world points to
// (b1, b2, signed normal distance), computed in long double from the float32 corners, rounded once.
void baldwinWeberTransform(const float* world32, float out[12]);

// Embree 3 on the float32 world corners; `robust` sets RTC_SCENE_FLAG_ROBUST. False without Embree.
bool haveEmbree();
void runEmbreeDefault(const TriangleSet& set, const std::vector<Query>& queries, const std::vector<uint32_t>& candidates,
                      std::vector<VariantHit>* out);
void runEmbreeRobust(const TriangleSet& set, const std::vector<Query>& queries, const std::vector<uint32_t>& candidates,
                     std::vector<VariantHit>* out);

}  // namespace ivm::accuracy
