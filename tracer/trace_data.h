// What a traversal reads (trace_data.h) and the entry points of the per-instruction-set paths. The
// structure is the BVHN of format/SPEC.md 6.9, from the file or built at load; see tracer.h.
#pragma once

#include <cstdint>

#include "ivm.h"
#include "tracer.h"

namespace ivm {

// Ize, "Robust BVH Ray Traversal" (2013): each exit distance grows by 2 gamma(3) of its magnitude so
// that rounding in (plane - o) * inv_d can never cull a box the exact ray enters.
inline constexpr float kGammaF3 = 3.0f * 0x1p-24f / (1.0f - 3.0f * 0x1p-24f);
inline constexpr float kRobustWidening = 2.0f * kGammaF3;

// A ray as a node test needs it: per axis the origin used for the near planes (on) and for the far
// planes (of), 1 / d, and where the near and far planes of the axis are in an ivm_bvh_node, in floats
// (the planes are chosen by the sign of d, so entry = (near - on) * inv and exit = (far - of) * inv).
struct NodeRay {
    float on[3], of[3], inv[3];
    uint32_t near_off[3], far_off[3];
};

struct LeafRay {
    float o[3], d[3];  // cluster frame
};

struct TraceRay {
    double o_mesh[3];  // world origin minus the frame translation, float64
    float d[3];
    float tnear, tfar;
    NodeRay top;  // mesh frame; on/of rounded so that rounding o_mesh to float32 culls nothing
};

struct TraceData {
    const ivm_bvh_node* nodes = nullptr;  // element index = node index (element 0, the header, unused)
    uint32_t top_node_count = 0;
    const float* records = nullptr;       // in leaf order (slot numbering of the BVH)
    uint32_t record_floats = 12;
    bool ivm12 = true;
    const double* origins = nullptr;      // 3 per cluster, in the BVH's cluster numbering
};

struct RawHit {
    float t, u, v;
    uint32_t slot, cluster;  // in the BVH's numbering
};

using TraceFn = bool (*)(const TraceData&, const TraceRay&, RawHit*, TraceCounters*);

// tracer_scalar.cpp, tracer_avx2.cpp, tracer_avx512.cpp.
bool traceClosestScalar(const TraceData&, const TraceRay&, RawHit*, TraceCounters*);
bool traceAnyScalar(const TraceData&, const TraceRay&, RawHit*, TraceCounters*);
bool traceClosestAvx2(const TraceData&, const TraceRay&, RawHit*, TraceCounters*);
bool traceAnyAvx2(const TraceData&, const TraceRay&, RawHit*, TraceCounters*);
bool traceClosestAvx512(const TraceData&, const TraceRay&, RawHit*, TraceCounters*);
bool traceAnyAvx512(const TraceData&, const TraceRay&, RawHit*, TraceCounters*);

}  // namespace ivm
