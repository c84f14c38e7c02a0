// The whole study as one JSON document: every variant on every ray set at every scale, the far sphere,
// and the timings.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace ivm::accuracy {

struct StudyOptions {
    std::vector<double> ratios = {1, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7};  // R / s
    size_t generic = 4000, grazing = 2000, parallel = 400;  // rays per scale
    int terrain_cells = 24;        // terrain of 2 x 24^2 triangles
    int sphere_subdivisions = 3;   // closed sphere of 1280 triangles
    int edge_rays = 2;             // rays per shared edge
    int far_subdivisions = 6;      // the far sphere: 81920 triangles
    int far_edge_rays = 1;
    size_t self_primaries = 1000;   // self-intersection: primary rays per scale (self_intersection.h)
    int self_rays_per_hit = 128;    // rays spawned from each hit, per offset mode
    bool timing = true;
    size_t timing_pairs = 1 << 16;  // (ray, triangle) pairs per timed batch
    int repeats = 7;                // timings are the median of this many runs
    std::string mesh_for_trace;     // a mesh file for whole-trace Mrays/s ("" : skip)
};

using Progress = std::function<void(const std::string&)>;

nlohmann::json runAccuracyStudy(const StudyOptions& options, const Progress& progress);

// The report, from the JSON document alone (report.cpp): docs/ACCURACY.md and its two plots.
std::string accuracyMarkdown(const nlohmann::json& study);
std::string frontierSvg(const nlohmann::json& study);  // error against time per test
std::string scaleSvg(const nlohmann::json& study);     // error against R/s, per variant

}  // namespace ivm::accuracy
