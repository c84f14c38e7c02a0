// Pictures traced by the Vulkan tracer: the same primary rays and shading as render() (render.h),
// so the picture differs from the CPU one only where a ray's closest hit does.
#pragma once

#include "render.h"
#include "vulkan_tracer.h"

namespace ivm::gpu {

// stats->seconds is the wall time of the whole batch (ray setup, uploads, kernel, readback).
Image renderVulkan(const VulkanTracer& tracer, const Camera& camera, const RenderSettings& settings,
                   RenderStats* stats = nullptr, BatchTiming* batch = nullptr);

}  // namespace ivm::gpu
