// The AVX-512 path (compiled with -mavx512f -mavx512vl, FMA contraction off): traverse.h over
// SimdKernel with its compares going straight into mask registers.
#define IVM_SIMD_AVX512 1
#include "traverse_simd.h"

namespace ivm {

bool traceClosestAvx512(const TraceData& d, const TraceRay& r, RawHit* h, TraceCounters* c) {
    return traverseBvh<SimdKernel, false>(d, r, h, c);
}
bool traceAnyAvx512(const TraceData& d, const TraceRay& r, RawHit* h, TraceCounters* c) {
    return traverseBvh<SimdKernel, true>(d, r, h, c);
}

}  // namespace ivm
