// The registry of variants: each scalar test behind the batch interface, and Embree's two modes.
#include "variants.h"

namespace ivm::accuracy {

// Scalar variants through the batch interface.
template <VariantHit (*Fn)(const TriangleInputs&, const StudyRay&)>
void runScalar(const TriangleSet& set, const std::vector<Query>& queries, const std::vector<uint32_t>& candidates,
               std::vector<VariantHit>* out) {
    out->assign(candidates.size(), VariantHit{});
    for (const Query& q : queries)
        for (uint32_t j = q.first; j < q.first + q.count; ++j) (*out)[j] = Fn(set.tris[candidates[j]], q.ray);
}

std::vector<Variant> allVariants() {
    std::vector<Variant> v = {
        {"ivm12_local", "IVM12, per-cluster origin, ray rounded where it is", 48, "r0 r1 r2 q' (12 float32)", Stored::kLocal,
         runScalar<ivmLocal12>, Spawn::kIvmLocal},
        {"ivm12_ray_reorigin", "IVM12, per-cluster origin, ray at closest approach (default)", 48, "r0 r1 r2 q' (12 float32)",
         Stored::kLocal, runScalar<ivmLocal12Reorigin>, Spawn::kIvmReorigin},
        {"ivm9_local", "IVM9, per-cluster origin", 36, "r0 r1 r2 (9 float32)", Stored::kLocal,
         runScalar<ivmLocal9>, Spawn::kIvmLocal9},
        {"ivm12_global", "IVM12, one global origin", 48, "r0 r1 r2 q' (12 float32), world frame", Stored::kWorld32, runScalar<ivmGlobal12>, Spawn::kWorld32},
        {"ivm_double", "IVM in float64, per-cluster origin", 96, "r0 r1 r2 q' (12 float64)", Stored::kLocal64,
         runScalar<ivmDouble>, Spawn::kIvmLocal64},
        {"ivm12_watertight", "IVM12 watertight, ray at closest approach (the tracer's --watertight)", 48 + 4,
         "IVM12 + the cluster's extent", Stored::kLocal, runScalar<ivmWatertight12>, Spawn::kIvmReorigin},
        {"moller_trumbore", "Moller-Trumbore (float32 world)", 36, "3 corners (9 float32)", Stored::kWorld32,
         runScalar<mollerTrumbore>, Spawn::kWorld32},
        {"woop_watertight", "Woop-Benthin-Wald watertight", 36, "3 corners (9 float32)", Stored::kWorld32,
         runScalar<woopBenthinWald>, Spawn::kWorld32},
        {"baldwin_weber", "Baldwin-Weber (12-float affine)", 48, "affine map (12 float32)", Stored::kWorld32,
         runScalar<baldwinWeber>, Spawn::kWorld32},
    };
    if (haveEmbree()) {
    v.push_back({"embree_default", "Embree 3 default", 36, "3 corners (9 float32) + BVH", Stored::kWorld32,
                 runEmbreeDefault, Spawn::kWorld32});
    v.push_back({"embree_robust", "Embree 3 robust", 36, "3 corners (9 float32) + BVH", Stored::kWorld32,
                 runEmbreeRobust, Spawn::kWorld32});
    }
    return v;
}

const Variant* findVariant(const std::vector<Variant>& variants, const std::string& name) {
    for (const Variant& v : variants)
        if (v.name == name) return &v;
    return nullptr;
}

}  // namespace ivm::accuracy
