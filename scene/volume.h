// A participating medium from an OpenVDB density grid: extinction sigma_t(x) = density_scale *
// density(x) (trilinear in index space), scattering albedo `albedo`, isotropic phase function.
// Free paths are sampled by delta tracking (Woodcock) against the majorant density_scale * max density.
//
// This is the only file of the renderer that includes OpenVDB. Every call into it counts in
// openvdbAccessCount(), so tests can prove that a scene without a volume never touches OpenVDB.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "math.h"

namespace ivm::scene {

// Calls into OpenVDB so far in this process (grid reads, accessors, density lookups).
uint64_t openvdbAccessCount();

class Volume {
public:
    ~Volume();
    // Reads the float grid `grid` (empty: the first float grid) from a .vdb file.
    static std::unique_ptr<Volume> load(const std::string& path, const std::string& grid, double density_scale,
                                        Vec3 albedo, std::string* error);

    // World box of the active voxels.
    Vec3 lo() const { return lo_; }
    Vec3 hi() const { return hi_; }
    Vec3 albedo() const { return albedo_; }
    double majorant() const { return majorant_; }

    // Delta tracking along origin + t dir (dir unit) for t in (t0, t1): the distance of the first
    // real collision, or a value >= t1 when the ray gets through. `lookups` counts density lookups.
    double sampleCollision(Vec3 origin, Vec3 dir, double t0, double t1, Rng& rng, uint64_t* lookups) const;
    // Whether a ray segment gets through (a one-sample, unbiased estimate of transmittance).
    bool transmits(Vec3 origin, Vec3 dir, double t0, double t1, Rng& rng, uint64_t* lookups) const {
        return sampleCollision(origin, dir, t0, t1, rng, lookups) >= t1;
    }
    // The part of (t0, t1) inside the box; false when none.
    bool clip(Vec3 origin, Vec3 dir, double* t0, double* t1) const;

private:
    Volume() = default;
    struct Grid;
    std::unique_ptr<Grid> grid_;
    Vec3 lo_, hi_, albedo_;
    double scale_ = 1, majorant_ = 0;
};

}  // namespace ivm::scene
