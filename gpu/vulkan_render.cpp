#include "vulkan_render.h"

#include <vector>

namespace ivm::gpu {

Image renderVulkan(const VulkanTracer& tracer, const Camera& camera, const RenderSettings& s, RenderStats* stats,
                   BatchTiming* batch) {
    Image img;
    img.width = s.width;
    img.height = s.height;
    img.rgb.assign(3ull * s.width * s.height, 0);
    const size_t n = size_t(s.width) * s.height;
    std::vector<Ray> rays(n);
    for (uint32_t y = 0; y < s.height; ++y)
        for (uint32_t x = 0; x < s.width; ++x) rays[size_t(y) * s.width + x] = primaryRay(camera, s.width, s.height, x, y);
    std::vector<Hit> hits(n);
    BatchTiming b;
    tracer.intersect(rays.data(), n, hits.data(), &b);
    uint64_t hit_count = 0;
    for (size_t i = 0; i < n; ++i) {
        hit_count += hits[i].valid();
        shadePixel(rays[i], hits[i], s.shading, &img.rgb[3 * i]);
    }
    if (stats) {
        stats->rays = n;
        stats->hits = hit_count;
        stats->seconds = b.total_seconds;
    }
    if (batch) *batch = b;
    return img;
}

}  // namespace ivm::gpu
