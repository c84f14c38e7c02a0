// The scalar path: the reference kernel of traverse.h, compiled for the baseline instruction set.
#include "traverse.h"

namespace ivm {

bool traceClosestScalar(const TraceData& d, const Ray& r, RawHit* h, TraceCounters* c) {
    return traceRay<ScalarKernel, false>(d, r, h, c);
}
bool traceAnyScalar(const TraceData& d, const Ray& r, RawHit* h, TraceCounters* c) {
    return traceRay<ScalarKernel, true>(d, r, h, c);
}
PathProbe pathProbeScalar() { return pathProbe<ScalarKernel>(); }

}  // namespace ivm
