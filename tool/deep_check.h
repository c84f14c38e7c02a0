// The deep checks of `ivm check`: what the converter promised about the geometry, re-proved on the
// stored values. Runs on a file that passed ivm_parse and ivm_validate(IVM_CHECK_ALL).
#pragma once

#include <vector>

#include "ivm.h"
#include "open_ivm.h"

namespace ivm {

// Findings, in triangle order, at most `limit` of each code (the count of the rest is reported as
// one info finding per code); limit 0 lists them all:
//   IVM_PLANE_THROUGH_ORIGIN  (error)   a non-degenerate triangle's plane contains its cluster origin
//                                       (CGAL exact orientation on the stored float32 coordinates)
//   IVM_FLAGS_MISMATCH        (error)   ZERO_AREA / REPEATED_INDEX disagree with the stored geometry
//   IVM_INVERSE_INACCURATE    (error)   |IVM * M - I| (max norm, exact-ish in long double) exceeds the
//                                       triangle's TERR error bound, or 1e-3 when there is no TERR
//   IVM_ILL_CONDITIONED       (warning) a triangle's error bound is above 1e-5
constexpr size_t kDefaultFindingsPerCode = 10;
std::vector<Finding> deepCheck(const ivm_file& file, size_t limit = kDefaultFindingsPerCode);

}  // namespace ivm
