// The Vulkan tracer as a RayQueryBackend (tracer/batch.h), for `ivm trace --backend vulkan`: the
// same RAYS in and HITS out as the CPU backend.
#pragma once

#include <memory>

#include "batch.h"

namespace ivm::gpu {

// Throws GpuUnavailable when there is no usable Vulkan device, GpuError when Vulkan fails.
// options.threads is not used (the device decides its parallelism).
std::unique_ptr<RayQueryBackend> makeVulkanBackend(const ivm_file& file, const BackendOptions& options);

}  // namespace ivm::gpu
