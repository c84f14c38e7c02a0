// The combined estimator measured (docs/RENDERING.md): RMSE against a high-sample reference for
// importance sampling alone, correlated sampling alone and their combination, at equal samples and at
// equal time, with independent and dependent light samples, on four generated scenes: a square area
// light over a ground plane without and with occluders, and an environment map (sky gradient plus a
// sun) without and with occluders. Pixel samples go through pixel centres (no jitter), so the only
// noise measured is the estimator's. Prints JSON on stdout and a Markdown table on stderr; with
// --images DIR writes PNG pictures there.
//
// Each RMSE is the root of the mean squared error over --seeds renders with different seeds (one
// realisation is a noisy statistic, especially with dependent samples, whose error is one shared
// sample set), with its standard error over seeds; "MSE / combined MSE" compares each estimator with
// the combination seed by seed (the same seed draws the same light samples for all three), which is
// far steadier than comparing two RMSEs. Times: --runs rounds of the first seed's render, the three
// estimators taking turns (in rotated order); the time column is the median wall time, the time ratio the median (and
// quartiles) of the per-round ratios of CPU seconds. Equal time is given
// two ways: RMSE x sqrt(time / combined time) (MSE x time, the usual efficiency measure: continuous,
// so timing noise moves it a little instead of by whole samples) and the integer sample count each
// estimator affords in the combined estimator's time, rendered.
//
// Usage: bench_scenes [--size W H] [--samples N] [--reference-samples N] [--runs R] [--seeds K] [--images DIR]
//                     [--only NAME]   (only the scenes whose name contains NAME)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <sys/resource.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "environment.h"
#include "exr.h"
#include "output.h"
#include "renderer.h"
#include "scene.h"
#include "support/scene_builder.h"
#include "writer.h"

