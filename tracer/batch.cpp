#include "batch.h"

#include <atomic>
#include <cmath>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

namespace ivm {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

// Rays per task: large enough that scheduling costs nothing next to the queries, small enough that
// two threads share a few thousand rays evenly.
constexpr size_t kGrain = 256;

// per_range(begin, end) answers rays [begin, end) and returns how many hit; hit(i) says whether ray
// i did (an invalid ray is always a miss, so only misses are checked for validity).
template <typename PerRange, typename IsHit>
void forEachRange(const RayRecord* rays, size_t count, const BatchSettings& settings, BatchStats* stats,
                  PerRange&& per_range, IsHit&& hit) {
    std::atomic<uint64_t> hits{0}, invalid{0};
    tbb::task_arena arena(settings.threads ? static_cast<int>(settings.threads) : tbb::task_arena::automatic);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, count, kGrain), [&](const tbb::blocked_range<size_t>& r) {
            const uint64_t h = per_range(r.begin(), r.end());
            uint64_t bad = 0;
            for (size_t i = r.begin(); i != r.end(); ++i)
                if (!hit(i) && !isValidRay(rays[i])) ++bad;
            hits += h;
            invalid += bad;
        });
    });
    if (stats) {
        stats->rays += count;
        stats->hits += hits;
        stats->invalid_rays += invalid;
    }
}

class CpuBackend final : public RayQueryBackend {
public:
    CpuBackend(const ivm_file& file, const BackendOptions& options) : tracer_(file, tracerSettings(options)) {
        settings_.threads = options.threads;
    }
    const char* name() const override { return "cpu"; }
    void intersect(const RayRecord* rays, size_t count, HitRecord* hits, BatchStats* stats) override {
        intersectBatch(tracer_, rays, count, hits, settings_, stats);
    }
    void occluded(const RayRecord* rays, size_t count, HitRecord* hits, BatchStats* stats) override {
        occludedBatch(tracer_, rays, count, hits, settings_, stats);
    }

private:
    static Tracer::Settings tracerSettings(const BackendOptions& options) {
        Tracer::Settings s;
        s.threads = options.threads;
        s.watertight = options.watertight;
        s.refine_t = options.refine_t;
        return s;
    }
    Tracer tracer_;
    BatchSettings settings_;
};

}  // namespace

Ray toRay(const RayRecord& record) {
    Ray ray;
    for (int k = 0; k < 3; ++k) {
        ray.origin[k] = record.origin[k];
        ray.dir[k] = record.dir[k];
    }
    ray.tnear = record.tmin;
    ray.tfar = record.tmax;
    return ray;
}

bool isValidRay(const RayRecord& record) {
    for (int k = 0; k < 3; ++k)
        if (!std::isfinite(record.origin[k]) || !std::isfinite(record.dir[k])) return false;
    return !std::isnan(record.tmin) && !std::isnan(record.tmax);
}

HitRecord toHitRecord(const Hit& hit) {
    if (!hit.valid()) return {kInf, 0, 0, kNoHit};
    return {static_cast<float>(hit.t), hit.u, hit.v, hit.source_triangle};
}

HitRecord toOcclusionRecord(bool occluded) { return {occluded ? -kInf : kInf, 0, 0, kNoHit}; }

void intersectBatch(const Tracer& tracer, const RayRecord* rays, size_t count, HitRecord* hits,
                    const BatchSettings& settings, BatchStats* stats) {
    forEachRange(
        rays, count, settings, stats,
        [&](size_t begin, size_t end) { return tracer.intersectRecords(rays + begin, end - begin, hits + begin); },
        [&](size_t i) { return hits[i].prim != kNoHit; });
}

void occludedBatch(const Tracer& tracer, const RayRecord* rays, size_t count, HitRecord* hits,
                   const BatchSettings& settings, BatchStats* stats) {
    forEachRange(
        rays, count, settings, stats,
        [&](size_t begin, size_t end) { return tracer.occludedRecords(rays + begin, end - begin, hits + begin); },
        [&](size_t i) { return hits[i].t == -kInf; });
}

std::unique_ptr<RayQueryBackend> makeCpuBackend(const ivm_file& file, const BackendOptions& options) {
    return std::make_unique<CpuBackend>(file, options);
}

}  // namespace ivm
