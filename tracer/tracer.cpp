#include "tracer.h"

#include "record_intersect.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

namespace ivm {
namespace {

// Both trees are at most 40 + 33 levels deep (see bvh.cpp); a stack entry per level suffices.
constexpr int kStackSize = 128;

// Robust slab tests (Ize, "Robust BVH Ray Traversal", 2013): each exit distance is widened by
// 2 gamma(3) of its magnitude so that rounding in (bound - o) * inv_d can never cull a box the exact
// ray enters.
constexpr float kGammaF3 = 3.0f * 0x1p-24f / (1.0f - 3.0f * 0x1p-24f);
constexpr float kRobustF = 2.0f * kGammaF3;  // exit distances grow by this fraction
constexpr double kGammaD3 = 3.0 * 0x1p-53 / (1.0 - 3.0 * 0x1p-53);
constexpr double kRobustD = 2.0 * kGammaD3;

// Inverse of a direction component for slab tests. A zero component would give 0 * inf = NaN at a
// slab plane; a huge finite inverse instead gives the same in/out answer everywhere else.
template <typename T>
inline T safeInverse(T d) {
    const T tiny = T(1e-30);
    if (std::fabs(d) < tiny) d = std::signbit(d) ? -tiny : tiny;
    return T(1) / d;
}

template <typename T>
struct SlabRay {
    T o[3], inv[3];
};

// Whether the ray meets `box` within [tnear, tfar]; *entry is where it enters (clipped to tnear).
template <typename T, typename B>
inline bool slab(const SlabRay<T>& r, const B& box, T tnear, T tfar, T robust, T* entry) {
    T lo = tnear, hi = tfar;
    for (int k = 0; k < 3; ++k) {
        const T t0 = (T(box.lo[k]) - r.o[k]) * r.inv[k];
        const T t1 = (T(box.hi[k]) - r.o[k]) * r.inv[k];
        const T exit = std::max(t0, t1);
        lo = std::max(lo, std::min(t0, t1));
        hi = std::min(hi, exit + std::fabs(exit) * robust);  // outward for either sign of exit
    }
    *entry = lo;
    return lo <= hi;
}

template <typename T>
struct StackEntry {
    uint32_t node;
    T entry;  // distance at which the ray enters the node's box
};

// Tests both children of inner node `parent` and pushes those the ray enters, the nearer one last
// (popped first).
template <typename T>
inline void pushChildren(const SlabRay<T>& r, const BvhNode* nodes, uint32_t parent, T tnear, T tfar, T robust,
                         StackEntry<T>* stack, int* sp, TraceCounters* counters) {
    const uint32_t a = parent + 1, b = nodes[parent].first_or_second;
    T ea, eb;
    const bool ha = slab(r, nodes[a].box, tnear, tfar, robust, &ea);
    const bool hb = slab(r, nodes[b].box, tnear, tfar, robust, &eb);
    if (counters) counters->node_visits += 2;
    if (ha && hb) {
        if (ea <= eb) {
            stack[(*sp)++] = {b, eb};
            stack[(*sp)++] = {a, ea};
        } else {
            stack[(*sp)++] = {a, ea};
            stack[(*sp)++] = {b, eb};
        }
    } else if (ha) {
        stack[(*sp)++] = {a, ea};
    } else if (hb) {
        stack[(*sp)++] = {b, eb};
    }
}

// Rounds a float64 coordinate to float32 towards -inf (lo) or +inf (hi), plus one more ulp so that
// the float64 sum that produced it may itself have been rounded.
inline float roundDown(double v) {
    return std::nextafter(static_cast<float>(v), -std::numeric_limits<float>::infinity());
}
inline float roundUp(double v) {
    return std::nextafter(static_cast<float>(v), std::numeric_limits<float>::infinity());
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
    if (double(out->tfar) > ray.tfar) out->tfar = std::nextafter(out->tfar, -std::numeric_limits<float>::infinity());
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

Tracer::Tracer(const ivm_file& file, const Settings& settings) : file_(file) {
    ivm12_ = file.record_format == IVM_RECORD_IVM12;
    const uint32_t nc = file.cluster_count;
    std::vector<BvhBuild> builds(nc);

    BvhSettings bottom;
    bottom.max_leaf_size = std::max(1u, settings.bottom_leaf_size);
    bottom.bins = settings.bins;
    auto buildCluster = [&](uint32_t c) {
        const ivm_cluster& cl = file.clusters[c];
        std::vector<Box> boxes;
        std::vector<uint32_t> slots;
        boxes.reserve(cl.triangle_count);
        slots.reserve(cl.triangle_count);
        for (uint32_t t = cl.first_triangle; t < cl.first_triangle + cl.triangle_count; ++t) {
            if (file.triangle_flags[t] & IVM_TRI_DEGENERATE) continue;  // never hit
            Box b;
            for (int k = 0; k < 3; ++k) {
                b.lo[k] = std::numeric_limits<float>::infinity();
                b.hi[k] = -std::numeric_limits<float>::infinity();
            }
            for (int j = 0; j < 3; ++j) {
                const float* p = file.positions + 3ull * file.indices[3ull * t + j];
                for (int k = 0; k < 3; ++k) {
                    b.lo[k] = std::min(b.lo[k], p[k]);
                    b.hi[k] = std::max(b.hi[k], p[k]);
                }
            }
            boxes.push_back(b);
            slots.push_back(t);
        }
        builds[c] = buildBvh(boxes, bottom);
        for (uint32_t& o : builds[c].order) o = slots[o];  // local primitive index -> file slot
    };
    {
        tbb::task_arena arena(settings.threads ? static_cast<int>(settings.threads) : tbb::task_arena::automatic);
        arena.execute([&] {
            tbb::parallel_for(tbb::blocked_range<uint32_t>(0, nc), [&](const tbb::blocked_range<uint32_t>& r) {
                for (uint32_t c = r.begin(); c != r.end(); ++c) buildCluster(c);
            });
        });
    }

    // Concatenate in cluster order (deterministic whatever the build order was).
    trees_.resize(nc);
    std::vector<Box> top_boxes;
    std::vector<uint32_t> top_clusters;
    for (uint32_t c = 0; c < nc; ++c) {
        BvhBuild& b = builds[c];
        if (b.nodes.empty()) continue;
        const uint32_t node_base = static_cast<uint32_t>(bottom_nodes_.size());
        const uint32_t prim_base = static_cast<uint32_t>(bottom_order_.size());
        for (BvhNode n : b.nodes) {
            n.first_or_second += n.isLeaf() ? prim_base : node_base;
            bottom_nodes_.push_back(n);
        }
        bottom_order_.insert(bottom_order_.end(), b.order.begin(), b.order.end());
        trees_[c].root = node_base;
        trees_[c].node_count = static_cast<uint32_t>(b.nodes.size());
        traceable_ += static_cast<uint32_t>(b.order.size());

        const Box& local = b.nodes[0].box;
        const double* origin = file.clusters[c].origin;
        Box mesh;
        for (int k = 0; k < 3; ++k) {
            mesh.lo[k] = roundDown(origin[k] + double(local.lo[k]));
            mesh.hi[k] = roundUp(origin[k] + double(local.hi[k]));
        }
        top_boxes.push_back(mesh);
        top_clusters.push_back(c);
        std::vector<BvhNode>().swap(b.nodes);
        std::vector<uint32_t>().swap(b.order);
    }

    BvhSettings top;
    top.max_leaf_size = std::max(1u, settings.top_leaf_size);
    top.bins = settings.bins;
    BvhBuild tb = buildBvh(top_boxes, top);
    top_nodes_ = std::move(tb.nodes);
    top_order_.resize(tb.order.size());
    for (size_t i = 0; i < tb.order.size(); ++i) top_order_[i] = top_clusters[tb.order[i]];
}

bool Tracer::worldBounds(double lo[3], double hi[3]) const {
    if (top_nodes_.empty()) return false;
    const Box& b = top_nodes_[0].box;
    for (int k = 0; k < 3; ++k) {
        // The float box is exact in float64; adding the translation rounds, so step out one ulp.
        lo[k] = std::nextafter(file_.frame->translation[k] + double(b.lo[k]), -std::numeric_limits<double>::infinity());
        hi[k] = std::nextafter(file_.frame->translation[k] + double(b.hi[k]), std::numeric_limits<double>::infinity());
    }
    return true;
}

template <bool kAnyHit>
bool Tracer::traceCluster(uint32_t cluster, const float o[3], const float d[3], float tnear, float* tfar, Hit* hit,
                          TraceCounters* counters) const {
    const ClusterTree& tree = trees_[cluster];
    SlabRay<float> sr;
    for (int k = 0; k < 3; ++k) {
        sr.o[k] = o[k];
        sr.inv[k] = safeInverse(d[k]);
    }
    const uint32_t floats = file_.record_floats;
    const float* records = file_.records;
    bool found = false;
    // Both children are tested at their parent and pushed nearer last; an entry found behind the
    // closest hit so far is dropped when popped.
    StackEntry<float> stack[kStackSize];
    int sp = 0;
    float entry;
    if (counters) ++counters->node_visits;
    if (!slab(sr, bottom_nodes_[tree.root].box, tnear, *tfar, kRobustF, &entry)) return false;
    stack[sp++] = {tree.root, entry};
    while (sp > 0) {
        const StackEntry<float> top = stack[--sp];
        if (top.entry > *tfar) continue;
        const BvhNode& node = bottom_nodes_[top.node];
        if (!node.isLeaf()) {
            pushChildren(sr, bottom_nodes_.data(), top.node, tnear, *tfar, kRobustF, stack, &sp, counters);
            continue;
        }
        for (uint32_t i = node.first_or_second; i < node.first_or_second + node.count; ++i) {
            const uint32_t slot = bottom_order_[i];
            if (counters) ++counters->triangle_tests;
            RecordHit rh;
            if (intersectRecord(records + static_cast<uint64_t>(slot) * floats, ivm12_, o, d, tnear, *tfar, &rh) !=
                kRecordHit)
                continue;
            found = true;
            if (kAnyHit) return true;
            *tfar = rh.t;
            hit->t = rh.t;
            hit->u = rh.b1;
            hit->v = rh.b2;
            hit->triangle = slot;
            hit->cluster = cluster;
        }
    }
    return found;
}

template <bool kAnyHit>
bool Tracer::trace(const Ray& ray, Hit* hit, TraceCounters* counters) const {
    if (top_nodes_.empty()) return false;
    MeshFrameRay mr;
    if (!toMeshFrame(ray, file_.frame->translation, &mr)) return false;
    SlabRay<double> sr;  // mesh frame, float64
    const float* d = mr.dir;
    for (int k = 0; k < 3; ++k) {
        sr.o[k] = mr.origin[k];
        sr.inv[k] = safeInverse(ray.dir[k]);
    }
    const float tnear_f = mr.tnear;
    float tfar_f = mr.tfar;
    bool found = false;

    StackEntry<double> stack[kStackSize];
    int sp = 0;
    double entry;
    if (counters) ++counters->node_visits;
    if (!slab(sr, top_nodes_[0].box, ray.tnear, double(tfar_f), kRobustD, &entry)) return false;
    stack[sp++] = {0, entry};
    while (sp > 0) {
        const StackEntry<double> top = stack[--sp];
        if (top.entry > double(tfar_f)) continue;
        const BvhNode& node = top_nodes_[top.node];
        if (!node.isLeaf()) {
            pushChildren(sr, top_nodes_.data(), top.node, ray.tnear, double(tfar_f), kRobustD, stack, &sp, counters);
            continue;
        }
        for (uint32_t i = node.first_or_second; i < node.first_or_second + node.count; ++i) {
            const uint32_t c = top_order_[i];
            const double* origin = file_.clusters[c].origin;
            float o[3];
            for (int k = 0; k < 3; ++k) o[k] = static_cast<float>(sr.o[k] - origin[k]);
            if (counters) ++counters->cluster_visits;
            if (traceCluster<kAnyHit>(c, o, d, tnear_f, &tfar_f, hit, counters)) {
                found = true;
                if (kAnyHit) return true;
            }
        }
    }
    return found;
}

Hit Tracer::intersect(const Ray& ray, TraceCounters* counters) const {
    Hit hit;
    if (!trace<false>(ray, &hit, counters)) return Hit();
    hit.source_triangle = file_.source_triangles[hit.triangle];
    geometricNormal(file_, hit.triangle, hit.normal);
    return hit;
}

bool Tracer::occluded(const Ray& ray, TraceCounters* counters) const {
    return trace<true>(ray, nullptr, counters);
}

}  // namespace ivm
