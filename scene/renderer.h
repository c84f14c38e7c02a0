// Rendering a Scene: only the effects the scene calls for are simulated (docs/RENDERING.md).
//
//   primary           always: one camera ray per pixel sample
//   shadow            punctual lights exist: one shadow ray per light per diffuse or glossy point
//   area_light        emissive triangles exist: one light sample per diffuse shading point, combined
//                     importance/correlated estimator (estimator.h)
//   environment       an environment map exists: one direction sample per diffuse shading point, same
//                     estimator with the map's approximation (band-2 SH plus its bright texels)
//   reflection        some material is a smooth metal: mirror rays
//   glossy            some material is a rough metal (glTF's GGX lobe, brdf.h): its direct light is
//                     light-sampled at every glossy point (those rays count under the lights' effects),
//                     and one reflection ray per path, drawn from the visible normals, is this effect's
//   refraction        some material has transmission: Fresnel-split reflection/refraction rays
//   ambient_occlusion only when asked (RenderOptions::ao)
//   volume            an OpenVDB volume exists: delta tracking along every ray; single scattering
// Light reaches a diffuse point only directly (no diffuse interreflection). Pixel values are a pure
// function of (scene, options, pixel): any thread count gives the same image.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>

#include "estimator.h"
#include "exr.h"
#include "scene.h"

namespace ivm::scene {

struct RenderOptions {
    uint32_t width = 640, height = 480;
    uint32_t samples = 16;  // pixel samples (each takes one sample of every light kind)
    uint64_t seed = 1;
    uint32_t threads = 0;   // 0: all cores
    Estimator estimator = Estimator::kCombined;
    bool dependent = false;  // light samples shared by all pixels (sample i uses the same numbers everywhere)
    bool jitter = true;      // pixel samples spread over the pixel; false: all through its centre
    bool ao = false;         // ambient occlusion
    uint32_t ao_samples = 1;  // AO rays per diffuse point
    double ao_distance = 0;   // 0: a tenth of the scene's diagonal
    double ao_radiance = 1;   // radiance of the ambient light that AO shadows
    uint32_t max_depth = 8;   // specular bounces
    // Progress callback (fraction done), called from worker threads under a lock; may be empty.
    std::function<void(double)> progress;
};

struct EffectStats {
    bool ran = false;
    uint64_t rays = 0;
};

struct RenderStats {
    std::map<std::string, EffectStats> effects;  // every effect name above, ran or not
    uint64_t density_lookups = 0;                 // volume: OpenVDB lookups during the render
    uint64_t openvdb_calls = 0;                   // openvdbAccessCount() difference over the render
    double seconds = 0;
    std::string json(const RenderOptions& options, const std::string& scene_path) const;
};

// Which effects the scene and options call for (the `ran` of each), before rendering.
std::map<std::string, EffectStats> selectEffects(const Scene& scene, const RenderOptions& options);

FloatImage renderScene(const Scene& scene, const RenderOptions& options, RenderStats* stats = nullptr);

// The unit direction of the camera ray through image position (px, py) in pixels (pixel centres at
// x + 0.5); the ray starts at camera.eye.
Vec3 cameraRay(const SceneCamera& camera, const RenderOptions& options, double px, double py);

// The camera used: the scene's, or one framing the scene's bounds from the +x+y+z side.
SceneCamera cameraFor(const Scene& scene, const RenderOptions& options);

}  // namespace ivm::scene
