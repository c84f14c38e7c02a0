#include "tracer.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>

#include "batch.h"
#include "refine_t.h"
#include "trace_data.h"
#include "watertight_ivm.h"
#include "wide_bvh.h"

namespace ivm {
namespace {

constexpr float kInfF = std::numeric_limits<float>::infinity();

bool cpuHas(TracePath p) {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
    // Both SIMD paths use FMA (the ahead node test's fmsub, traverse_simd.h).
    if (p == TracePath::kAvx2) return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    if (p == TracePath::kAvx512)
        return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("fma");
#endif
    return p == TracePath::kScalar || p == TracePath::kAuto;
}

TracePath choosePath(TracePath requested) {
    if (requested == TracePath::kAuto) {
        if (const char* env = std::getenv("IVM_TRACER_PATH")) {
            const std::string v = env;
            if (v == "scalar") requested = TracePath::kScalar;
            if (v == "avx2") requested = TracePath::kAvx2;
            if (v == "avx512") requested = TracePath::kAvx512;
        }
    }
    if (requested != TracePath::kAuto) return cpuHas(requested) ? requested : TracePath::kScalar;
    if (cpuHas(TracePath::kAvx512)) return TracePath::kAvx512;
    if (cpuHas(TracePath::kAvx2)) return TracePath::kAvx2;
    return TracePath::kScalar;
}

}  // namespace

bool toMeshFrame(const Ray& ray, const double translation[3], MeshFrameRay* out) {
    for (int k = 0; k < 3; ++k)  // a NaN would pass every slab test and visit the whole tree
        if (!std::isfinite(ray.origin[k]) || !std::isfinite(ray.dir[k])) return false;
    if (std::isnan(ray.tnear) || std::isnan(ray.tfar) || !(ray.tnear < ray.tfar)) return false;
    for (int k = 0; k < 3; ++k) {
        out->origin[k] = ray.origin[k] - translation[k];
        out->dir[k] = static_cast<float>(ray.dir[k]);
    }
    // t is computed in float32 in the clusters: tnear is rounded to nearest, tfar down so that every
    // hit reported has t < tfar in float64 too.
    out->tnear = static_cast<float>(ray.tnear);
    out->tfar = static_cast<float>(ray.tfar);
    if (double(out->tfar) > ray.tfar) out->tfar = nextDown(out->tfar);
    return true;
}

void geometricNormal(const ivm_file& file, uint32_t slot, float normal[3]) {
    // q' is normal to the plane q'.p = 1; since q' = n / det(M) with n = (v1-v0)x(v2-v0) and
    // det(M^-1) = 1 / det(M), q' * sign(det(M^-1)) points along n.
    const bool ivm12 = file.record_format == IVM_RECORD_IVM12;
    const float* rec = file.records + static_cast<uint64_t>(slot) * file.record_floats;
    const int stride = ivm12 ? 4 : 3;
    double r[3][3], q[3];
    for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) r[j][k] = rec[j * stride + k];
    for (int k = 0; k < 3; ++k) q[k] = ivm12 ? double(rec[4 * k + 3]) : r[0][k] + r[1][k] + r[2][k];
    const double det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1]) -
                       r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0]) +
                       r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
    const double len = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
    const double s = (det < 0 ? -1.0 : 1.0) / len;
    for (int k = 0; k < 3; ++k) normal[k] = static_cast<float>(q[k] * s);
}

const char* tracePathName(TracePath path) {
    switch (path) {
    case TracePath::kScalar: return "scalar";
    case TracePath::kAvx2: return "avx2";
    case TracePath::kAvx512: return "avx512";
    default: return "auto";
    }
}

bool tracePathSupported(TracePath path) { return cpuHas(path); }

