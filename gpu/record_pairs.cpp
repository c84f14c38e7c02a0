#include "record_pairs.h"

#include <algorithm>

#include "record_pairs_spv.h"
#include "watertight_pairs_spv.h"

namespace ivm::gpu {
namespace {

constexpr uint32_t kGroupSize = 64;  // local_size_x of record_pairs.comp

struct Push {
    uint32_t base, ray_count, record_count, record_floats;
};

// Every (ray, record) pair through one of the pair kernels (the same bindings and push constants).
template <class RayT>
std::vector<PairResult> runPairs(const Context& context, const uint32_t* spirv, size_t words, const std::vector<float>& records,
                                 uint32_t record_floats, const std::vector<RayT>& rays) {
    const uint32_t record_count = static_cast<uint32_t>(records.size() / record_floats);
    const uint64_t pairs = uint64_t(record_count) * rays.size();
    if (pairs > UINT32_MAX) throw GpuError("too many pairs for one intersectPairs call");
    std::vector<PairResult> results(pairs);
    if (!pairs) return results;
    auto kernel = context.createKernel(spirv, words, 4, sizeof(Push));
    auto rec = context.createBuffer(records.size() * 4);
    auto unused = context.createBuffer(4);
    auto ray = context.createBuffer(rays.size() * sizeof(RayT));
    auto out = context.createBuffer(pairs * sizeof(PairResult));
    rec->upload(records.data(), records.size() * 4);
    ray->upload(rays.data(), rays.size() * sizeof(RayT));
    const uint64_t per_dispatch = uint64_t(context.device().max_groups_x) * kGroupSize;
    for (uint64_t base = 0; base < pairs; base += per_dispatch) {
        const uint64_t n = std::min(per_dispatch, pairs - base);
        const Push push{static_cast<uint32_t>(base), static_cast<uint32_t>(rays.size()), record_count, record_floats};
        kernel->dispatch({rec.get(), unused.get(), ray.get(), out.get()}, &push,
                         static_cast<uint32_t>((n + kGroupSize - 1) / kGroupSize));
    }
    out->download(results.data(), pairs * sizeof(PairResult));
    return results;
}

}  // namespace

std::vector<PairResult> intersectPairs(const Context& context, const std::vector<float>& records,
                                       uint32_t record_floats, const std::vector<PairRay>& rays) {
    static_assert(sizeof(PairRay) == 32 && sizeof(PairResult) == 16, "layouts of record_pairs.comp");
    return runPairs(context, kRecordPairsSpirv, sizeof kRecordPairsSpirv / 4, records, record_floats, rays);
}

std::vector<PairResult> intersectWatertightPairs(const Context& context, const std::vector<float>& records,
                                                 uint32_t record_floats, const std::vector<WatertightPairRay>& rays) {
    static_assert(sizeof(WatertightPairRay) == 64, "layout of watertight_pairs.comp");
    return runPairs(context, kWatertightPairsSpirv, sizeof kWatertightPairsSpirv / 4, records, record_floats, rays);
}

}  // namespace ivm::gpu
