// Embree 3 as a variant: one scene over the float32 world corners of the whole set, traced with
// rtcIntersect1. A context filter records every hit Embree reports and rejects it, so traversal goes
// on and every triangle the ray meets is seen (for double hits and for the candidates' t, u, v).
#include "variants.h"

#ifdef IVM_HAVE_EMBREE
#include <embree3/rtcore.h>

#include <cmath>
#include <limits>
#include <unordered_map>
#endif

namespace ivm::accuracy {

#ifdef IVM_HAVE_EMBREE
namespace {

struct RecordingContext {
    RTCIntersectContext base;  // first member: Embree passes &base back to the filter
    std::unordered_map<uint32_t, VariantHit>* hits;
};

void recordHit(const RTCFilterFunctionNArguments* args) {
    auto* ctx = reinterpret_cast<RecordingContext*>(args->context);
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] != -1) continue;
        VariantHit h;
        h.hit = true;
        h.t = RTCRayN_tfar(args->ray, args->N, i);
        h.u = RTCHitN_u(args->hit, args->N, i);
        h.v = RTCHitN_v(args->hit, args->N, i);
        const uint32_t prim = RTCHitN_primID(args->hit, args->N, i);
        auto it = ctx->hits->find(prim);
        if (it == ctx->hits->end() || h.t < it->second.t) (*ctx->hits)[prim] = h;
        args->valid[i] = 0;  // reject: keep traversing
    }
}

void runEmbree(const TriangleSet& set, const std::vector<Query>& queries, const std::vector<uint32_t>& candidates,
               std::vector<VariantHit>* out, bool robust) {
    RTCDevice device = rtcNewDevice("threads=1");
    RTCScene scene = rtcNewScene(device);
    rtcSetSceneFlags(scene, static_cast<RTCSceneFlags>((robust ? RTC_SCENE_FLAG_ROBUST : RTC_SCENE_FLAG_NONE) |
                                                       RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION));
    RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    const size_t n = set.tris.size();
    auto* v = static_cast<float*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), 3 * n));
    auto* idx = static_cast<unsigned*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), n));
    for (size_t i = 0; i < n; ++i)
        for (int j = 0; j < 3; ++j) {
            for (int k = 0; k < 3; ++k) v[9 * i + 3 * j + k] = set.tris[i].world32[3 * j + k];
            idx[3 * i + j] = static_cast<unsigned>(3 * i + j);
        }
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene);

    out->assign(candidates.size(), VariantHit{});
    std::unordered_map<uint32_t, VariantHit> hits;
    for (const Query& q : queries) {
        hits.clear();
        RecordingContext ctx;
        rtcInitIntersectContext(&ctx.base);
        ctx.base.filter = recordHit;
        ctx.hits = &hits;
        RTCRayHit rh{};
        rh.ray.org_x = static_cast<float>(q.ray.o[0]);
        rh.ray.org_y = static_cast<float>(q.ray.o[1]);
        rh.ray.org_z = static_cast<float>(q.ray.o[2]);
        rh.ray.dir_x = static_cast<float>(q.ray.d[0]);
        rh.ray.dir_y = static_cast<float>(q.ray.d[1]);
        rh.ray.dir_z = static_cast<float>(q.ray.d[2]);
        rh.ray.tnear = 0.0f;
        rh.ray.tfar = std::numeric_limits<float>::infinity();
        rh.ray.mask = 0xFFFFFFFFu;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(scene, &ctx.base, &rh);
        for (uint32_t j = q.first; j < q.first + q.count; ++j) {
            auto it = hits.find(candidates[j]);
            if (it != hits.end()) (*out)[j] = it->second;
        }
    }
    rtcReleaseScene(scene);
    rtcReleaseDevice(device);
}

}  // namespace
#endif

void runEmbreeDefault(const TriangleSet& s, const std::vector<Query>& q, const std::vector<uint32_t>& c,
                      std::vector<VariantHit>* o) {
#ifdef IVM_HAVE_EMBREE
    runEmbree(s, q, c, o, false);
#else
    o->assign(c.size(), VariantHit{});
#endif
}
void runEmbreeRobust(const TriangleSet& s, const std::vector<Query>& q, const std::vector<uint32_t>& c,
                     std::vector<VariantHit>* o) {
#ifdef IVM_HAVE_EMBREE
    runEmbree(s, q, c, o, true);
#else
    o->assign(c.size(), VariantHit{});
#endif
}

bool haveEmbree() {
#ifdef IVM_HAVE_EMBREE
    return true;
#else
    return false;
#endif
}

}  // namespace ivm::accuracy
