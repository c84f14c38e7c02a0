// The scalar path: the reference kernel of traverse.h, compiled for the baseline instruction set.
#include "traverse.h"

namespace ivm {

bool traceClosestScalar(const TraceData& d, const TraceRay& r, RawHit* h, TraceCounters* c) {
    return traverseBvh<ScalarKernel, false>(d, r, h, c);
}
bool traceAnyScalar(const TraceData& d, const TraceRay& r, RawHit* h, TraceCounters* c) {
    return traverseBvh<ScalarKernel, true>(d, r, h, c);
}

}  // namespace ivm
