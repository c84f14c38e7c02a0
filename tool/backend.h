// --backend for the tracing commands: `cpu` (the reference tracer) or `vulkan` (gpu/). Header-only
// so that it compiles into the commands, which link the Vulkan backend only when it was built.
#pragma once

#include <memory>
#include <string>

#include "batch.h"
#include "diagnostics.h"
#include "exit_codes.h"
#include "ivm.h"

#ifdef IVM_HAVE_VULKAN
#include "vulkan_backend.h"
#include "vulkan_tracer.h"
#endif

namespace ivm {

inline constexpr const char* kBackendHelp =
    "cpu: the reference CPU tracer; vulkan: the Vulkan compute tracer on the first discrete GPU, else "
    "any Vulkan device (lavapipe included; IVM_VULKAN_DEVICE=N picks one); same results up to ties "
    "(default: cpu)";

#ifdef IVM_HAVE_VULKAN
using VulkanTracerPtr = std::unique_ptr<gpu::VulkanTracer>;
#else
struct VulkanTracerPtr {};
#endif

#ifdef IVM_HAVE_VULKAN
// Runs `make` (which builds a Vulkan object); on a GPU error reports why (naming `path`) and
// returns false with *exit_code set: 3 (kExitUnavailable) without Vulkan, 1 when the backend failed.
template <class Make>
bool tryVulkan(const std::string& path, int* exit_code, Make make) {
    try {
        make();
        return true;
    } catch (const gpu::GpuUnavailable& e) {
        reportError("", "the vulkan backend is unavailable", e.what(), "use --backend cpu");
        *exit_code = kExitUnavailable;
    } catch (const gpu::GpuError& e) {
        reportError(path, "the vulkan backend failed", e.what());
        *exit_code = kExitFailed;
    }
    return false;
}
#endif

// Makes the Vulkan tracer for `file`; on failure reports why (naming `path`) and returns false with
// *exit_code set: 3 (kExitUnavailable) when there is no Vulkan or the backend was not built.
inline bool openVulkanTracer(const ivm_file& file, const std::string& path, VulkanTracerPtr* out, int* exit_code,
                             bool watertight = false) {
#ifdef IVM_HAVE_VULKAN
    gpu::VulkanTracer::Settings settings;
    settings.watertight = watertight;
    return tryVulkan(path, exit_code, [&] { *out = std::make_unique<gpu::VulkanTracer>(file, settings); });
#else
    (void)file;
    (void)watertight;
    (void)path;
    (void)out;
    reportError("", "the vulkan backend is unavailable", "this ivm was built without it (needs glslc and libvulkan-dev)",
                "use --backend cpu");
    *exit_code = kExitUnavailable;
    return false;
#endif
}

// The RayQueryBackend named `backend` ("cpu" or "vulkan") for `file`; on failure as openVulkanTracer.
inline bool makeRayQueryBackend(const std::string& backend, const ivm_file& file, const BackendOptions& options,
                                const std::string& path, std::unique_ptr<RayQueryBackend>* out, int* exit_code) {
    if (backend != "vulkan") {
        *out = makeCpuBackend(file, options);
        return true;
    }
#ifdef IVM_HAVE_VULKAN
    return tryVulkan(path, exit_code, [&] { *out = gpu::makeVulkanBackend(file, options); });
#else
    VulkanTracerPtr unused;
    return openVulkanTracer(file, path, &unused, exit_code);
#endif
}

}  // namespace ivm
