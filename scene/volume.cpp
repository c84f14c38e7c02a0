// OpenVDB density grid and delta tracking (see volume.h).
#include "volume.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

#include <openvdb/openvdb.h>
#include <openvdb/tools/Count.h>
#include <openvdb/tools/Interpolation.h>

namespace ivm::scene {
namespace {
std::atomic<uint64_t> g_openvdb_calls{0};
}

uint64_t openvdbAccessCount() { return g_openvdb_calls.load(); }

struct Volume::Grid {
    openvdb::FloatGrid::Ptr grid;
};

Volume::~Volume() = default;

std::unique_ptr<Volume> Volume::load(const std::string& path, const std::string& name, double density_scale,
                                     Vec3 albedo, std::string* error) {
    ++g_openvdb_calls;
    openvdb::initialize();
    std::unique_ptr<Volume> v(new Volume());
    try {
        openvdb::io::File file(path);
        file.open();
        openvdb::GridBase::Ptr base;
        if (name.empty()) {
            for (auto it = file.beginName(); it != file.endName(); ++it) {
                openvdb::GridBase::Ptr g = file.readGrid(it.gridName());
                if (g->isType<openvdb::FloatGrid>()) {
                    base = g;
                    break;
                }
            }
            if (!base) {
                *error = "the file has no float grid";
                return nullptr;
            }
        } else {
            if (!file.hasGrid(name)) {
                *error = "the file has no grid named '" + name + "'";
                return nullptr;
            }
            base = file.readGrid(name);
        }
        file.close();
        v->grid_.reset(new Grid{openvdb::gridPtrCast<openvdb::FloatGrid>(base)});
        if (!v->grid_->grid) {
            *error = "grid '" + base->getName() + "' is not a float grid";
            return nullptr;
        }
    } catch (const std::exception& e) {
        *error = std::string("cannot read the OpenVDB file (") + e.what() + ")";
        return nullptr;
    }
    const openvdb::FloatGrid& g = *v->grid_->grid;
    const openvdb::CoordBBox box = g.evalActiveVoxelBoundingBox();
    if (box.empty()) {
        *error = "the density grid has no active voxels";
        return nullptr;
    }
    const openvdb::math::MinMax<float> range = openvdb::tools::minMax(g.tree(), /*threaded=*/false);
    const float lo_value = range.min(), hi_value = range.max();
    if (!(lo_value >= 0) || !std::isfinite(hi_value)) {
        *error = "the density grid has negative or non-finite values";
        return nullptr;
    }
    // World box of the index box widened by one voxel (trilinear filtering reaches that far).
    v->lo_ = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
              std::numeric_limits<double>::infinity()};
    v->hi_ = -v->lo_;
    for (int corner = 0; corner < 8; ++corner) {
        const openvdb::Vec3d ip((corner & 1 ? box.max().x() + 1 : box.min().x() - 1),
                                (corner & 2 ? box.max().y() + 1 : box.min().y() - 1),
                                (corner & 4 ? box.max().z() + 1 : box.min().z() - 1));
        const openvdb::Vec3d wp = g.transform().indexToWorld(ip);
        for (int k = 0; k < 3; ++k) {
            v->lo_[k] = std::min(v->lo_[k], wp[k]);
            v->hi_[k] = std::max(v->hi_[k], wp[k]);
        }
    }
    v->scale_ = density_scale;
    v->albedo_ = albedo;
    v->majorant_ = density_scale * std::max(0.0f, hi_value);
    return v;
}

bool Volume::clip(Vec3 o, Vec3 d, double* t0, double* t1) const {
    for (int k = 0; k < 3; ++k) {
        const double inv = 1.0 / d[k];
        double a = (lo_[k] - o[k]) * inv, b = (hi_[k] - o[k]) * inv;
        if (a > b) std::swap(a, b);
        if (std::isnan(a) || std::isnan(b)) {  // parallel to the slab
            if (o[k] < lo_[k] || o[k] > hi_[k]) return false;
            continue;
        }
        *t0 = std::max(*t0, a);
        *t1 = std::min(*t1, b);
    }
    return *t0 < *t1;
}

double Volume::sampleCollision(Vec3 o, Vec3 d, double t0, double t1, Rng& rng, uint64_t* lookups) const {
    double a = t0, b = t1;
    if (majorant_ <= 0 || !clip(o, d, &a, &b)) return t1;
    ++g_openvdb_calls;
    openvdb::FloatGrid::ConstAccessor accessor = grid_->grid->getConstAccessor();
    const openvdb::math::Transform& xf = grid_->grid->transform();
    double t = a;
    for (;;) {
        t -= std::log(1 - rng.next()) / majorant_;
        if (t >= b) return t1;
        const Vec3 p = o + d * t;
        const openvdb::Vec3d ip = xf.worldToIndex(openvdb::Vec3d(p.x, p.y, p.z));
        const double density = scale_ * openvdb::tools::BoxSampler::sample(accessor, ip);
        ++g_openvdb_calls;
        if (lookups) ++*lookups;
        if (rng.next() * majorant_ < density) return t;
    }
}

}  // namespace ivm::scene