namespace {

using namespace ivm;
using scene::Estimator;
namespace fs = std::filesystem;

std::string writeGround(const std::string& dir, const std::string& name, bool light, bool occluders) {
    test::SceneBuilder b;
    test::GltfMaterial ground;
    ground.base = {0.6, 0.6, 0.6};
    b.node(b.quad({-4, 0, -4}, {0, 0, 8}, {8, 0, 0}, b.material(ground)));
    if (light) {
        test::GltfMaterial emitter;
        emitter.base = {0, 0, 0};
        emitter.emissive = {1, 0.9, 0.8};
        emitter.emissive_strength = 6;
        b.node(b.quad({-0.6, 1.5, -0.6}, {1.2, 0, 0}, {0, 0, 1.2}, b.material(emitter)));
    }
    if (occluders) {
        test::GltfMaterial red, blue;
        red.base = {0.7, 0.2, 0.2};
        blue.base = {0.2, 0.3, 0.7};
        b.node(b.box({-0.9, 0, -0.3}, {-0.4, 0.6, 0.2}, b.material(red)));
        b.node(b.box({0.3, 0, 0.2}, {0.7, 0.35, 0.9}, b.material(blue)));
        b.node(b.box({0.1, 0, -1.2}, {0.4, 0.9, -0.9}, b.material(blue)));
    }
    b.camera({0, 2.6, 3.2}, {0, 0, 0}, {0, 1, 0}, 45);
    return b.write(dir, name);
}

// Sky: a vertical gradient, optionally plus a sun of radius 10 degrees; 128 x 64 texels.
std::string writeSky(const std::string& dir, bool sun_disc) {
    scene::FloatImage img;
    img.width = 128;
    img.height = 64;
    const scene::Vec3 sun = scene::normalized({0.5, 0.75, 0.3});
    for (uint32_t y = 0; y < img.height; ++y)
        for (uint32_t x = 0; x < img.width; ++x) {
            const double theta = scene::kPi * (y + 0.5) / img.height, phi = 2 * scene::kPi * (x + 0.5) / img.width - scene::kPi;
            const scene::Vec3 d{std::sin(theta) * std::sin(phi), std::cos(theta), -std::sin(theta) * std::cos(phi)};
            const double up = std::max(0.0, d.y);
            scene::Vec3 c{0.25 + 0.35 * up, 0.35 + 0.4 * up, 0.5 + 0.6 * up};
            if (sun_disc && scene::dot(d, sun) > std::cos(10 * scene::kPi / 180)) c = c + scene::Vec3{12, 11, 9};
            img.rgb.push_back(float(c.x));
            img.rgb.push_back(float(c.y));
            img.rgb.push_back(float(c.z));
        }
    const std::vector<uint8_t> bytes = scene::encodeExr(img);
    const std::string path = dir + (sun_disc ? "/sun_sky.exr" : "/sky.exr");
    std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
    return path;
}

double mse(const scene::FloatImage& a, const scene::FloatImage& ref) {
    double s = 0;
    for (size_t i = 0; i < a.rgb.size(); ++i) s += (double(a.rgb[i]) - ref.rgb[i]) * (double(a.rgb[i]) - ref.rgb[i]);
    return s / a.rgb.size();
}

// The mean squared error of one render per seed (1, 2, ..., seeds); the first seed's render is
// `first` (already made).
std::vector<double> msePerSeed(const scene::Scene& s, scene::RenderOptions o, const scene::FloatImage& first,
                               const scene::FloatImage& reference, int seeds) {
    std::vector<double> m = {mse(first, reference)};
    for (int k = 1; k < seeds; ++k) {
        o.seed = 1 + uint64_t(k);
        m.push_back(mse(scene::renderScene(s, o), reference));
    }
    return m;
}

double mean(const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return s / double(v.size());
}

// The standard error of the mean of v (0 for one value).
double standardError(const std::vector<double>& v) {
    if (v.size() < 2) return 0;
    const double m = mean(v);
    double s = 0;
    for (double x : v) s += (x - m) * (x - m);
    return std::sqrt(s / double(v.size() - 1) / double(v.size()));
}

// RMSE over seeds (the root of the mean of the per-seed MSEs) and its standard error (delta method:
// se(sqrt(m)) = se(m) / (2 sqrt(m))).
double rmseOf(const std::vector<double>& m) { return std::sqrt(mean(m)); }
double rmseError(const std::vector<double>& m) {
    const double r = rmseOf(m);
    return r > 0 ? standardError(m) / (2 * r) : 0;
}

// mean(a) / mean(b) over paired seeds (a_k, b_k from the same seed, i.e. the same light samples in
// dependent mode), and its standard error by the delta method: se of mean(a_k - R b_k) / mean(b).
void pairedRatio(const std::vector<double>& a, const std::vector<double>& b, double* ratio, double* error) {
    const double mb = mean(b);
    *ratio = mb > 0 ? mean(a) / mb : 0;
    std::vector<double> r;
    for (size_t k = 0; k < a.size(); ++k) r.push_back(a[k] - *ratio * b[k]);
    *error = mb > 0 ? standardError(r) / mb : 0;
}

// The q-quantile of v (linear between order statistics); 0.5 is the median.
double quantile(std::vector<double> v, double q) {
    std::sort(v.begin(), v.end());
    const double at = q * double(v.size() - 1);
    const size_t i = size_t(at);
    return i + 1 < v.size() ? v[i] + (at - double(i)) * (v[i + 1] - v[i]) : v.back();
}
double median(const std::vector<double>& v) { return quantile(v, 0.5); }

// CPU seconds of this process (user + system, all threads): on a machine shared with other jobs it
// counts the work of a render rather than the time others took the cores away.
double cpuSeconds() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

void writePng(const scene::FloatImage& img, const std::string& path) {
    std::vector<uint8_t> bytes;
    std::string error;
    if (!scene::encodeImage(img, path, &bytes, &error) || writeFileAtomic(path, bytes, true, &error) != WriteStatus::kOk)
        std::fprintf(stderr, "bench_scenes: %s: %s\n", path.c_str(), error.c_str());
}

}  // namespace

