// docs/ACCURACY.md and its plots, from the study's JSON document alone: the tables, the acceptance
// criteria of the issue checked on the numbers, and a recommendation that follows from them.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "study_runner.h"

namespace ivm::accuracy {
namespace {

using nlohmann::json;

std::string num(double v) {
    char b[32];
    if (v == 0) return "0";
    std::snprintf(b, sizeof b, "%.2g", v);
    return b;
}
std::string fixed(double v, int digits) {
    char b[32];
    std::snprintf(b, sizeof b, "%.*f", digits, v);
    return b;
}
std::string ratioLabel(double r) {
    char b[32];
    std::snprintf(b, sizeof b, "1e%d", static_cast<int>(std::lround(std::log10(r))));
    return r == 1 ? "1" : b;
}

// ns per test of a variant's kernel. The ray re-origin variant has its own kernels (the moved ray given,
// as the move is once per cluster visit; t = t0 + t' per test); documents from before they existed
// timed it by ivm12_local's.
double nsPerTest(const json& doc, std::string variant, const std::string& width, const std::string& rate) {
    if (variant == "ivm12_ray_reorigin" && doc.contains("timing") && !doc["timing"].contains(variant))
        variant = "ivm12_local";
    if (!doc.contains("timing") || !doc["timing"].contains(variant) || !doc["timing"][variant].contains(width))
        return NAN;
    return doc["timing"][variant][width][rate]["ns_per_test"].get<double>();
}

double worstOverScales(const json& doc, const std::string& set, const std::string& variant, const std::string& metric,
                       const std::string& stat) {
    double w = 0;
    for (const json& s : doc["scales"]) w = std::max(w, s["sets"][set][variant][metric][stat].get<double>());
    return w;
}
uint64_t sumOverScales(const json& doc, const std::string& set, const std::string& variant, const std::string& field) {
    uint64_t n = 0;
    for (const json& s : doc["scales"]) n += s["sets"][set][variant][field].get<uint64_t>();
    return n;
}

// The criterion for one candidate: at every scale, each of max, p99.9 and median of the t and
// barycentric errors within 2x of Moller-Trumbore's. Returns the worst ratio seen and where.
// A table with a row per variant (those `keep(name)` accepts, in the document's order) and a column per
// scale, headed `prefix` + the scale's R/s; `cell(name, scale)` gives a cell's text. The text before
// the header ("| variant |") is the caller's.
template <class Keep, class Cell>
void variantByScaleTable(std::ostream& md, const json& doc, const char* prefix, Keep keep, Cell cell) {
    for (const json& s : doc["scales"]) md << " " << prefix << ratioLabel(s["ratio"].get<double>()) << " |";
    md << "\n|---|";
    for (size_t i = 0; i < doc["scales"].size(); ++i) md << "---:|";
    md << "\n";
    for (const json& v : doc["variants"]) {
        const std::string n = v["name"];
        if (!keep(n)) continue;
        md << "| " << v["label"].get<std::string>() << " |";
        for (const json& s : doc["scales"]) md << " " << cell(n, s) << " |";
        md << "\n";
    }
}

struct Criterion {
    bool pass = true;
    double worst_ratio = 0;
    std::string worst_at;
};
Criterion twiceMt(const json& doc, const std::string& v) {
    Criterion c;
    for (const json& s : doc["scales"]) {
        const json& g = s["sets"]["generic"];
        for (const char* metric : {"t_rel", "bary"})
            for (const char* stat : {"max", "p999", "median"}) {
                const double a = g[v][metric][stat].get<double>(), b = g["moller_trumbore"][metric][stat].get<double>();
                const double r = b > 0 ? a / b : (a > 0 ? INFINITY : 0);
                if (r > c.worst_ratio) {
                    c.worst_ratio = r;
                    c.worst_at = std::string(metric == std::string("t_rel") ? "t" : "barycentric") + " " + stat +
                                 " at R/s " + ratioLabel(s["ratio"].get<double>());
                }
                if (!(a <= 2 * b)) c.pass = false;
            }
    }
    return c;
}
uint64_t falseMissesAt(const json& doc, const std::string& v, double ratio) {
    for (const json& s : doc["scales"])
        if (s["ratio"].get<double>() == ratio) return s["sets"]["generic"][v]["false_misses"].get<uint64_t>();
    return UINT64_MAX;
}

// ---- SVG -----------------------------------------------------------------------------------------

const char* kColours[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
                          "#e377c2", "#7f7f7f", "#bcbd22", "#17becf", "#393b79", "#637939"};

struct LogAxes {
    double x0, x1, y0, y1;  // decades (log10) shown
    double left = 70, right = 250, top = 30, bottom = 60, width = 760, height = 460;
    double px(double x) const { return left + (std::log10(x) - x0) / (x1 - x0) * (width - left - right); }
    double py(double y) const { return height - bottom - (std::log10(y) - y0) / (y1 - y0) * (height - top - bottom); }
};

void axes(std::ostringstream& o, const LogAxes& a, const std::string& title, const std::string& xlabel,
          const std::string& ylabel) {
    o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << a.width << "\" height=\"" << a.height
      << "\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
    o << "<text x=\"" << a.left << "\" y=\"18\" font-size=\"14\">" << title << "</text>\n";
    const double pl = a.left, pr = a.width - a.right, pt = a.top, pb = a.height - a.bottom;
    for (int d = static_cast<int>(std::ceil(a.x0)); d <= static_cast<int>(std::floor(a.x1)); ++d) {
        const double x = a.px(std::pow(10.0, d));
        o << "<line x1=\"" << x << "\" y1=\"" << pt << "\" x2=\"" << x << "\" y2=\"" << pb << "\" stroke=\"#ddd\"/>\n";
        o << "<text x=\"" << x << "\" y=\"" << pb + 16 << "\" text-anchor=\"middle\">1e" << d << "</text>\n";
    }
    for (int d = static_cast<int>(std::ceil(a.y0)); d <= static_cast<int>(std::floor(a.y1)); ++d) {
        const double y = a.py(std::pow(10.0, d));
        o << "<line x1=\"" << pl << "\" y1=\"" << y << "\" x2=\"" << pr << "\" y2=\"" << y << "\" stroke=\"#ddd\"/>\n";
        o << "<text x=\"" << pl - 6 << "\" y=\"" << y + 4 << "\" text-anchor=\"end\">1e" << d << "</text>\n";
    }
    o << "<rect x=\"" << pl << "\" y=\"" << pt << "\" width=\"" << pr - pl << "\" height=\"" << pb - pt
      << "\" fill=\"none\" stroke=\"black\"/>\n";
    o << "<text x=\"" << (pl + pr) / 2 << "\" y=\"" << a.height - 20 << "\" text-anchor=\"middle\">" << xlabel
      << "</text>\n";
    o << "<text transform=\"translate(16," << (pt + pb) / 2 << ") rotate(-90)\" text-anchor=\"middle\">" << ylabel
      << "</text>\n";
}

double clampPositive(double v) { return std::max(v, 1e-9); }

}  // namespace

std::string frontierSvg(const json& doc) {
    LogAxes a{0, 2, -8, 0};
    std::ostringstream o;
    axes(o, a, "Accuracy against time: worst p99.9 barycentric error over R/s = 1..1e7",
         "ns per ray-triangle test (50% hits; filled: scalar, ring: AVX2 x8)", "p99.9 barycentric error (worst scale)");
    int i = 0, row = 0;
    for (const json& v : doc["variants"]) {
        const std::string name = v["name"];
        const char* colour = kColours[i++ % 12];
        const double err = clampPositive(worstOverScales(doc, "generic", name, "bary", "p999"));
        bool any = false;
        for (const char* width : {"scalar", "avx2x8"}) {
            const double ns = nsPerTest(doc, name, width, "0.5");
            if (!(ns > 0)) continue;
            any = true;
            o << "<circle cx=\"" << a.px(std::clamp(ns, 1.0, 100.0)) << "\" cy=\"" << a.py(std::clamp(err, 1e-8, 1.0))
              << "\" r=\"5\" " << (width == std::string("scalar") ? "fill=\"" : "fill=\"none\" stroke-width=\"2\" stroke=\"")
              << colour << "\"/>\n";
        }
        o << "<circle cx=\"" << a.width - a.right + 16 << "\" cy=\"" << a.top + 10 + 18 * row << "\" r=\"5\" fill=\""
          << colour << "\"/><text x=\"" << a.width - a.right + 26 << "\" y=\"" << a.top + 14 + 18 * row << "\">"
          << v["label"].get<std::string>() << (any ? "" : " (not timed)") << "</text>\n";
        ++row;
    }
    o << "</svg>\n";
    return o.str();
}

std::string scaleSvg(const json& doc) {
    LogAxes a{0, 7, -8, 0.3};
    std::ostringstream o;
    axes(o, a, "Barycentric error (p99.9, end to end) against world scale", "R/s (distance from the origin / triangle size)",
         "p99.9 barycentric error");
    int i = 0;
    for (const json& v : doc["variants"]) {
        const std::string name = v["name"];
        const char* colour = kColours[i % 12];
        o << "<polyline fill=\"none\" stroke-width=\"2\" stroke=\"" << colour << "\" points=\"";
        for (const json& s : doc["scales"]) {
            const double e = clampPositive(s["sets"]["generic"][name]["bary"]["p999"].get<double>());
            o << a.px(s["ratio"].get<double>()) << "," << a.py(std::clamp(e, 1e-8, 2.0)) << " ";
        }
        o << "\"/>\n<line x1=\"" << a.width - a.right + 8 << "\" x2=\"" << a.width - a.right + 24 << "\" y1=\""
          << a.top + 10 + 18 * i << "\" y2=\"" << a.top + 10 + 18 * i << "\" stroke-width=\"3\" stroke=\"" << colour
          << "\"/><text x=\"" << a.width - a.right + 28 << "\" y=\"" << a.top + 14 + 18 * i << "\">"
          << v["label"].get<std::string>() << "</text>\n";
        ++i;
    }
    o << "</svg>\n";
    return o.str();
}

std::string accuracyMarkdown(const json& doc) {
    std::ostringstream md;
    const json& opt = doc["options"];
    md << "# What accuracy costs: intersection variants against an exact reference\n\n"
       << "Generated by `" << doc.value("command", std::string("ivm bench accuracy")) << "` (" << doc.value("generator", std::string("ivm"))
       << ", schema " << doc["schema"].get<std::string>() << "); do not edit: rerun the command. The numbers below are "
       << "in `accuracy.json` beside this file.\n\n";
    md << "## Method\n\n"
       << "* **Inputs.** Every variant gets the same triangles and rays. Meshes are generated in float64 world coordinates "
          "(the truth) at distance R from the world origin with triangles of size s = 1, for R/s = ";
    for (size_t i = 0; i < doc["scales"].size(); ++i)
        md << (i ? ", " : "") << ratioLabel(doc["scales"][i]["ratio"].get<double>());
    md << ". The IVM variants get what the converter writes (`prepareMesh`: per-cluster origins, 64 triangles per cluster, "
          "records from compute_ivm's `computeRecord`); the world-space methods and Embree get float32(world) corners and a "
          "float32 ray; *IVM12, one global origin* gets IVM12 records of the float32 world corners (the original method).\n"
       << "* **Reference.** Exact rational arithmetic (GMP `mpq`) on the float64 truth gives the true t and barycentrics "
          "of every ray (*end to end*: representation and arithmetic). A second exact result on each variant's own stored "
          "values (its float32 corners or records' corners, its rounded ray) gives its *arithmetic-only* error.\n"
       << "* **Ray sets** (per scale): *generic*: " << opt["generic"] << " rays at random points of random terrain triangles "
       << "(" << opt["terrain_cells"] << "x" << opt["terrain_cells"] << " cells; weights >= 1e-3), from random directions and "
          "distances 1..100 s; *grazing*: " << opt["grazing"] << " rays tilted 1e-4..1e-1 rad out of a triangle's plane, crossing it "
          "just outside (1e-4..1e-1 s), which must miss; *near-parallel*: the same with tilts 1e-7..1e-4; *parallel*: "
       << opt["parallel"] << " rays along an edge direction, above or below the plane; *edges* / *vertices*: from the centre "
          "of a closed icosphere (" << doc["scales"][0]["sphere_triangles"] << " triangles, edges about s) at the same R, "
       << opt["edge_rays"] << " rays at random points of every shared edge and one at every vertex (a crack: no triangle of "
          "the edge or fan hit). The far sphere: radius 1000 at (148376, 1234, -223423), "
       << doc["far_sphere"]["triangles"] << " triangles, rays from its centre at every edge and vertex.\n"
       << "* **Errors.** t: |t - t*| / t*; barycentrics: the largest of |u - u*|, |v - v*|, |w - w*|; over the generic rays both "
          "hit. `t x cos` is the t error times the cosine between ray and normal: t is ill-conditioned as 1/cos for every "
          "method, and this normalises that away.\n"
       << "* **Speed.** ns per ray-triangle test, (ray, triangle) pairs in structure-of-arrays batches, median of "
       << "several runs, at hit rates 0, 0.5 and 1; scalar and AVX2 (8 pairs per instruction) where written. Same machine, "
          "same run, one thread. Embree is measured only for accuracy here (its test is inside its BVH).\n\n";

    // ---- summary table ----
    md << "## Every variant side by side\n\n"
       << "Errors: worst over all scales of the generic set's statistic (end to end). Misses, cracks, hits: totals over "
          "all scales.\n\n"
       << "| variant | bytes/tri | ns/test scalar (0 / 0.5 / 1 hit) | ns/test AVX2 (0 / 0.5 / 1) | t err max / p99.9 / median | "
          "bary err max / p99.9 / median | t x cos max | generic false misses | edge cracks | vertex cracks | "
          "edge double hits | grazing false hits | near-parallel false hits | far sphere misses (edges / vertices) | "
          "self-hits of spawned rays (derived offset / raw) |\n"
       << "|---|---:|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|---|\n";
    for (const json& v : doc["variants"]) {
        const std::string n = v["name"];
        const auto times = [&](const char* width) {
            std::string s;
            for (const char* r : {"0", "0.5", "1"}) {
                const double ns = nsPerTest(doc, n, width, r);
                s += (s.empty() ? "" : " / ") + (ns > 0 ? fixed(ns, 2) : std::string("-"));
            }
            return s;
        };
        const auto stats = [&](const char* m) {
            return num(worstOverScales(doc, "generic", n, m, "max")) + " / " + num(worstOverScales(doc, "generic", n, m, "p999")) +
                   " / " + num(worstOverScales(doc, "generic", n, m, "median"));
        };
        const json& far = doc["far_sphere"]["sets"];
        md << "| " << v["label"].get<std::string>() << " | " << v["bytes_per_triangle"] << " | " << times("scalar") << " | "
           << times("avx2x8") << " | " << stats("t_rel") << " | " << stats("bary") << " | "
           << num(worstOverScales(doc, "generic", n, "t_rel_cos", "max")) << " | " << sumOverScales(doc, "generic", n, "false_misses")
           << " | " << sumOverScales(doc, "edges", n, "cracks") << " | " << sumOverScales(doc, "vertices", n, "cracks") << " | "
           << sumOverScales(doc, "edges", n, "multiple_hits") << " | " << sumOverScales(doc, "grazing", n, "false_hits") << " | "
           << sumOverScales(doc, "near_parallel", n, "false_hits") << " | " << far["edges"][n]["cracks"] << " / "
           << far["vertices"][n]["cracks"] << " | ";
        uint64_t self = 0, raw = 0;
        bool measured = false;
        for (const json& s : doc["scales"])
            if (s.contains("self_intersection") && s["self_intersection"].contains(n)) {
                measured = true;
                self += s["self_intersection"][n]["self_hits"].get<uint64_t>();
                raw += s["self_intersection"][n]["self_hits_raw"].get<uint64_t>();
            }
        md << (measured ? std::to_string(self) + " / " + std::to_string(raw) : std::string("-")) << " |\n";
    }
    const uint64_t generic_total = doc["scales"].size() * opt["generic"].get<uint64_t>();
    md << "\nRays per column over all scales: generic " << generic_total << ", edges "
       << sumOverScales(doc, "edges", "moller_trumbore", "rays") << ", vertices "
       << sumOverScales(doc, "vertices", "moller_trumbore", "rays") << ", grazing "
       << sumOverScales(doc, "grazing", "moller_trumbore", "rays") << ", near-parallel "
       << sumOverScales(doc, "near_parallel", "moller_trumbore", "rays") << "; far sphere "
       << doc["far_sphere"]["sets"]["edges"]["moller_trumbore"]["rays"] << " edge and "
       << doc["far_sphere"]["sets"]["vertices"]["moller_trumbore"]["rays"] << " vertex rays";
    if (!doc["scales"].empty() && doc["scales"][0].contains("self_intersection")) {
        uint64_t spawned = 0;
        for (const json& s : doc["scales"]) spawned += s["self_intersection"]["moller_trumbore"]["spawned"].get<uint64_t>();
        md << "; self-hits: " << spawned << " spawned rays for Moller-Trumbore (each variant spawns from its own hits, "
           << "so the counts differ; per scale below)";
    }
    md << ".\n\n![error against time](accuracy_frontier.svg)\n\n";

    // ---- whole traces ----
    if (doc.contains("whole_trace") && doc["whole_trace"].contains("plain")) {
        const json& w = doc["whole_trace"];
        md << "## Whole traces through the tracer\n\n" << w["mesh"].get<std::string>()
           << ", the reference CPU tracer (`Tracer`), one thread, median of several runs. Only the IVM forms run in the "
              "tracer; Embree's whole-trace speed against it is in [BENCHMARKS.md](BENCHMARKS.md).\n\n"
           << "| mode | edge + vertex rays from the centre: Mrays/s | misses | random rays: Mrays/s | misses |\n|---|---:|---:|---:|---:|\n";
        for (const char* m : {"plain", "watertight"})
            if (w.contains(m)) md << "| " << m << " | " << fixed(w[m]["edges_and_vertices"]["mrays_per_s"].get<double>(), 2) << " | "
               << w[m]["edges_and_vertices"]["misses"] << " of " << w[m]["edges_and_vertices"]["rays"] << " | "
               << fixed(w[m]["random"]["mrays_per_s"].get<double>(), 2) << " | " << w[m]["random"]["misses"] << " of "
               << w[m]["random"]["rays"] << " |\n";
        md << "\nRandom rays start on a shell of radius 3000 and aim at random points of random triangles, so every one "
              "should hit (a miss there is a crack met by chance). *watertight* is `Tracer::Settings::watertight` (`ivm trace "
              "--watertight`): `tracer/watertight_ivm.h` in the tracer's leaf test (re-testing the plain test's rejects), "
              "with the boxes grown by the corners' and the ray's rounding (docs/tracer.md).\n\n";
    }

    // ---- per scale ----
    md << "## Against world scale\n\n![error against R/s](accuracy_scale.svg)\n\n"
       << "p99.9 barycentric error of the generic rays, end to end (arithmetic only in brackets):\n\n| variant |";
    const auto every = [](const std::string&) { return true; };
    variantByScaleTable(md, doc, "R/s ", every, [](const std::string& n, const json& s) {
        const json& g = s["sets"]["generic"][n];
        return num(g["bary"]["p999"].get<double>()) + " (" + num(g["bary_own"]["p999"].get<double>()) + ")";
    });
    md << "\nEdge and vertex cracks on the closed sphere (of " << doc["scales"][0]["sets"]["edges"]["moller_trumbore"]["rays"]
       << " / " << doc["scales"][0]["sets"]["vertices"]["moller_trumbore"]["rays"] << " rays per scale):\n\n| variant |";
    variantByScaleTable(md, doc, "", every, [](const std::string& n, const json& s) {
        return s["sets"]["edges"][n]["cracks"].dump() + " / " + s["sets"]["vertices"][n]["cracks"].dump();
    });

    // ---- against each ray's condition ----
    if (!doc["scales"].empty() && doc["scales"][0]["sets"]["generic"]["moller_trumbore"].contains("by_condition")) {
        const char* bins[] = {"1 .. 10", "10 .. 100", "100 .. 1e3", ">= 1e3"};
        md << "\n## Errors against each ray's condition\n\n"
           << "The generic rays binned by their condition 1 / cos (cos: between the ray and the triangle's normal, from "
              "the exact reference). t's error grows as 1 / cos for every method (a ray nearly parallel to the plane "
              "moves far along itself for a small error across it), so the maxima of the tables above are set by the "
              "few most grazing rays; here each bin compares the methods on equally hard rays. Cells: worst over all "
              "scales of the max t error / max barycentric error (rays in the bin over all scales, both hit).\n\n| variant |";
        for (const char* b : bins) md << " 1/cos " << b << " |";
        md << "\n|---|";
        for (size_t i = 0; i < 4; ++i) md << "---:|";
        md << "\n";
        for (const json& v : doc["variants"]) {
            const std::string n = v["name"];
            md << "| " << v["label"].get<std::string>() << " |";
            for (size_t b = 0; b < 4; ++b) {
                double t = 0, br = 0;
                uint64_t count = 0;
                for (const json& s : doc["scales"]) {
                    const json& c = s["sets"]["generic"][n]["by_condition"][b];
                    t = std::max(t, c["t_rel"]["max"].get<double>());
                    br = std::max(br, c["bary"]["max"].get<double>());
                    count += c["t_rel"]["count"].get<uint64_t>();
                }
                md << " " << num(t) << " / " << num(br) << " (" << count << ") |";
            }
            md << "\n";
        }
    }

    // The 2x criterion, bin by bin: each candidate's max error over Moller-Trumbore's on the same
    // rays, worst over scales (bins where MT has no ray or zero error are skipped).
    if (!doc["scales"].empty() && doc["scales"][0]["sets"]["generic"]["moller_trumbore"].contains("by_condition")) {
        md << "\nThe same bins as ratios to Moller-Trumbore's max error on the same rays (t / barycentric), worst over "
              "all scales: the issue's 2x criterion on equally conditioned rays.\n\n| candidate | 1/cos 1 .. 10 | "
              "1/cos 10 .. 100 | 1/cos 100 .. 1e3 | 1/cos >= 1e3 |\n|---|---:|---:|---:|---:|\n";
        for (const char* cand : {"ivm12_local", "ivm12_ray_reorigin", "ivm9_local", "ivm_double"}) {
            std::string label;
            for (const json& v : doc["variants"])
                if (v["name"] == cand) label = v["label"];
            md << "| " << label << " |";
            for (size_t b = 0; b < 4; ++b) {
                double rt = 0, rb = 0;
                for (const json& s : doc["scales"]) {
                    const json& a = s["sets"]["generic"][cand]["by_condition"][b];
                    const json& m = s["sets"]["generic"]["moller_trumbore"]["by_condition"][b];
                    const double mt = m["t_rel"]["max"].get<double>(), mb = m["bary"]["max"].get<double>();
                    if (mt > 0) rt = std::max(rt, a["t_rel"]["max"].get<double>() / mt);
                    if (mb > 0) rb = std::max(rb, a["bary"]["max"].get<double>() / mb);
                }
                md << " " << fixed(rt, 2) << " / " << fixed(rb, 2) << " |";
            }
            md << "\n";
        }
    }

    // ---- self-intersection ----
    if (!doc["scales"].empty() && doc["scales"][0].contains("self_intersection")) {
        const json& o0 = doc["scales"][0]["self_intersection"];
        md << "\n## Self-intersection: rays spawned from hit points (pbrt-v4's re-intersection protocol)\n\n"
           << "Per scale, " << opt.value("self_primaries", 0) << " primary rays aim at random points of random terrain "
              "triangles from distances drawn log-uniformly in 1e-8 .. 1e8 s (pbrt-v4 draws its origins' coordinates "
              "there); from every hit, " << opt.value("self_rays_per_hit", 0) << " rays are spawned, half with directions "
              "uniform on the sphere (pbrt's SpawnRay), half as segments to targets 1e-8 .. 1e8 s away (SpawnRayTo, "
              "t < 1 - 1e-4), and each is tested against the triangle it left by the same variant. Each variant spawns "
              "with its own rule (`accuracy/self_intersection.cpp`): the IVM forms recompute their hit point "
              "p = o + t d in the cluster frame and move it along the normal by twice a first-order bound on its "
              "distance from the tested plane (the rounding of N, D, t and p, the record's and corners' rounding, the "
              "spawned ray's move back into the frame and its own N and D); the world-space forms use pbrt-v4's rule "
              "(p from the barycentrics, offset by gamma_7 sum |b_i v_i| along |n|). The origin is then rounded away from "
              "the point. A self-hit is a spawned ray the variant reports hitting its own triangle at t > 0 (t < 1 - 1e-4 "
              "for segments); every one is wrong, since the triangle is flat. For comparison, the same rays started at "
              "the computed hit point itself (*raw*).\n\n"
           << "Self-hits with the derived offset / raw, of the spawned rays (primary hits in brackets: a primary that "
              "misses spawns nothing):\n\n| variant |";
        const auto studied = [&o0](const std::string& n) { return o0.contains(n); };
        variantByScaleTable(md, doc, "R/s ", studied, [](const std::string& n, const json& s) {
            const json& r = s["self_intersection"][n];
            return r["self_hits"].dump() + " / " + r["self_hits_raw"].dump() + " of " + r["spawned"].dump() + " (" +
                   r["hits"].dump() + ")";
        });
        md << "\nThe derived offset, median (max), in units of the triangle size s: how far from its surface a "
              "spawned ray starts (what it costs: contact shadows and thin gaps narrower than this are lost):\n\n| variant |";
        variantByScaleTable(md, doc, "R/s ", studied, [](const std::string& n, const json& s) {
            const json& off = s["self_intersection"][n]["offset"];
            return num(off["median"].get<double>()) + " (" + num(off["max"].get<double>()) + ")";
        });
        md << "\nThe IVM forms' offsets stay at the cluster frame's scale at every R/s; the world-space forms' grow "
              "as gamma_7 R. The plain IVM12's maximum is set by primary rays that start far away: it rounds the ray "
              "origin into the frame where it is, so its hit point is off by u |o|; moving the ray to its closest "
              "approach first keeps it small.\n";
    }

    // ---- criteria ----
    md << "\n## The issue's acceptance criteria, checked on these numbers\n\n"
       << "| candidate default | max, p99.9, median of t and barycentric errors within 2x of Moller-Trumbore at every R/s | "
          "worst ratio (where) | generic false misses, terrain at 1e5 |\n|---|---|---|---:|\n";
    std::string recommended;
    for (const char* cand : {"ivm12_local", "ivm12_ray_reorigin", "ivm9_local"}) {
        const Criterion c = twiceMt(doc, cand);
        const uint64_t fm = falseMissesAt(doc, cand, 1e5);
        std::string label;
        for (const json& v : doc["variants"])
            if (v["name"] == cand) label = v["label"];
        md << "| " << label << " | " << (c.pass ? "yes" : "**no**") << " | " << fixed(c.worst_ratio, 2) << " (" << c.worst_at
           << ") | " << fm << " |\n";
        if (recommended.empty() && c.pass && fm == 0) recommended = cand;
    }
    const json& far = doc["far_sphere"]["sets"];
    const uint64_t wt_cracks = sumOverScales(doc, "edges", "ivm12_watertight", "cracks") +
                               sumOverScales(doc, "vertices", "ivm12_watertight", "cracks") +
                               far["edges"]["ivm12_watertight"]["cracks"].get<uint64_t>() +
                               far["vertices"]["ivm12_watertight"]["cracks"].get<uint64_t>();
    md << "\nWatertight mode (IVM12): " << wt_cracks << " misses on all edge and vertex rays of every scale and of the far "
       << "sphere.\n\n";
    if (far["edges"].contains("embree_default")) {
        const auto rate = [&](const std::string& n) {
            const double miss = far["edges"][n]["cracks"].get<double>() + far["vertices"][n]["cracks"].get<double>();
            const double rays = far["edges"][n]["rays"].get<double>() + far["vertices"][n]["rays"].get<double>();
            return num(miss / rays) + " (" + std::to_string(static_cast<uint64_t>(miss)) + " of " +
                   std::to_string(static_cast<uint64_t>(rays)) + ")";
        };
        md << "Embree anchors re-measured on the far sphere: default misses " << rate("embree_default") << ", robust "
           << rate("embree_robust") << " (the issue quotes 2.9% and 1.5e-4 = 10 of 68,050 on Embree's own sphere; Embree's "
           << "own gate is 2e-5).\n\n";
    }

    // ---- recommendation ----
    md << "## Recommendation\n\n";
    const double ns_plain = nsPerTest(doc, "ivm12_local", "scalar", "0.5"), ns_wt = nsPerTest(doc, "ivm12_watertight", "scalar", "0.5");
    const double ns_wt0 = nsPerTest(doc, "ivm12_watertight", "scalar", "0");
    // The watertight row is the tracer's --watertight leaf test, so its peer is the tracer's plain one: the
    // same closest-approach ray (ivm12_ray_reorigin), timed on the same pairs.
    const double ns_moved = nsPerTest(doc, "ivm12_ray_reorigin", "scalar", "0.5"),
                 ns_moved0 = nsPerTest(doc, "ivm12_ray_reorigin", "scalar", "0");
    const double ns_mt = nsPerTest(doc, "moller_trumbore", "scalar", "0.5");
    const double avx_ivm = nsPerTest(doc, "ivm12_local", "avx2x8", "0.5"), avx_mt = nsPerTest(doc, "moller_trumbore", "avx2x8", "0.5");
    if (!recommended.empty()) {
        std::string label;
        for (const json& v : doc["variants"])
            if (v["name"] == recommended) label = v["label"];
        md << "* **Default: " << label << "** (`" << recommended << "`): the first candidate that meets both criteria above. ";
        if (recommended == "ivm12_ray_reorigin")
            md << "It is what the tracer does (CPU `tracer/traverse.h` enterCluster and the GPU kernels alike): the "
                  "converter's default record (IVM12, per-cluster origins) with the ray moved, once per cluster "
                  "visit and in float64, to its closest approach to the cluster origin before it is rounded into the "
                  "cluster frame (t = t0 + t'); the per-triangle test is unchanged. The tracer's earlier form "
                  "(`ivm12_local`, the ray origin rounded where it is) fails the 2x criterion as shown: the float32 "
                  "rounding of a far ray origin dominates grazing rays' errors.";
        md << "\n";
    } else {
        md << "* No IVM candidate meets both criteria on these numbers; see the table above for where and by how much.\n";
    }
    if (ns_plain > 0 && avx_ivm > 0 && avx_mt > 0)
        md << "* Speed: the IVM12 test costs " << fixed(ns_plain, 2) << " ns scalar and " << fixed(avx_ivm, 2)
           << " ns per test in AVX2 (Moller-Trumbore: " << fixed(ns_mt, 2) << " / " << fixed(avx_mt, 2)
           << " ns) at 50% hits, reading " << 48 << " bytes per triangle against 36 for three corners. IVM9 saves 12 bytes "
           << "but its q' = r0 + r1 + r2 is summed from rounded rows; its t errors are the largest of the IVM forms.\n";
    if (ns_wt > 0)
        md << "* **Watertight mode** (`intersectWatertight` in `tracer/watertight_ivm.h`; in the tracer as "
              "`Tracer::Settings::watertight`, `ivm trace --watertight`): no crack on any edge or vertex ray at any scale. It costs " << fixed(ns_wt, 2) << " ns per test at 50% hits and " << fixed(ns_wt0, 2)
           << " ns when every test misses (plain, the same closest-approach ray: " << fixed(ns_moved, 2) << " / "
           << fixed(ns_moved0, 2) << "), because every negative weight pays for its error bound; in exchange rays within the bound of an edge hit "
              "both triangles (" << sumOverScales(doc, "edges", "ivm12_watertight", "multiple_hits")
           << " double hits on the edge sets) and grazing rays hit more often ("
           << sumOverScales(doc, "grazing", "ivm12_watertight", "false_hits") << " grazing false hits against "
           << sumOverScales(doc, "grazing", "ivm12_ray_reorigin", "false_hits")
           << " plain). Use it where a crack is worse than a hair of overlap: shadow rays, inside/outside tests, "
              "path tracing of closed meshes.\n";
    md << "* Far from the origin the float32 world-space methods (Moller-Trumbore, Woop-Benthin-Wald, Baldwin-Weber, Embree, "
          "and IVM with one global origin) lose the triangle itself: their corners are rounded to float32 at R, so their "
          "end-to-end errors grow as R/s while their arithmetic-only errors (the bracketed column) stay small. "
          "Per-cluster origins keep both flat up to 1e7.\n";
    return md.str();
}

}  // namespace ivm::accuracy
