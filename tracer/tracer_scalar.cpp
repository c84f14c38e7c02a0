// The scalar path: the reference kernel of traverse.h, compiled for the baseline instruction set.
#include "traverse.h"

namespace ivm {

bool traceClosestScalar(const TraceData& d, const Ray& r, RawHit* h, TraceCounters* c) {
    return traceRay<ScalarKernel, false>(d, r, h, c);
}
bool traceAnyScalar(const TraceData& d, const Ray& r, RawHit* h, TraceCounters* c) {
    return traceRay<ScalarKernel, true>(d, r, h, c);
}
void traceClosestRecordsScalar(const TraceData& d, const float* rays, size_t n, RawHit* h) {
    traceRecords<ScalarKernel, false>(d, rays, n, h);
}
void traceAnyRecordsScalar(const TraceData& d, const float* rays, size_t n, RawHit* h) {
    traceRecords<ScalarKernel, true>(d, rays, n, h);
}
PathProbe pathProbeScalar() { return pathProbe<ScalarKernel>(); }

}  // namespace ivm
