#include "study_runner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>

#include "convert.h"
#include "self_intersection.h"
#include "simd_kernels.h"
#include "study.h"
#include "tracer.h"
#include "writer.h"

namespace ivm::accuracy {
namespace {

using nlohmann::json;

json toJson(const ErrorStats& s) { return {{"count", s.count}, {"max", s.max}, {"p999", s.p999}, {"median", s.median}}; }

json toJson(const SetResult& r) {
    json by_condition = json::array();
    for (int b = 0; b < SetResult::kConditionBins; ++b)
        by_condition.push_back({{"t_rel", toJson(r.t_rel_by_condition[b])}, {"bary", toJson(r.bary_by_condition[b])}});
    return {{"rays", r.rays},
            {"by_condition", by_condition},
            {"expected_hits", r.expected_hits},
            {"false_misses", r.false_misses},
            {"false_hits", r.false_hits},
            {"cracks", r.cracks},
            {"multiple_hits", r.multiple_hits},
            {"non_finite", r.non_finite},
            {"t_rel", toJson(r.t_rel)},
            {"bary", toJson(r.bary)},
            {"t_rel_cos", toJson(r.t_rel_cos)},
            {"t_rel_own", toJson(r.t_rel_own)},
            {"bary_own", toJson(r.bary_own)}};
}

json toJson(const SelfIntersectionResult& r) {
    return {{"primaries", r.primaries},         {"hits", r.hits},
            {"spawned", r.spawned},             {"self_hits", r.self_hits},
            {"self_hits_raw", r.self_hits_raw}, {"not_reproduced", r.not_reproduced},
            {"offset", toJson(r.offset)}};
}

// All variants over one ray set; the exact references are computed once for all of them.
json runSet(const std::vector<Variant>& variants, const TriangleSet& set, const RaySet& rays, bool exact) {
    std::vector<ExactRefs> refs;
    if (exact) refs = exactReferences(set, rays);
    json out = json::object();
    for (const Variant& v : variants) out[v.name] = toJson(evaluate(v, set, rays, exact ? &refs : nullptr));
    return out;
}

double medianOf(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

json timing(const StudyOptions& o, const Progress& progress) {
    // Pairs from a terrain at R/s = 1e3: generic rays hit their own triangle; a miss pairs the ray with
    // the triangle half the terrain away.
    const TriangleSet set = terrainAt({1e3, 1.0}, 64);
    const RaySet gen = genericRays(set, o.timing_pairs, 99);
    json out = json::object();
    std::mt19937_64 rng(5);
    for (const double rate : {0.0, 0.5, 1.0}) {
        std::vector<StudyRay> rays;
        std::vector<uint32_t> targets;
        std::uniform_real_distribution<double> u01(0, 1);
        for (size_t i = 0; i < gen.queries.size(); ++i) {
            rays.push_back(gen.queries[i].ray);
            const uint32_t t = gen.candidates[gen.queries[i].first];
            targets.push_back(u01(rng) < rate ? t : static_cast<uint32_t>((t + set.tris.size() / 2) % set.tris.size()));
        }
        const PairBatch batch = makePairBatch(set, rays, targets);
        const std::string key = rate == 0.0 ? "0" : rate == 0.5 ? "0.5" : "1";
        progress("timing at hit rate " + key);
        for (const Kernel& k : allKernels()) {
            std::vector<double> ns;
            KernelResult res;
            k.run(batch);  // warm-up
            for (int r = 0; r < o.repeats; ++r) {
                const auto t0 = std::chrono::steady_clock::now();
                res = k.run(batch);
                const auto t1 = std::chrono::steady_clock::now();
                ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / double(batch.n));
            }
            json& e = out[k.variant][k.width][key];
            e = {{"ns_per_test", medianOf(ns)}, {"measured_hit_rate", double(res.hits) / double(batch.n)},
                 {"pairs", batch.n}};
        }
    }
    return out;
}

// Whole traces through the Tracer (plain and watertight), one thread, on the far sphere: every edge and
// vertex ray from the centre, and as many random rays from points around it at random targets on it.
json wholeTrace(const StudyOptions& o, const Progress& progress) {
    progress("whole traces through the Tracer");
    const double c[3] = {148376, 1234, -223423};
    SourceMesh src;
    icosphere(c, 1000, o.far_subdivisions, &src.positions, &src.indices);
    PreparedMesh pm;
    ConvertStats stats;
    std::string error;
    json out;
    if (!prepareMesh(src, ConvertSettings(), &pm, &stats, &error)) return out;
    const std::vector<uint8_t> bytes = serializeIvm(pm, &error);
    ivm_file file;
    if (bytes.empty() || ivm_parse(bytes.data(), bytes.size(), &file, nullptr) != IVM_OK) return out;
    TriangleSet set;
    set.positions = src.positions;
    set.indices = src.indices;
    RaySet edges = edgeRays(set, c, 1, 31);
    const RaySet vertices = vertexRays(set, c);
    std::vector<Ray> closed, random;
    for (const RaySet* rs : {static_cast<const RaySet*>(&edges), &vertices})
        for (const Query& q : rs->queries) {
            Ray r;
            for (int k = 0; k < 3; ++k) {
                r.origin[k] = q.ray.o[k];
                r.dir[k] = q.ray.d[k];
            }
            closed.push_back(r);
        }
    std::mt19937_64 rng(12);
    std::normal_distribution<double> g;
    std::uniform_int_distribution<size_t> pick(0, src.indices.size() / 3 - 1);
    std::uniform_real_distribution<double> u01(0, 1);
    for (size_t i = 0; i < closed.size(); ++i) {  // from a shell at 3 radii, at a random point of a random triangle
        double a[3], la = 0;
        for (int k = 0; k < 3; ++k) {
            a[k] = g(rng);
            la += a[k] * a[k];
        }
        const size_t t = pick(rng);
        const double sq = std::sqrt(u01(rng)), w = u01(rng);
        const double b[3] = {1 - sq, sq * (1 - w), sq * w};
        Ray r;
        for (int k = 0; k < 3; ++k) {
            double target = 0;
            for (int j = 0; j < 3; ++j) target += b[j] * src.positions[3 * src.indices[3 * t + j] + k];
            r.origin[k] = c[k] + 3000 * a[k] / std::sqrt(la);
            r.dir[k] = target - r.origin[k];
        }
        random.push_back(r);
    }
    out["mesh"] = "far sphere, " + std::to_string(src.indices.size() / 3) + " triangles";
    for (const bool watertight : {false, true}) {  // Tracer::Settings::watertight: watertight_ivm.h in the tracer
        Tracer::Settings s;
        s.threads = 1;
        s.watertight = watertight;
        const Tracer tracer(file, s);
        json& e = out[watertight ? "watertight" : "plain"];
        for (const auto& [name, rays] : {std::pair<const char*, const std::vector<Ray>*>{"edges_and_vertices", &closed},
                                         {"random", &random}}) {
            std::vector<double> secs;
            uint64_t misses = 0;
            for (int rep = 0; rep < o.repeats; ++rep) {
                misses = 0;
                const auto t0 = std::chrono::steady_clock::now();
                for (const Ray& r : *rays) misses += !tracer.intersect(r).valid();
                secs.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
            }
            e[name] = {{"rays", rays->size()}, {"misses", misses}, {"mrays_per_s", double(rays->size()) / medianOf(secs) / 1e6}};
        }
    }
    return out;
}

}  // namespace

json runAccuracyStudy(const StudyOptions& o, const Progress& progress) {
    const std::vector<Variant> variants = allVariants();
    json doc;
    doc["schema"] = "ivm-accuracy/1";
    doc["variants"] = json::array();
    for (const Variant& v : variants)
        doc["variants"].push_back({{"name", v.name},
                                   {"label", v.label},
                                   {"bytes_per_triangle", v.bytes_per_triangle},
                                   {"storage", v.storage},
                                   {"stored", v.stored == Stored::kWorld32 ? "world32"
                                              : v.stored == Stored::kLocal ? "local32"
                                                                           : "local64"}});
    doc["options"] = {{"ratios", o.ratios},        {"generic", o.generic},
                      {"grazing", o.grazing},      {"parallel", o.parallel},
                      {"terrain_cells", o.terrain_cells}, {"sphere_subdivisions", o.sphere_subdivisions},
                      {"edge_rays", o.edge_rays},  {"far_subdivisions", o.far_subdivisions},
                      {"far_edge_rays", o.far_edge_rays}, {"self_primaries", o.self_primaries},
                      {"self_rays_per_hit", o.self_rays_per_hit}};
    doc["scales"] = json::array();
    for (size_t i = 0; i < o.ratios.size(); ++i) {
        const Scale scale{o.ratios[i], 1.0};
        char label[32];
        std::snprintf(label, sizeof label, "%g", scale.ratio);
        progress(std::string("R/s = ") + label);
        const TriangleSet terrain = terrainAt(scale, o.terrain_cells);
        const TriangleSet sphere = sphereAt(scale, o.sphere_subdivisions);
        json s;
        s["ratio"] = scale.ratio;
        s["terrain_triangles"] = terrain.tris.size();
        s["sphere_triangles"] = sphere.tris.size();
        s["sets"]["generic"] = runSet(variants, terrain, genericRays(terrain, o.generic, 1000 + i), true);
        s["sets"]["grazing"] = runSet(variants, terrain, grazingRays(terrain, o.grazing, 2000 + i, 1e-4, 1e-1), true);
        s["sets"]["near_parallel"] =
            runSet(variants, terrain, grazingRays(terrain, o.grazing, 5000 + i, 1e-7, 1e-4), true);
        s["sets"]["parallel"] = runSet(variants, terrain, parallelRays(terrain, o.parallel, 3000 + i), true);
        const double R = scale.ratio * scale.size;
        const double centre[3] = {R * 0.48, R * 0.6, R * -0.64};  // sphereAt's centre
        s["sets"]["edges"] = runSet(variants, sphere, edgeRays(sphere, centre, o.edge_rays, 4000 + i), false);
        s["sets"]["vertices"] = runSet(variants, sphere, vertexRays(sphere, centre), false);
        {  // re-intersection from hit points (pbrt-v4's protocol), every variant with its own spawn rule
            const RaySet primaries = spawnPrimaries(terrain, o.self_primaries, 6000 + i);
            SelfIntersectionOptions so;
            so.rays_per_hit = o.self_rays_per_hit;
            so.seed = 7000 + i;
            json& si = s["self_intersection"];
            for (const Variant& v : variants) si[v.name] = toJson(measureSelfIntersection(v, terrain, primaries, so));
        }
        doc["scales"].push_back(s);
    }
    {
        progress("far sphere");
        const TriangleSet far = farSphere(o.far_subdivisions);
        const double c[3] = {148376, 1234, -223423};
        json f;
        f["triangles"] = far.tris.size();
        f["sets"]["edges"] = runSet(variants, far, edgeRays(far, c, o.far_edge_rays, 77), false);
        f["sets"]["vertices"] = runSet(variants, far, vertexRays(far, c), false);
        doc["far_sphere"] = f;
    }
    if (o.timing) {
        doc["timing"] = timing(o, progress);
        doc["whole_trace"] = wholeTrace(o, progress);
    }
    return doc;
}

}  // namespace ivm::accuracy