void clusterBoxPad(const ivm_file& file, uint32_t cluster, float pad[2]) {
    const bool ivm12 = file.record_format == IVM_RECORD_IVM12;
    const uint32_t floats = file.record_floats;
    const ivm_cluster& cl = file.clusters[cluster];
    double kappa = 0, reach = 0;
    for (uint32_t t = cl.first_triangle; t < cl.first_triangle + cl.triangle_count; ++t) {
        if (file.triangle_flags[t] & IVM_TRI_DEGENERATE) continue;  // in no leaf
        const float* rec = file.records + uint64_t{t} * floats;
        const int stride = ivm12 ? 4 : 3;
        double rows = 0, q1 = 0;
        for (int k = 0; k < 3; ++k) {
            // q' as intersectRecord forms it.
            const float q = ivm12 ? rec[4 * k + 3] : (rec[k] + rec[stride + k]) + rec[2 * stride + k];
            q1 += std::fabs(double(q));
            for (int r = 0; r < 3; ++r) rows += std::fabs(double(rec[r * stride + k]));
        }
        if (q1 > 0 && !ivm12) kappa = std::max(kappa, rows / q1);  // IVM12 stores q' rounded once
        for (int v = 0; v < 3; ++v) {
            const float* p = file.positions + 3ull * file.indices[3ull * t + v];
            reach = std::max(reach, double(std::fabs(p[0])) + std::fabs(p[1]) + std::fabs(p[2]));
        }
    }
    const double scale = kPadRoundings * 0x1p-24 * (1 + kappa);
    pad[0] = std::nextafter(static_cast<float>(scale), kInfF);
    pad[1] = std::nextafter(static_cast<float>(reach), kInfF);
}

void topBoxPad(const ivm_file& file, const float* cluster_pads, float pad[2]) {
    double scale = 0, reach = 0;
    for (uint32_t c = 0; c < file.cluster_count; ++c) {
        const double* o = file.clusters[c].origin;
        scale = std::max(scale, double(cluster_pads[2ull * c]));
        reach = std::max(reach, std::fabs(o[0]) + std::fabs(o[1]) + std::fabs(o[2]) + double(cluster_pads[2ull * c + 1]));
    }
    pad[0] = static_cast<float>(scale);  // already a float32
    pad[1] = std::nextafter(static_cast<float>(reach), kInfF);
}

double clusterVertexError(const ivm_file& file, uint32_t cluster) {
    const ivm_cluster& cl = file.clusters[cluster];
    double extent = 0;
    for (int k = 0; k < 3; ++k)
        extent = std::max({extent, std::fabs(double(cl.bounds_min[k])), std::fabs(double(cl.bounds_max[k]))});
    return watertightVertexError(file.frame->translation, cl.origin, extent);
}

// Everything a query reads that the Tracer owns, and the TraceData pointing into it (tracer.h state_).
struct TracerState {
    TraceData data;
    std::vector<ivm_bvh_node> own_nodes;
    std::vector<float> own_records;
    std::vector<double> origins;     // kOriginStride per cluster in the BVH's numbering (TraceData::origins)
    std::vector<float> pads;         // 2 per cluster in the BVH's numbering (trace_data.h)
    std::vector<double> vertex_err;  // watertight: 1 per cluster in the BVH's numbering; else empty
    std::vector<uint32_t> slot_of;     // built at load: BVH slot -> file slot (empty: identity)
    std::vector<uint32_t> cluster_of;  // built at load: BVH cluster -> file cluster (empty: identity)
};

