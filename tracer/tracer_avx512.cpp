// The AVX-512 path (compiled with -mavx512f -mavx512vl, FMA contraction off): traverse.h over
// SimdKernel with its compares going straight into mask registers and its directed roundings in
// one instruction.
#define IVM_SIMD_AVX512 1
#include "traverse_simd.h"

namespace ivm {

bool traceClosestAvx512(const TraceData& d, const Ray& r, RawHit* h, TraceCounters* c) {
    return traceRay<SimdKernel, false>(d, r, h, c);
}
bool traceAnyAvx512(const TraceData& d, const Ray& r, RawHit* h, TraceCounters* c) {
    return traceRay<SimdKernel, true>(d, r, h, c);
}
void traceClosestRecordsAvx512(const TraceData& d, const float* rays, size_t n, RawHit* h) {
    traceRecords<SimdKernel, false>(d, rays, n, h);
}
void traceAnyRecordsAvx512(const TraceData& d, const float* rays, size_t n, RawHit* h) {
    traceRecords<SimdKernel, true>(d, rays, n, h);
}
PathProbe pathProbeAvx512() { return pathProbe<SimdKernel>(); }

}  // namespace ivm
