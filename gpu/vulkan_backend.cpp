#include "vulkan_backend.h"

#include <algorithm>
#include <vector>

#include "vulkan_tracer.h"

namespace ivm::gpu {
namespace {

// Rays converted and traced per step: bounds the host memory of Ray and Hit arrays (~120 MiB).
constexpr size_t kChunk = size_t(1) << 20;

class VulkanBackend final : public RayQueryBackend {
public:
    VulkanBackend(const ivm_file& file, const BackendOptions& options) : tracer_(file, settingsOf(options)) {}
    const char* name() const override { return "vulkan"; }
    static VulkanTracer::Settings settingsOf(const BackendOptions& options) {
        VulkanTracer::Settings s;
        s.watertight = options.watertight;
        return s;
    }
    void intersect(const RayRecord* rays, size_t count, HitRecord* hits, BatchStats* stats) override {
        run(rays, count, stats, [&](const std::vector<Ray>& r, size_t first) {
            std::vector<Hit> h(r.size());
            tracer_.intersect(r.data(), r.size(), h.data());
            uint64_t n = 0;
            for (size_t i = 0; i < r.size(); ++i) {
                hits[first + i] = toHitRecord(h[i]);
                n += h[i].valid();
            }
            return n;
        });
    }
    void occluded(const RayRecord* rays, size_t count, HitRecord* hits, BatchStats* stats) override {
        run(rays, count, stats, [&](const std::vector<Ray>& r, size_t first) {
            std::vector<uint8_t> o(r.size());
            tracer_.occluded(r.data(), r.size(), o.data());
            uint64_t n = 0;
            for (size_t i = 0; i < r.size(); ++i) {
                hits[first + i] = toOcclusionRecord(o[i] != 0);
                n += o[i];
            }
            return n;
        });
    }

private:
    template <typename Trace>
    void run(const RayRecord* rays, size_t count, BatchStats* stats, Trace&& trace) {
        uint64_t hits = 0, invalid = 0;
        std::vector<Ray> chunk;
        for (size_t first = 0; first < count; first += kChunk) {
            const size_t n = std::min(kChunk, count - first);
            chunk.resize(n);
            for (size_t i = 0; i < n; ++i) {
                chunk[i] = toRay(rays[first + i]);
                invalid += !isValidRay(rays[first + i]);
            }
            hits += trace(chunk, first);
        }
        if (stats) {
            stats->rays += count;
            stats->hits += hits;
            stats->invalid_rays += invalid;
        }
    }
    VulkanTracer tracer_;
};

}  // namespace

std::unique_ptr<RayQueryBackend> makeVulkanBackend(const ivm_file& file, const BackendOptions& options) {
    return std::make_unique<VulkanBackend>(file, options);
}

}  // namespace ivm::gpu
