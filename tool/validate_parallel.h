// ivm_validate on all of TBB's threads, for the writer's check of its own output and for opening a
// file (openIvm: `ivm check`, the tracer's load, scenes).
#pragma once

#include <cstdint>

#include "ivm.h"

namespace ivm {

// ivm_validate(file, checks, diag): the same result and the same diagnostic for every file, with the
// checks run as groups at once and the BVH check's ranges on all threads (ivm_validate_parallel).
ivm_result validateInParallel(const ivm_file& file, uint32_t checks, ivm_diagnostic* diag);

}  // namespace ivm
