// The GLSL triangle test (shaders/record_intersect.glsl) run on every (ray, record) pair, for the
// test that it agrees with its C++ twin (tracer/record_intersect.h).
#pragma once

#include <cstdint>
#include <vector>

#include "vulkan_context.h"

namespace ivm::gpu {

struct PairRay {
    float origin[3];
    float tnear;
    float dir[3];
    float tfar;
};

struct PairResult {
    uint32_t code;  // RecordTest
    float t, b1, b2;  // set on a hit, 0 otherwise
};

// results[ray * record_count + record]. `records` holds record_count IVMR elements of
// `record_floats` (12 or 9) floats each.
// The watertight test (shaders/watertight_pairs.comp) on every pair: a ray with the error bounds of
// WatertightRay (d_err = 0). PairResult::code is 1 for a hit, 0 otherwise.
struct WatertightPairRay {
    float origin[3];
    float tnear;
    float dir[3];
    float tfar;
    double o_err[3];
    double vertex_err;
};
std::vector<PairResult> intersectWatertightPairs(const Context& context, const std::vector<float>& records,
                                                 uint32_t record_floats, const std::vector<WatertightPairRay>& rays);

std::vector<PairResult> intersectPairs(const Context& context, const std::vector<float>& records,
                                       uint32_t record_floats, const std::vector<PairRay>& rays);

}  // namespace ivm::gpu
