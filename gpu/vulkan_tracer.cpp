#include "vulkan_tracer.h"

#include <algorithm>
#include <chrono>

#include "trace_bvh_spv.h"
#include "trace_clusters_spv.h"
#include "trace_flat_spv.h"
#include "trace_data.h"

namespace ivm::gpu {
namespace {

constexpr uint32_t kGroupSize = 64;            // local_size_x of trace_clusters.comp and trace_bvh.comp
constexpr size_t kRaysPerBatch = size_t(1) << 20;  // 64 MiB of rays, 16 MiB of hits per upload
constexpr uint32_t kNoSlot = UINT32_MAX;

// trace_clusters.comp's GpuRay and push constants.
struct GpuRay {
    double origin[4];
    float dir[3];
    float tnear, tfar;
    uint32_t valid, pad0, pad1;
};
static_assert(sizeof(GpuRay) == 64, "GpuRay must match shaders/trace_common.glsl (std430)");

// Push constants of trace_clusters.comp and trace_bvh.comp.
struct ClustersPush {
    uint32_t base, ray_count, cluster_count, record_floats, any_hit, watertight, unused;  // sized as BvhPush
};
struct BvhPush {
    uint32_t base, ray_count, record_floats, any_hit, top_node_count, watertight, cluster_count;
};
static_assert(sizeof(ClustersPush) == sizeof(BvhPush), "one push constant size for both kernels");

// The kernels push every slot a ray enters, leaves and cluster references too, so a tree of depth D
// needs 7 D + 1 entries (each level on the path leaves at most 7 siblings, the last node pushes 8).
// trace_bvh.comp's stacks (TOP_STACK, BOTTOM_STACK) and trace_flat.comp's (FLAT_STACK):
constexpr uint32_t kKernelStack = 64, kFlatStack = 128;
bool fitsStack(uint32_t depth, uint32_t entries) { return 7ull * depth + 1 <= entries; }

}  // namespace

VulkanTracer::VulkanTracer(const ivm_file& file, const Settings& settings)
    : file_(file), context_(std::make_unique<Context>()) {
    const uint64_t record_bytes = uint64_t(file.triangle_count) * file.record_floats * 4;
    const uint64_t cluster_bytes = uint64_t(file.cluster_count) * IVM_CLUS_STRIDE;
    // A BVHN of format 1 goes to trace_bvh.comp, one of format 2 to trace_flat.comp, when its depths fit
    // the kernel's stacks; otherwise (and with none) the cluster loop runs.
    const bool two_level = file.bvh && file.bvh_format == IVM_BVH_FORMAT_WIDE8 &&
                           fitsStack(file.bvh->top_depth, kKernelStack) && fitsStack(file.bvh->bottom_depth, kKernelStack);
    const bool flat = file.bvh && file.bvh_format == IVM_BVH_FORMAT_WIDE8_FLAT && fitsStack(file.bvh->top_depth, kFlatStack);
    const uint64_t bvh_bytes = two_level || flat ? uint64_t(file.bvh_element_count) * IVM_BVH_STRIDE : 0;
    const uint64_t limit = context_->device().max_storage_buffer_range;
    const struct {
        const char* name;
        uint64_t bytes;
    } sections[] = {{"IVMR", record_bytes}, {"CLUS", cluster_bytes}, {"BVHN", bvh_bytes}};
    for (const auto& sec : sections)
        if (sec.bytes > limit)
            throw GpuError(std::string("the ") + sec.name + " section (" + std::to_string(sec.bytes) +
                           " bytes) is larger than one storage buffer binding may be on " + context_->device().name +
                           " (" + std::to_string(limit) + " bytes)");
    traversal_ = settings.traversal == Traversal::kBvhn && (two_level || flat) ? Traversal::kBvhn : Traversal::kClusters;
    bvh_format_ = traversal_ == Traversal::kBvhn ? file.bvh_format : 0;
    watertight_ = settings.watertight;  // every kernel has it (shaders/watertight.glsl)
    if (bvh_format_ == IVM_BVH_FORMAT_WIDE8)
        kernel_ = context_->createKernel(kTraceBvhSpirv, sizeof kTraceBvhSpirv / 4, 7, sizeof(BvhPush));
    else if (bvh_format_ == IVM_BVH_FORMAT_WIDE8_FLAT)  // the same bindings and push constants
        kernel_ = context_->createKernel(kTraceFlatSpirv, sizeof kTraceFlatSpirv / 4, 7, sizeof(BvhPush));
    else
        kernel_ = context_->createKernel(kTraceClustersSpirv, sizeof kTraceClustersSpirv / 4, 6, sizeof(ClustersPush));
    // The payloads exactly as they lie in the mapped file.
    records_ = context_->createBuffer(record_bytes);
    records_->upload(file.records, record_bytes);
    clusters_ = context_->createBuffer(cluster_bytes);
    clusters_->upload(file.clusters, cluster_bytes);
    if (traversal_ == Traversal::kBvhn) {
        bvh_ = context_->createBuffer(bvh_bytes);
        bvh_->upload(file.bvh_elements, bvh_bytes);
    }
    // The box padding, computed by the CPU tracer's own code: not part of the file, a small extra buffer
    // beside the unrepacked sections; per cluster (scale, reach), then the top level's two numbers
    // (topBoxPad) at index 2 * cluster_count. trace_bvh.comp grows its bottom boxes by it always,
    // trace_clusters.comp its cluster boxes in the watertight mode only.
    std::vector<float> pads(2ull * file.cluster_count + 2, 0.0f);
    for (uint32_t c = 0; c < file.cluster_count; ++c) clusterBoxPad(file, c, &pads[2ull * c]);
    topBoxPad(file, pads.data(), &pads[2ull * file.cluster_count]);
    pads_ = context_->createBuffer(pads.size() * sizeof(float));
    pads_->upload(pads.data(), pads.size() * sizeof(float));
    // Watertight mode: the CPU tracer's per-cluster vertex error and top-level growth (tracer.cpp).
    std::vector<double> vertex_err(file.cluster_count + 1ull, 0.0);
    if (watertight_)
        for (uint32_t c = 0; c < file.cluster_count; ++c) {
            vertex_err[c] = clusterVertexError(file, c);
            vertex_err[file.cluster_count] = std::max(vertex_err[file.cluster_count], 2 * vertex_err[c]);
        }
    vertex_err_ = context_->createBuffer(vertex_err.size() * sizeof(double));
    vertex_err_->upload(vertex_err.data(), vertex_err.size() * sizeof(double));
}

VulkanTracer::~VulkanTracer() {
    // Buffers and the kernel go before the device they live on.
    kernel_.reset();
    records_.reset();
    clusters_.reset();
    bvh_.reset();
    pads_.reset();
    vertex_err_.reset();
}

uint32_t VulkanTracer::clusterOf(uint32_t slot) const {
    // The last cluster starting at or before the slot holds it (clusters tile the triangles in order).
    uint32_t lo = 0, hi = file_.cluster_count;
    while (hi - lo > 1) {
        const uint32_t mid = lo + (hi - lo) / 2;
        if (file_.clusters[mid].first_triangle <= slot)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

void VulkanTracer::trace(const Ray* rays, size_t count, bool any_hit, std::vector<Raw>* raw, BatchTiming* stats) const {
    const auto start = std::chrono::steady_clock::now();
    raw->resize(count);
    double kernel_seconds = 0;
    const size_t batch = std::min(count, kRaysPerBatch);
    if (count == 0) {
        if (stats) *stats = BatchTiming();
        return;
    }
    auto ray_buffer = context_->createBuffer(batch * sizeof(GpuRay));
    auto hit_buffer = context_->createBuffer(batch * sizeof(Raw));
    std::vector<GpuRay> gpu(batch);
    const double* T = file_.frame->translation;
    for (size_t first = 0; first < count; first += batch) {
        const size_t n = std::min(batch, count - first);
        for (size_t i = 0; i < n; ++i) {
            MeshFrameRay mr;
            GpuRay& g = gpu[i];
            g = GpuRay{};
            if (!toMeshFrame(rays[first + i], T, &mr)) continue;  // valid = 0
            for (int k = 0; k < 3; ++k) {
                g.origin[k] = mr.origin[k];
                g.dir[k] = mr.dir[k];
            }
            g.tnear = mr.tnear;
            g.tfar = mr.tfar;
            g.valid = 1;
        }
        ray_buffer->upload(gpu.data(), n * sizeof(GpuRay));
        const uint32_t groups = static_cast<uint32_t>((n + kGroupSize - 1) / kGroupSize);
        double s;
        if (traversal_ == Traversal::kBvhn) {
            const BvhPush push{0, static_cast<uint32_t>(n), file_.record_floats, any_hit ? 1u : 0u, file_.bvh->top_node_count,
                               watertight_ ? 1u : 0u, file_.cluster_count};
            s = kernel_->dispatch({records_.get(), clusters_.get(), bvh_.get(), ray_buffer.get(), hit_buffer.get(), pads_.get(),
                                   vertex_err_.get()},
                                  &push,
                                  groups);
        } else {
            const ClustersPush push{0, static_cast<uint32_t>(n), file_.cluster_count, file_.record_floats, any_hit ? 1u : 0u,
                                    watertight_ ? 1u : 0u, 0};
            s = kernel_->dispatch({records_.get(), clusters_.get(), ray_buffer.get(), hit_buffer.get(), pads_.get(),
                                   vertex_err_.get()},
                                  &push, groups);
        }
        kernel_seconds = (s < 0 || kernel_seconds < 0) ? -1 : kernel_seconds + s;
        hit_buffer->download(raw->data() + first, n * sizeof(Raw));
    }
    if (stats) {
        stats->kernel_seconds = kernel_seconds;
        stats->total_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
}

void VulkanTracer::intersect(const Ray* rays, size_t count, Hit* hits, BatchTiming* stats) const {
    static_assert(kRaysPerBatch / kGroupSize <= 65535, "a batch fits the minimum maxComputeWorkGroupCount");
    std::vector<Raw> raw;
    trace(rays, count, false, &raw, stats);
    for (size_t i = 0; i < count; ++i) {
        Hit h;
        if (raw[i].slot != kNoSlot) {
            h.t = raw[i].t;
            h.u = raw[i].u;
            h.v = raw[i].v;
            h.triangle = raw[i].slot;
            h.source_triangle = file_.source_triangles[h.triangle];
            h.cluster = clusterOf(h.triangle);
            geometricNormal(file_, h.triangle, h.normal);
        }
        hits[i] = h;
    }
}

void VulkanTracer::occluded(const Ray* rays, size_t count, uint8_t* occluded, BatchTiming* stats) const {
    std::vector<Raw> raw;
    trace(rays, count, true, &raw, stats);
    for (size_t i = 0; i < count; ++i) occluded[i] = raw[i].slot != kNoSlot;
}

}  // namespace ivm::gpu
