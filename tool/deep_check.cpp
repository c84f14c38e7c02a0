#include "deep_check.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <cmath>
#include <cstdint>
#include <map>
#include <string>

namespace ivm {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;

class FindingSink {
public:
    FindingSink(std::vector<Finding>* out, size_t limit) : out_(out), limit_(limit ? limit : SIZE_MAX) {}
    void add(const char* code, const char* severity, const std::string& message, uint32_t triangle) {
        if (count_[code]++ >= limit_) return;
        out_->push_back(Finding{code, severity, message, "/triangles/" + std::to_string(triangle), 0});
    }
    void finish() {
        for (const auto& [code, n] : count_)
            if (n > limit_)
                out_->push_back(Finding{code, "info", std::to_string(n - limit_) + " more " + code + " findings not listed",
                                        "/triangles", 0});
    }

private:
    std::vector<Finding>* out_;
    size_t limit_;
    std::map<std::string, size_t> count_;
};

}  // namespace

std::vector<Finding> deepCheck(const ivm_file& f, size_t limit) {
    std::vector<Finding> findings;
    FindingSink sink(&findings, limit);
    const Point origin(0, 0, 0);
    for (uint32_t t = 0; t < f.triangle_count; ++t) {
        const uint32_t* idx = f.indices + 3u * t;
        const uint8_t flags = f.triangle_flags[t];
        const float* p[3] = {f.positions + 3u * idx[0], f.positions + 3u * idx[1], f.positions + 3u * idx[2]};
        const bool repeated = idx[0] == idx[1] || idx[1] == idx[2] || idx[0] == idx[2];
        if (repeated != ((flags & IVM_TRI_REPEATED_INDEX) != 0))
            sink.add("IVM_FLAGS_MISMATCH", "error", "REPEATED_INDEX flag disagrees with the triangle's indices", t);
        if (flags & IVM_TRI_DEGENERATE) continue;  // zero record, never hit; nothing more to prove

        // float -> double is exact, so the predicates decide on exactly the stored values.
        const Point a(p[0][0], p[0][1], p[0][2]), b(p[1][0], p[1][1], p[1][2]), c(p[2][0], p[2][1], p[2][2]);
        if (CGAL::collinear(a, b, c)) {
            sink.add("IVM_FLAGS_MISMATCH", "error", "zero-area triangle is not flagged degenerate", t);
            continue;
        }
        if (CGAL::orientation(a, b, c, origin) == CGAL::COPLANAR) {
            sink.add("IVM_PLANE_THROUGH_ORIGIN", "error", "the triangle's plane passes through its cluster origin", t);
            continue;
        }

        // Residual of IVM * M against the identity. Each product term is formed in long double
        // (64-bit mantissa) from float inputs, so the residual itself is accurate to ~1e-19 relative.
        const float* rec = f.records + static_cast<uint64_t>(t) * f.record_floats;
        const uint32_t row_stride = f.record_floats == IVM_RECORD_IVM12_FLOATS ? 4u : 3u;
        long double worst = 0;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) {
                long double s = 0;
                for (int k = 0; k < 3; ++k)
                    s += static_cast<long double>(rec[i * row_stride + k]) * static_cast<long double>(p[j][k]);
                worst = std::max(worst, std::fabs(s - (i == j ? 1.0L : 0.0L)));
            }
        const double bound = f.error_bounds ? f.error_bounds[t] : 1e-3;
        if (!(static_cast<double>(worst) <= bound)) {
            sink.add("IVM_INVERSE_INACCURATE", "error",
                     "|IVM * M - I| = " + std::to_string(static_cast<double>(worst)) + " exceeds its bound " +
                         std::to_string(bound),
                     t);
        }
        if (f.error_bounds && f.error_bounds[t] > 1e-5f)
            sink.add("IVM_ILL_CONDITIONED", "warning",
                     "error bound " + std::to_string(f.error_bounds[t]) + " is above 1e-5", t);
    }
    sink.finish();
    return findings;
}

}  // namespace ivm
