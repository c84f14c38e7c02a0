// Ray queries in bulk over one loaded file: the record layouts of `ivm trace`'s RAYS and HITS files,
// and batches of closest-hit and any-hit queries spread over threads (TBB).
//
// Each result depends on its ray alone, and each ray's result is written to its own slot, so the
// output is the same bytes whatever the thread count or the scheduling. The statistics are sums of
// per-ray integers, equally independent of the threads.
//
// The backend interface exists so that `ivm trace --backend` can choose between this CPU tracer and
// others (a Vulkan one) that answer the same queries with the same records.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "tracer.h"

namespace ivm {

// One RAYS record: 8 float32 little-endian, world coordinates of the source mesh. Hits need
// tmin < t < tmax; dir need not be unit length (t is in units of |dir|).
struct RayRecord {
    float origin[3];
    float dir[3];
    float tmin, tmax;
};
static_assert(sizeof(RayRecord) == 32, "RAYS records are 32 bytes");

// One HITS record, 16 bytes little-endian.
//   closest hit: t (+inf for a miss), u, v (weights of the triangle's 2nd and 3rd vertex, as Embree
//                reports them; 0 for a miss), prim = the triangle's index in the source mesh (TSRC),
//                kNoHit (0xFFFFFFFF) for a miss.
//   occlusion:   t = -inf when something is hit in (tmin, tmax) (Embree's rtcOccluded1 sets tfar to
//                -inf), +inf otherwise; u = v = 0 and prim = kNoHit always (an any-hit query stops at
//                whichever triangle it meets first, so it names none).
struct HitRecord {
    float t, u, v;
    uint32_t prim;
};
static_assert(sizeof(HitRecord) == 16, "HITS records are 16 bytes");

// A record as a Tracer ray (float32 widened exactly to float64).
Ray toRay(const RayRecord& record);

// Whether every component is usable: a finite origin and direction, and tmin, tmax not NaN
// (tmax may be +inf). The tracer reports the others as misses; batches count them.
bool isValidRay(const RayRecord& record);

struct BatchSettings {
    uint32_t threads = 0;  // 0: all cores; the results are the same for any
};

struct BatchStats {
    uint64_t rays = 0;
    uint64_t hits = 0;           // closest hit found / occluded
    uint64_t invalid_rays = 0;   // !isValidRay: reported as misses
};

// Closest hits for rays[0..count) into hits[0..count).
void intersectBatch(const Tracer& tracer, const RayRecord* rays, size_t count, HitRecord* hits,
                    const BatchSettings& settings = {}, BatchStats* stats = nullptr);
// Any-hit queries, the records as described at HitRecord.
void occludedBatch(const Tracer& tracer, const RayRecord* rays, size_t count, HitRecord* hits,
                   const BatchSettings& settings = {}, BatchStats* stats = nullptr);

// The record of one closest-hit result (what intersectBatch writes for a ray).
HitRecord toHitRecord(const Hit& hit);
// The record of one any-hit result (what occludedBatch writes for a ray).
HitRecord toOcclusionRecord(bool occluded);

// Something that answers batches of ray queries over one validated file.
class RayQueryBackend {
public:
    virtual ~RayQueryBackend() = default;
    virtual const char* name() const = 0;
    virtual void intersect(const RayRecord* rays, size_t count, HitRecord* hits, BatchStats* stats) = 0;
    virtual void occluded(const RayRecord* rays, size_t count, HitRecord* hits, BatchStats* stats) = 0;
};

// Options every backend is built from. New query modes (a watertight test, ...) are added here.
struct BackendOptions {
    uint32_t threads = 0;     // CPU threads; 0: all cores
    bool watertight = false;  // Tracer::Settings::watertight: no ray passes between triangles sharing an edge
    bool refine_t = false;    // Tracer::Settings::refine_t: near hits' t again in float64 (CPU only)
};

// The reference CPU tracer as a backend. `file` must outlive it (and have passed ivm_validate with
// IVM_CHECK_ALL); the tracer is built (or read from the file) here.
std::unique_ptr<RayQueryBackend> makeCpuBackend(const ivm_file& file, const BackendOptions& options);

}  // namespace ivm
