// Clean stage: classify every source triangle, drop none.
//
// A degenerate triangle keeps its slot (TSRC and the source order stay meaningful, and the tracer
// never needs to know a triangle was removed); it gets IVM_TRI_DEGENERATE plus its reasons, and
// later an all-zero record, which no ray can hit.
//
// Zero area is decided here with CGAL's exact collinearity predicate on the float64 world positions
// (what the file says). That is the source's verdict; the final say is on the stored float32 local
// coordinates, because those are what is traced: exact_check.cpp repeats the test there and flags a
// triangle that rounding flattened. Both count as zero_area (the second also in zero_area_stored);
// prepareMesh counts all reasons from the final flags.
#include <cmath>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "stages/stages.h"

namespace ivm {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;

}  // namespace

void cleanTriangles(const SourceMesh& mesh, std::vector<uint8_t>* flags) {
    const size_t n = mesh.triangleCount();
    flags->assign(n, 0);
    const double* pos = mesh.positions.data();
    const uint32_t* idx = mesh.indices.data();
    const size_t vertex_count = mesh.vertexCount();
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t t = r.begin(); t < r.end(); ++t) {
            const uint32_t a = idx[3 * t], b = idx[3 * t + 1], c = idx[3 * t + 2];
            uint8_t f = 0;
            if (a >= vertex_count || b >= vertex_count || c >= vertex_count) {
                // Importers check indices; a hand-built SourceMesh might not. Nothing to trace there.
                f = IVM_TRI_NON_FINITE;
            } else if (a == b || b == c || a == c) {
                f = IVM_TRI_REPEATED_INDEX;
            } else {
                const double* p[3] = {pos + 3ull * a, pos + 3ull * b, pos + 3ull * c};
                bool finite = true;
                for (int k = 0; k < 3; ++k)
                    for (int j = 0; j < 3; ++j) finite = finite && std::isfinite(p[k][j]);
                if (!finite) {
                    f = IVM_TRI_NON_FINITE;
                } else if (CGAL::collinear(Kernel::Point_3(p[0][0], p[0][1], p[0][2]),
                                           Kernel::Point_3(p[1][0], p[1][1], p[1][2]),
                                           Kernel::Point_3(p[2][0], p[2][1], p[2][2]))) {
                    f = IVM_TRI_ZERO_AREA;
                }
            }
            (*flags)[t] = f ? static_cast<uint8_t>(f | IVM_TRI_DEGENERATE) : 0;
        }
    });
}

}  // namespace ivm