Tracer::Tracer(const ivm_file& file, const Settings& settings) : file_(file), refine_t_(settings.refine_t) {
    auto state = std::make_shared<TracerState>();
    TracerState& st = *state;
    TraceData& d = st.data;
    d.ivm12 = file.record_format == IVM_RECORD_IVM12;
    d.record_floats = file.record_floats;
    d.translation = file.frame->translation;
    path_ = choosePath(settings.path);
    switch (path_) {
    case TracePath::kAvx512:
        closest_ = traceClosestAvx512;
        any_ = traceAnyAvx512;
        closest_records_ = traceClosestRecordsAvx512;
        any_records_ = traceAnyRecordsAvx512;
        break;
    case TracePath::kAvx2:
        closest_ = traceClosestAvx2;
        any_ = traceAnyAvx2;
        closest_records_ = traceClosestRecordsAvx2;
        any_records_ = traceAnyRecordsAvx2;
        break;
    default:
        closest_ = traceClosestScalar;
        any_ = traceAnyScalar;
        closest_records_ = traceClosestRecordsScalar;
        any_records_ = traceAnyRecordsScalar;
        break;
    }
    const uint32_t floats = file.record_floats;
    ivm_bvh_header header;
    if (settings.use_file_bvh && file.bvh &&
        (file.bvh_format == IVM_BVH_FORMAT_WIDE8 || file.bvh_format == IVM_BVH_FORMAT_WIDE8_FLAT)) {
        // Stored, validated (IVM_CHECK_BVH): trace the mapped bytes as they are, of either format.
        uses_file_bvh_ = true;
        d.one_level = file.bvh_format == IVM_BVH_FORMAT_WIDE8_FLAT;
        std::memcpy(&header, file.bvh, sizeof header);
        d.nodes = file.bvh_elements;
        node_count_ = file.bvh_element_count - 1;
        d.records = file.records;
        static_assert(sizeof(ivm_cluster) == 64 && offsetof(ivm_cluster, origin) == 0, "origins are strided");
        st.origins.assign(uint64_t{kOriginStride} * file.cluster_count, 0.0);
        for (uint32_t c = 0; c < file.cluster_count; ++c)
            for (int k = 0; k < 3; ++k) st.origins[uint64_t{kOriginStride} * c + k] = file.clusters[c].origin[k];
    } else {
        WideBvhSettings ws;
        ws.layout = settings.build_one_level ? BvhLayout::kOneLevel : BvhLayout::kTwoLevel;
        d.one_level = settings.build_one_level && oneLevelFits(file.cluster_count);
        ws.max_leaf_triangles = std::clamp<uint32_t>(settings.bottom_leaf_size, 1, IVM_BVH_MAX_LEAF_TRIANGLES);
        ws.bins = settings.bins;
        ws.threads = settings.threads;
        WideBvh built = buildWideBvh(bvhInputOf(file), ws);
        header = built.header();
        st.own_nodes.swap(built.elements);
        d.nodes = st.own_nodes.data();
        node_count_ = static_cast<uint32_t>(st.own_nodes.size() - 1);
        // Records in leaf order, so that a leaf is contiguous here too; slot_of maps back.
        st.slot_of.swap(built.triangle_order);
        st.own_records.resize(size_t{floats} * st.slot_of.size());
        for (size_t i = 0; i < st.slot_of.size(); ++i)
            std::memcpy(&st.own_records[i * floats], file.records + size_t{st.slot_of[i]} * floats, floats * sizeof(float));
        d.records = st.own_records.data();
        st.cluster_of.swap(built.cluster_order);
        st.origins.assign(uint64_t{kOriginStride} * st.cluster_of.size(), 0.0);
        for (size_t j = 0; j < st.cluster_of.size(); ++j)
            for (int k = 0; k < 3; ++k) st.origins[kOriginStride * j + k] = file.clusters[st.cluster_of[j]].origin[k];
    }
    d.origins = st.origins.data();
    d.hit_lookup = st.slot_of.empty() ? file.source_triangles : st.slot_of.data();
    // The box padding of each cluster (trace_data.h): its records' largest kappa and vertex reach.
    const std::vector<uint32_t>& cluster_of = st.cluster_of;
    const uint32_t bvh_clusters = static_cast<uint32_t>(st.origins.size() / kOriginStride);
    st.pads.assign(2ull * bvh_clusters, 0.0f);
    for (uint32_t j = 0; j < bvh_clusters; ++j) {
        clusterBoxPad(file, cluster_of.empty() ? j : cluster_of[j], &st.pads[2ull * j]);
        if (settings.refine_t) st.origins[uint64_t{kOriginStride} * j + 3] = refineBelow(st.pads[2ull * j + 1]);
    }
    d.pads = st.pads.data();
    if (cluster_of.empty()) {
        topBoxPad(file, st.pads.data(), d.top_pad);  // the file's BVH: pads is in file order already
    } else {
        std::vector<float> file_pads(2ull * file.cluster_count);  // topBoxPad reads file order
        for (uint32_t j = 0; j < bvh_clusters; ++j)
            std::memcpy(&file_pads[2ull * cluster_of[j]], &st.pads[2ull * j], 2 * sizeof(float));
        topBoxPad(file, file_pads.data(), d.top_pad);
    }
    if (settings.watertight) {
        // Per cluster, how far its stored corners can be from the exact ones (watertight_ivm.h), from
        // the largest |local coordinate| of its vertices (the CLUS box's).
        watertight_ = true;
        st.vertex_err.assign(bvh_clusters, 0.0);
        for (uint32_t j = 0; j < bvh_clusters; ++j) {
            st.vertex_err[j] = clusterVertexError(file, cluster_of.empty() ? j : cluster_of[j]);
            d.wt_top_pad = std::max(d.wt_top_pad, 2 * st.vertex_err[j]);
        }
        d.vertex_err = st.vertex_err.data();
    }
    top_node_count_ = header.top_node_count;
    if (!top_node_count_) node_count_ = 0;
    d.top_node_count = top_node_count_;
    for (int k = 0; k < 3; ++k) {
        bounds_lo_[k] = header.bounds_lo[k];
        bounds_hi_[k] = header.bounds_hi[k];
    }
    for (uint32_t t = 0; t < file.triangle_count; ++t) traceable_ += !(file.triangle_flags[t] & IVM_TRI_DEGENERATE);
    if (!top_node_count_) traceable_ = 0;
    state_ = std::move(state);
}

