// The AVX2 path (this file is compiled with -mavx2, without FMA): traverse.h over SimdKernel.
#include "traverse_simd.h"

namespace ivm {

bool traceClosestAvx2(const TraceData& d, const Ray& r, RawHit* h, TraceCounters* c) {
    return traceRay<SimdKernel, false>(d, r, h, c);
}
bool traceAnyAvx2(const TraceData& d, const Ray& r, RawHit* h, TraceCounters* c) {
    return traceRay<SimdKernel, true>(d, r, h, c);
}
void traceClosestRecordsAvx2(const TraceData& d, const float* rays, size_t n, RawHit* h) {
    traceRecords<SimdKernel, false>(d, rays, n, h);
}
void traceAnyRecordsAvx2(const TraceData& d, const float* rays, size_t n, RawHit* h) {
    traceRecords<SimdKernel, true>(d, rays, n, h);
}
PathProbe pathProbeAvx2() { return pathProbe<SimdKernel>(); }

}  // namespace ivm
