// The Vulkan compute tracer: closest-hit and any-hit queries over a parsed, validated .ivm file,
// with the CPU tracer's frames, triangle test and results (docs/gpu.md).
//
// The file's IVMR and CLUS payloads are copied byte for byte from the mapped file into storage
// buffers (no repacking); rays are moved into the mesh frame on the host exactly as the CPU tracer
// does (toMeshFrame) and into each cluster's frame on the device, in float64.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "ivm.h"
#include "tracer.h"
#include "vulkan_context.h"

namespace ivm::gpu {

struct BatchTiming {
    double kernel_seconds = 0;  // device time of the trace kernels (timestamps); < 0 when unknown
    double total_seconds = 0;   // wall time of the batch: ray setup, uploads, kernels, readback, hits
};

// How the kernel finds the records a ray may hit.
enum class Traversal {
    kBvhn,      // the file's BVHN: trace_bvh.comp (format 1, two levels) or trace_flat.comp (format 2)
    kClusters,  // every cluster whose CLUS box the ray enters, its records one by one: trace_clusters.comp
};

class VulkanTracer {
public:
    struct Settings {
        // Use the file's BVHN when it has one whose depths fit the kernel's stacks; kClusters forces
        // the per-cluster loop (the tests compare the two).
        Traversal traversal = Traversal::kBvhn;
        // Tracer::Settings::watertight (shaders/watertight.glsl), in either kernel: trace_bvh.comp, or
        // trace_clusters.comp for a file without a usable BVHN.
        bool watertight = false;
    };

    // Throws GpuUnavailable (no device) or GpuError. The file must outlive the tracer.
    explicit VulkanTracer(const ivm_file& file) : VulkanTracer(file, Settings()) {}
    VulkanTracer(const ivm_file& file, const Settings& settings);
    ~VulkanTracer();

    // One Hit per ray, as Tracer::intersect gives it (same t, u, v, slot, source triangle, cluster,
    // normal), up to ties between triangles at the same t, which may resolve differently.
    void intersect(const Ray* rays, size_t count, Hit* hits, BatchTiming* stats = nullptr) const;
    // 1 per ray that has any hit with tnear < t < tfar, as Tracer::occluded.
    void occluded(const Ray* rays, size_t count, uint8_t* occluded, BatchTiming* stats = nullptr) const;

    const DeviceInfo& device() const { return context_->device(); }
    Traversal traversal() const { return traversal_; }
    // The format of the BVHN traversed (IVM_BVH_FORMAT_WIDE8 or IVM_BVH_FORMAT_WIDE8_FLAT); 0 with kClusters.
    uint32_t bvhFormat() const { return bvh_format_; }
    bool watertight() const { return watertight_; }

private:
    struct Raw {  // shaders/trace_common.glsl GpuHit (std430)
        double t;     // world ray parameter, t0 + t_local as on the CPU
        float u, v;
        uint32_t slot, pad;
    };
    static_assert(sizeof(Raw) == 24, "Raw must match GpuHit in shaders/trace_common.glsl");
    void trace(const Ray* rays, size_t count, bool any_hit, std::vector<Raw>* raw, BatchTiming* stats) const;
    uint32_t clusterOf(uint32_t slot) const;

    ivm_file file_;
    std::unique_ptr<Context> context_;
    std::unique_ptr<Kernel> kernel_;
    Traversal traversal_ = Traversal::kClusters;
    uint32_t bvh_format_ = 0;
    std::unique_ptr<Buffer> records_, clusters_, bvh_;
    std::unique_ptr<Buffer> pads_;  // BVHN kernel: 2 floats per file cluster, clusterBoxPad (trace_data.h)
    std::unique_ptr<Buffer> vertex_err_;  // BVHN kernel: clusterVertexError per file cluster, then the top pad
    bool watertight_ = false;
};

}  // namespace ivm::gpu