uint64_t Tracer::tracedBytes() const {
    const TracerState& st = *state_;
    return uint64_t{file_.triangle_count} * file_.record_floats * 4 + (uint64_t{node_count_} + 1) * IVM_BVH_STRIDE +
           st.origins.size() * sizeof(double) + st.slot_of.size() * 4 + st.cluster_of.size() * 4;
}

bool Tracer::worldBounds(double lo[3], double hi[3]) const {
    if (!top_node_count_) return false;
    for (int k = 0; k < 3; ++k) {
        // The float box is exact in float64; adding the translation rounds, so step out one ulp.
        lo[k] = std::nextafter(file_.frame->translation[k] + double(bounds_lo_[k]), -std::numeric_limits<double>::infinity());
        hi[k] = std::nextafter(file_.frame->translation[k] + double(bounds_hi_[k]), std::numeric_limits<double>::infinity());
    }
    return true;
}

namespace {

// A path's hit as the file names it: a BVH built at load numbers slots and clusters its own way,
// slot_of and cluster_of map them back (empty: the file's BVHN, whose numbers are the file's).
void toFileHit(const TracerState& st, const RawHit& raw, Hit* hit) {
    hit->t = raw.t;
    hit->u = raw.u;
    hit->v = raw.v;
    hit->triangle = st.slot_of.empty() ? raw.slot : st.slot_of[raw.slot];
    hit->cluster = st.cluster_of.empty() ? raw.cluster : st.cluster_of[raw.cluster];
}

constexpr size_t kTraceRun = 64;  // rays a run of traceRuns

// refine_t: whether a closest hit is nearer than its cluster's threshold (TraceData::origins; 0
// without refine_t, so never then).
bool isNearHit(const TracerState& st, const RawHit& raw) {
    return raw.slot != UINT32_MAX && raw.t < st.origins[uint64_t{kOriginStride} * raw.cluster + 3];
}
// A near hit's t again in float64 from its triangle's vertices (refine_t.h); `hit` as toFileHit filled it.
void refineNearHit(const ivm_file& file, const Ray& ray, Hit* hit) {
    MeshFrameRay mr;
    if (toMeshFrame(ray, file.frame->translation, &mr)) hit->t = refineHitT(file, hit->triangle, hit->cluster, mr, hit->t);
}

// Records [0, n) through a path's records function (traverse.h traceRecords) in runs of 64, whose
// RawHits stay in cache; prepare(raw, m) sees each run first (to fetch ahead what per_hit reads),
// per_hit(i, raw) takes ray i's and says whether it hit. Returns the hits.
template <class Prepare, class PerHit>
uint64_t traceRuns(TraceRecordsFn path, const TraceData& d, const RayRecord* rays, size_t n, Prepare&& prepare,
                   PerHit&& per_hit) {
    static_assert(sizeof(RayRecord) == 8 * sizeof(float), "a RayRecord is 8 floats");
    constexpr size_t kRun = kTraceRun;
    RawHit raw[kRun];
    uint64_t found = 0;
    for (size_t first = 0; first < n; first += kRun) {
        const size_t m = std::min(kRun, n - first);
        path(d, reinterpret_cast<const float*>(rays + first), m, raw);
        prepare(raw, m);
        for (size_t i = 0; i < m; ++i) found += per_hit(first + i, raw[i]) ? 1 : 0;
    }
    return found;
}

}  // namespace