int main(int argc, char** argv) {
    uint32_t width = 96, height = 72, samples = 16, reference_samples = 2048;
    int runs = 3, seeds = 1;
    std::string images, only;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--size" && i + 2 < argc) {
            width = uint32_t(std::atoi(argv[++i]));
            height = uint32_t(std::atoi(argv[++i]));
        } else if (a == "--samples" && i + 1 < argc) {
            samples = uint32_t(std::atoi(argv[++i]));
        } else if (a == "--reference-samples" && i + 1 < argc) {
            reference_samples = uint32_t(std::atoi(argv[++i]));
        } else if (a == "--runs" && i + 1 < argc) {
            runs = std::max(1, std::atoi(argv[++i]));
        } else if (a == "--seeds" && i + 1 < argc) {
            seeds = std::max(1, std::atoi(argv[++i]));
        } else if (a == "--images" && i + 1 < argc) {
            images = argv[++i];
        } else if (a == "--only" && i + 1 < argc) {
            only = argv[++i];
        } else {
            std::fprintf(stderr, "usage: bench_scenes [--size W H] [--samples N] [--reference-samples N] [--runs R] [--seeds K] [--images DIR] [--only NAME]\n");
            return 2;
        }
    }
    const fs::path dir = fs::temp_directory_path() / ("ivm_bench_scenes_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    writeSky(dir.string(), false);
    writeSky(dir.string(), true);
    // The glTF file name (relative to the scene file) of the ground without a light.
    const auto geometry = [](const std::string& d, const std::string& name, bool occluders) {
        return fs::path(writeGround(d, name, false, occluders)).filename().string();
    };
    struct Case {
        const char* name;
        std::string path;
    };
    std::vector<Case> cases = {
        {"area light, unoccluded", writeGround(dir.string(), "area_open", true, false)},
        {"area light, occluders", writeGround(dir.string(), "area_boxes", true, true)},
        {"sky, unoccluded", test::writeSceneFile(dir.string(), "env_open", geometry(dir.string(), "env_open_geo", false), "sky.exr", 1.0, "", 0)},
        {"sky, occluders", test::writeSceneFile(dir.string(), "env_boxes", geometry(dir.string(), "env_boxes_geo", true), "sky.exr", 1.0, "", 0)},
        {"sky with sun, unoccluded", test::writeSceneFile(dir.string(), "sun_open", geometry(dir.string(), "sun_open_geo", false), "sun_sky.exr", 1.0, "", 0)},
        {"sky with sun, occluders", test::writeSceneFile(dir.string(), "sun_boxes", geometry(dir.string(), "sun_boxes_geo", true), "sun_sky.exr", 1.0, "", 0)},
    };
    nlohmann::ordered_json out;
    out["generator"] = "bench_scenes";
    out["width"] = width;
    out["height"] = height;
    out["samples"] = samples;
    out["reference_samples"] = reference_samples;
    out["runs"] = runs;
    out["seeds"] = seeds;
    out["threads"] = "all cores";
    std::string table = "| scene | light samples | estimator | RMSE, " + std::to_string(samples) +
                        " samples (± s.e.) | MSE / combined MSE (paired ± s.e.) | time (s) | CPU time / combined (quartiles) | "
                        "RMSE at the combined time (RMSE x sqrt(time ratio)) | samples at equal time | RMSE at equal time "
                        "(measured) | importance RMSE / this RMSE |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const Case& c : cases) {
        if (!only.empty() && std::string(c.name).find(only) == std::string::npos) continue;
        scene::Scene s;
        std::string error;
        if (!scene::loadScene(c.path, &s, &error)) {
            std::fprintf(stderr, "bench_scenes: %s: %s\n", c.path.c_str(), error.c_str());
            return 1;
        }
        scene::RenderOptions o;
        o.width = width;
        o.height = height;
        o.jitter = false;
        // The reference: the combined estimator (unbiased, like the others) with many samples and its own seed.
        o.samples = reference_samples;
        o.seed = 999;
        o.estimator = Estimator::kCombined;
        const scene::FloatImage reference = scene::renderScene(s, o);
        const std::string slug = [&] {
            std::string t = c.name;
            for (char& ch : t) ch = std::isalnum(static_cast<unsigned char>(ch)) ? ch : '_';
            t.erase(std::unique(t.begin(), t.end(), [](char a, char b) { return a == '_' && b == '_'; }), t.end());
            return t;
        }();
        if (!images.empty()) writePng(reference, images + "/" + slug + "_reference.png");
        nlohmann::ordered_json jc;
        jc["scene"] = c.name;
        for (bool dependent : {false, true}) {
            o.dependent = dependent;
            o.seed = 1;
            o.samples = samples;
            struct Row {
                Estimator e;
                std::vector<double> mse;     // per seed, equal samples
                std::vector<double> seconds;  // per timing round, wall
                std::vector<double> ratio;    // per timing round: CPU seconds / the combined estimator's
            };
            std::vector<Row> rows;
            for (Estimator e : {Estimator::kImportance, Estimator::kCorrelated, Estimator::kCombined}) {
                o.estimator = e;
                const scene::FloatImage first = scene::renderScene(s, o);
                rows.push_back({e, msePerSeed(s, o, first, reference, seeds), {}, {}});
                if (!images.empty() && !dependent && (e != Estimator::kCorrelated))
                    writePng(first, images + "/" + slug + "_" + scene::estimatorName(e) + ".png");
            }
            const Row& combined = rows.back();
            // Times: the three estimators take turns, `runs` rounds, so that a burst of load on the
            // shared machine hits all three alike; the time ratio is the median of the per-round
            // ratios of CPU seconds (renders seconds apart), steadier than a ratio of wall medians.
            for (int k = 0; k < runs; ++k) {
                double cpu[3];
                for (size_t turn = 0; turn < rows.size(); ++turn) {
                    // Each round starts with the next estimator, so that none always runs first or last.
                    const size_t r = (turn + size_t(k)) % rows.size();
                    o.estimator = rows[r].e;
                    const double cpu0 = cpuSeconds();
                    const auto start = std::chrono::steady_clock::now();
                    (void)scene::renderScene(s, o);
                    rows[r].seconds.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
                    cpu[r] = cpuSeconds() - cpu0;
                }
                for (size_t r = 0; r < rows.size(); ++r) rows[r].ratio.push_back(cpu[r] / cpu[rows.size() - 1]);
            }
            const double rmse_importance = rmseOf(rows[0].mse);
            for (const Row& r : rows) {
                const double rmse16 = rmseOf(r.mse), time_ratio = median(r.ratio);
                double mse_ratio = 1, mse_ratio_error = 0;
                if (&r != &combined) pairedRatio(r.mse, combined.mse, &mse_ratio, &mse_ratio_error);
                // Equal time, continuous: MSE x time is the efficiency measure (MSE ~ 1 / samples ~ 1 /
                // time), so at the combined estimator's time this estimator's RMSE would be
                // RMSE x sqrt(time / combined time). And the integer version: the sample count it
                // affords in that time, rendered.
                const double rmse_at_combined_time = rmse16 * std::sqrt(time_ratio);
                o.estimator = r.e;
                const uint32_t eq_samples = std::max(1u, uint32_t(std::lround(samples / time_ratio)));
                o.samples = eq_samples;
                const double eq = rmseOf(msePerSeed(s, o, scene::renderScene(s, o), reference, seeds));
                o.samples = samples;
                nlohmann::ordered_json jr = {{"estimator", scene::estimatorName(r.e)},
                                             {"light_samples", dependent ? "dependent" : "independent"},
                                             {"rmse_equal_samples", rmse16},
                                             {"rmse_equal_samples_error", rmseError(r.mse)},
                                             {"mse_over_combined", mse_ratio},
                                             {"mse_over_combined_error", mse_ratio_error},
                                             {"seconds", median(r.seconds)},
                                             {"time_over_combined", time_ratio},
                                             {"time_over_combined_quartiles", {quantile(r.ratio, 0.25), quantile(r.ratio, 0.75)}},
                                             {"rmse_at_combined_time", rmse_at_combined_time},
                                             {"equal_time_samples", eq_samples},
                                             {"rmse_equal_time", eq}};
                jc["results"].push_back(jr);
                char line[640], ratio[32], versus[64];
                if (rmse16 > 0)
                    std::snprintf(ratio, sizeof ratio, "%.2fx", rmse_importance / rmse16);
                else
                    std::snprintf(ratio, sizeof ratio, "exact");
                if (&r == &combined)
                    std::snprintf(versus, sizeof versus, "1");
                else if (mean(combined.mse) > 0)
                    std::snprintf(versus, sizeof versus, "%.4f ± %.4f", mse_ratio, mse_ratio_error);
                else
                    std::snprintf(versus, sizeof versus, "%s", mean(r.mse) > 0 ? "inf (combined exact)" : "1 (both exact)");
                std::snprintf(line, sizeof line, "| %s | %s | %s | %.4g ± %.2g | %s | %.3f | %.3f (%.3f-%.3f) | %.4g | %u | %.4g | %s |\n",
                              c.name, dependent ? "dependent" : "independent", scene::estimatorName(r.e), rmse16, rmseError(r.mse),
                              versus, median(r.seconds), time_ratio, quantile(r.ratio, 0.25), quantile(r.ratio, 0.75),
                              rmse_at_combined_time, eq_samples, eq, ratio);
                table += line;
            }
        }
        out["scenes"].push_back(jc);
    }
    fs::remove_all(dir);
    std::printf("%s\n", out.dump(2).c_str());
    std::fprintf(stderr, "%s", table.c_str());
    return 0;
}