template <bool kAnyHit>
bool Tracer::trace(const Ray& ray, Hit* hit, TraceCounters* counters) const {
    if (!top_node_count_) return false;
    const TracerState& st = *state_;
    RawHit raw;  // the ray's set-up and the traversal are the path's (traverse.h traceRay)
    if (!(kAnyHit ? any_ : closest_)(st.data, ray, &raw, counters)) return false;
    if (hit) {
        toFileHit(st, raw, hit);
        if (!kAnyHit && isNearHit(st, raw)) refineNearHit(file_, ray, hit);
    }
    return true;
}

Hit Tracer::intersectWithoutNormal(const Ray& ray, TraceCounters* counters) const {
    Hit hit;
    if (!trace<false>(ray, &hit, counters)) return Hit();
    hit.source_triangle = file_.source_triangles[hit.triangle];
    return hit;
}

Hit Tracer::intersect(const Ray& ray, TraceCounters* counters) const {
    Hit hit = intersectWithoutNormal(ray, counters);
    if (hit.valid()) geometricNormal(file_, hit.triangle, hit.normal);
    return hit;
}

uint64_t Tracer::intersectRecords(const RayRecord* rays, size_t n, HitRecord* hits) const {
    if (!top_node_count_) {
        for (size_t i = 0; i < n; ++i) hits[i] = toHitRecord(Hit());
        return 0;
    }
    const TracerState& st = *state_;
    auto fileSlot = [&](const RawHit& raw) { return st.slot_of.empty() ? raw.slot : st.slot_of[raw.slot]; };
    // refine_t: a run's near hits' triangles are fetched ahead, their index triples and then their
    // vertices, so that the run's misses overlap instead of each hit waiting for two in turn.
    bool near[kTraceRun];
    auto prepare = [&](const RawHit* raw, size_t m) {
        if (!refine_t_) return;
        for (size_t i = 0; i < m; ++i) {
            near[i] = isNearHit(st, raw[i]);
            if (near[i]) prefetchHitTriangle(file_, fileSlot(raw[i]));
        }
        for (size_t i = 0; i < m; ++i)
            if (near[i]) prefetchHitVertices(file_, fileSlot(raw[i]));
    };
    return traceRuns(closest_records_, st.data, rays, n, prepare, [&](size_t i, const RawHit& raw) {
        if (raw.slot == UINT32_MAX) {
            hits[i] = toHitRecord(Hit());
            return false;
        }
        Hit hit;  // as intersectWithoutNormal fills it
        toFileHit(st, raw, &hit);
        if (refine_t_ && near[i % kTraceRun]) refineNearHit(file_, toRay(rays[i]), &hit);
        hit.source_triangle = file_.source_triangles[hit.triangle];
        hits[i] = toHitRecord(hit);
        return true;
    });
}

uint64_t Tracer::occludedRecords(const RayRecord* rays, size_t n, HitRecord* hits) const {
    if (!top_node_count_) {
        for (size_t i = 0; i < n; ++i) hits[i] = toOcclusionRecord(false);
        return 0;
    }
    return traceRuns(any_records_, state_->data, rays, n, [](const RawHit*, size_t) {}, [&](size_t i, const RawHit& raw) {
        const bool occluded = raw.slot != UINT32_MAX;
        hits[i] = toOcclusionRecord(occluded);
        return occluded;
    });
}

bool Tracer::occluded(const Ray& ray, TraceCounters* counters) const {
    return trace<true>(ray, nullptr, counters);
}

}  // namespace ivm
