// The scene renderer (scene/): effect selection (what runs, rays per effect), the estimators'
// unbiasedness against closed-form references, determinism, outputs and the progress bar. Every scene
// is generated here (tests/support/scene_builder.h); nothing from ../shared is needed.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <openvdb/openvdb.h>

#include "brdf.h"
#include "environment.h"
#include "exr.h"
#include "lights.h"
#include "output.h"
#include "renderer.h"
#include "scene.h"
#include "support/run_command.h"
#include "support/scene_builder.h"
#include "support/temp_dir.h"

#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wunused-function"
#include <stb/stb_image_write.h>
#pragma GCC diagnostic pop

namespace ivm {
namespace {

using scene::Vec3;
using test::SceneBuilder;
using test::TempDir;

constexpr double kPi = scene::kPi;

// Irradiance at the origin (normal +y) from a rectangle of radiance L at height h, parallel to the
// ground, spanning [x1, x2] x [z1, z2]: inclusion-exclusion of the corner-rectangle form factor
// F(a, b) = 1/(2 pi) [a/sqrt(a^2+h^2) atan(b/sqrt(a^2+h^2)) + b/sqrt(b^2+h^2) atan(a/sqrt(b^2+h^2))]
// (odd in a and b), E = pi L F. An independent reference for Lambert's polygon formula.
double rectangleIrradiance(double L, double h, double x1, double x2, double z1, double z2) {
    const auto f = [h](double a, double b) {
        const double ra = std::sqrt(a * a + h * h), rb = std::sqrt(b * b + h * h);
        return 0.5 * (a / ra * std::atan(b / ra) + b / rb * std::atan(a / rb));
    };
    return L * (f(x2, z2) - f(x1, z2) - f(x2, z1) + f(x1, z1));
}

TEST(SceneLights, PolygonIrradianceMatchesTheRectangleFormula) {
    // Light [-0.5, 0.5]^2 at height 1, emitting down, as two triangles.
    const Vec3 c[4] = {{-0.5, 1, -0.5}, {0.5, 1, -0.5}, {0.5, 1, 0.5}, {-0.5, 1, 0.5}};
    scene::AreaTriangle t0, t1;
    t0.v[0] = c[0], t0.v[1] = c[1], t0.v[2] = c[2];
    t1.v[0] = c[0], t1.v[1] = c[2], t1.v[2] = c[3];
    for (auto* t : {&t0, &t1}) {
        t->normal = {0, -1, 0};
        t->area = 0.5;
    }
    for (double x0 : {0.0, 0.3, -1.7}) {
        for (double z0 : {0.0, 0.45, 2.0}) {
            const Vec3 p{x0, 0, z0};
            const double e = scene::polygonIrradiance(p, {0, 1, 0}, t0) + scene::polygonIrradiance(p, {0, 1, 0}, t1);
            const double ref = rectangleIrradiance(1, 1, -0.5 - x0, 0.5 - x0, -0.5 - z0, 0.5 - z0);
            EXPECT_NEAR(e, ref, 1e-12 * std::max(1.0, ref)) << x0 << " " << z0;  // both closed forms, double rounding
        }
    }
    // Behind a one-sided light: nothing. Normal pointing away (the light below the horizon): nothing.
    EXPECT_EQ(scene::polygonIrradiance({0, 2, 0}, {0, -1, 0}, t0), 0.0);
    EXPECT_EQ(scene::polygonIrradiance({0, 0, 0}, {0, -1, 0}, t0), 0.0);
    // A vertical normal sees exactly half the light: the clipped half-rectangle [0, 0.5] x [-0.5, 0.5]
    // seen with normal +x. By symmetry it is compared with the same light rotated: not closed-form,
    // but the tangent-plane clip must give a positive value below the unclipped one at normal +y.
    const double side = scene::polygonIrradiance({0, 0, 0}, {1, 0, 0}, t0) + scene::polygonIrradiance({0, 0, 0}, {1, 0, 0}, t1);
    EXPECT_GT(side, 0.0);
    EXPECT_LT(side, rectangleIrradiance(1, 1, -0.5, 0.5, -0.5, 0.5));
}

// The test scene of the estimator checks: a ground quad [-4, 4]^2 at y = 0 (albedo 0.5), a square
// light [-0.5, 0.5]^2 at y = 1 facing down (radiance 5), optionally a half-plane occluder at y = 0.5
// over x >= 0, and a camera at (0, 0.25, 0) looking straight down with a 40 degree field of view.
struct GroundScene {
    std::string gltf;
    double albedo = 0.5, radiance = 5;
};
GroundScene groundScene(const TempDir& dir, const std::string& name, bool light, bool occluder, bool mirror = false,
                        bool glass = false, bool point_light = false) {
    SceneBuilder b;
    test::GltfMaterial ground;
    ground.base = {0.5, 0.5, 0.5};
    const int g = b.material(ground);
    b.node(b.quad({-4, 0, -4}, {0, 0, 8}, {8, 0, 0}, g));
    if (light) {
        test::GltfMaterial emitter;
        emitter.base = {0, 0, 0};
        emitter.emissive = {1, 1, 1};
        emitter.emissive_strength = 5;
        b.node(b.quad({-0.5, 1, -0.5}, {1, 0, 0}, {0, 0, 1}, b.material(emitter)));
    }
    if (occluder) {
        test::GltfMaterial black;
        black.base = {0, 0, 0};
        b.node(b.quad({0, 0.5, -4}, {0, 0, 8}, {4, 0, 0}, b.material(black)));
    }
    if (mirror || glass) {
        test::GltfMaterial special;
        special.base = {0.9, 0.9, 0.9};
        if (mirror) special.metallic = 1, special.roughness = 0;
        if (glass) special.transmission = 1, special.ior = 1.5;
        b.node(b.box({-0.05, 0.02, -0.05}, {0.05, 0.1, 0.05}, b.material(special)));
    }
    if (point_light) b.pointLight({0, 2, 0}, {1, 1, 1}, 10);
    b.camera({0, 0.25, 0}, {0, 0, 0}, {0, 0, -1}, 40);
    return {b.write(dir.path().string(), name)};
}

bool load(const std::string& path, scene::Scene* s) {
    std::string error;
    const bool ok = scene::loadScene(path, s, &error);
    EXPECT_TRUE(ok) << error;
    return ok;
}

// Per-pixel mean and standard error of the mean (luminance channel 0: the scenes are grey) over
// `seeds` renders.
struct SeedStatistics {
    std::vector<double> mean, standard_error, variance;
};
SeedStatistics overSeeds(const scene::Scene& s, scene::RenderOptions o, int seeds) {
    const size_t n = size_t(o.width) * o.height;
    std::vector<double> sum(n, 0), sum2(n, 0);
    for (int k = 0; k < seeds; ++k) {
        o.seed = 1000 + k;
        const scene::FloatImage img = scene::renderScene(s, o);
        for (size_t i = 0; i < n; ++i) {
            sum[i] += img.rgb[3 * i];
            sum2[i] += double(img.rgb[3 * i]) * img.rgb[3 * i];
        }
    }
    SeedStatistics st;
    for (size_t i = 0; i < n; ++i) {
        const double m = sum[i] / seeds, var = std::max(0.0, (sum2[i] - seeds * m * m) / (seeds - 1));
        st.mean.push_back(m);
        st.variance.push_back(var);
        st.standard_error.push_back(std::sqrt(var / seeds));
    }
    return st;
}

// The plane point seen through the centre of pixel (x, y).
Vec3 groundPoint(const scene::Scene& s, const scene::RenderOptions& o, uint32_t x, uint32_t y) {
    const scene::SceneCamera c = scene::cameraFor(s, o);
    const Vec3 d = scene::cameraRay(c, o, x + 0.5, y + 0.5);
    return c.eye + d * (-c.eye.y / d.y);
}

scene::RenderOptions smallOptions() {
    scene::RenderOptions o;
    o.width = o.height = 8;
    o.samples = 16;
    o.jitter = false;  // every sample at the pixel centre: the reference is the irradiance at one point
    o.threads = 2;
    return o;
}

// Bounds used below. A mean over K seeds is within 5 standard errors of its expectation except with
// probability 6e-7 per pixel (normal approximation; K = 48 seeds of 16 samples each). Deterministic
// parts get 2e-5 relative: float32 image storage (6e-8) plus the tracer's hit-point error (relative
// t error <= 4e-6, docs/tracer.md) moving the point on a smooth irradiance field.
constexpr int kSeeds = 48;
constexpr double kSigmas = 5, kDeterministic = 2e-5;

// Every pixel's mean over the seeds against ref(p), p the pixel's ground point: within kSigmas standard
// errors plus kDeterministic relative (float storage, hit-point error). With `noise_free`, every seed
// must also give the same value (to kDeterministic). Returns the pixels' variances summed.
template <class Ref>
double expectMeansNear(const scene::Scene& s, const scene::RenderOptions& o, const SeedStatistics& st,
                       const std::string& what, bool noise_free, Ref ref) {
    double variance = 0;
    for (uint32_t y = 0; y < o.height; ++y)
        for (uint32_t x = 0; x < o.width; ++x) {
            const size_t i = size_t(y) * o.width + x;
            const double r = ref(groundPoint(s, o, x, y));
            EXPECT_NEAR(st.mean[i], r, kSigmas * st.standard_error[i] + kDeterministic * r) << what << " pixel " << x << "," << y;
            if (noise_free) EXPECT_LE(std::sqrt(st.variance[i]), kDeterministic * r) << what << " pixel " << x << "," << y;
            variance += st.variance[i];
        }
    return variance;
}

TEST(SceneEstimators, UnoccludedAreaLightAllUnbiasedAndCorrelatedNoiseFree) {
    TempDir dir("scene_unoccluded");
    const GroundScene g = groundScene(dir, "ground", true, false);
    scene::Scene s;
    ASSERT_TRUE(load(g.gltf, &s));
    ASSERT_EQ(s.area_lights.size(), 2u);
    scene::RenderOptions o = smallOptions();
    double is_variance = 0;
    for (scene::Estimator e : {scene::Estimator::kImportance, scene::Estimator::kCorrelated, scene::Estimator::kCombined}) {
        o.estimator = e;
        const SeedStatistics st = overSeeds(s, o, kSeeds);
        // Nothing is occluded: the difference sampled is zero, every seed gives the closed form, except
        // for importance sampling.
        const bool noise_free = e != scene::Estimator::kImportance;
        const double v = expectMeansNear(s, o, st, scene::estimatorName(e), noise_free, [&g](const Vec3& p) {
            return g.albedo / kPi * rectangleIrradiance(g.radiance, 1, -0.5 - p.x, 0.5 - p.x, -0.5 - p.z, 0.5 - p.z);
        });
        if (!noise_free) is_variance += v;
    }
    EXPECT_GT(is_variance, 0.0) << "importance sampling alone is noisy";
}

// With occlusion the combination's beta (estimator.h) is pooled over the pixel's neighbours: the 8
// neighbours' samples with independent light samples, and with dependent ones (sample s uses the
// same numbers in every pixel) the other half's samples of the 3 x 3, cross-fitted. Both must stay
// unbiased; a beta that saw the light samples it multiplies would not.
TEST(SceneEstimators, HalfOccludedAreaLightUnbiased) {
    TempDir dir("scene_occluded");
    const GroundScene g = groundScene(dir, "ground", true, true);
    scene::Scene s;
    ASSERT_TRUE(load(g.gltf, &s));
    for (bool dependent : {false, true}) {
        scene::RenderOptions o = smallOptions();
        o.dependent = dependent;
        double variance[3] = {0, 0, 0};
        int which = 0;
        for (scene::Estimator e : {scene::Estimator::kImportance, scene::Estimator::kCorrelated, scene::Estimator::kCombined}) {
            o.estimator = e;
            const SeedStatistics st = overSeeds(s, o, kSeeds);
            const std::string what = std::string(scene::estimatorName(e)) + (dependent ? " dependent" : " independent");
            variance[which++] = expectMeansNear(s, o, st, what, false, [&g](const Vec3& p) {
                // The occluder's edge (x = 0, y = 0.5) halfway up casts the light's part x > -p.x away.
                return g.albedo / kPi * rectangleIrradiance(g.radiance, 1, -0.5 - p.x, std::min(0.5, -p.x) - p.x, -0.5 - p.z, 0.5 - p.z);
            });
        }
        std::printf("[ scene ] half-occluded light, %s samples, summed pixel variance: importance %.4g, correlated %.4g, combined %.4g\n",
                    dependent ? "dependent" : "independent", variance[0], variance[1], variance[2]);
        // The combination is never worse than the better of the two. Measured (48 fixed seeds, so
        // deterministic): combined / correlated 0.910 independent (0.929 with the pixel's own
        // cross-fitted beta before the pooling), 0.996 dependent. Bounds: 1.0 independent; 1.03
        // dependent, where the gain is small (the neighbours bring no new light samples, estimator.h)
        // and a variance summed over 48 seeds has a relative standard error of a few per cent.
        EXPECT_LE(variance[2], (dependent ? 1.03 : 1.0) * std::min(variance[0], variance[1])) << (dependent ? "dependent" : "independent");
    }
}

// The pooled beta's inputs (estimator.h), which its unbiasedness rests on: with independent light
// samples the pixel's own co-moments never enter its beta (only its sums of d do), and with
// dependent ones the even half's beta uses odd halves only and vice versa.
TEST(SceneEstimators, PooledBetaNeverSeesTheSamplesItMultiplies) {
    const uint32_t w = 3, h = 3;
    std::vector<scene::PixelMoments> grid(w * h);
    for (size_t i = 0; i < grid.size(); ++i)
        for (int half = 0; half < 2; ++half) {
            scene::HalfMoments& m = grid[i].half[half];
            m.count = 8;
            for (int k = 0; k < 3; ++k) {
                m.sum_d[k] = float((half ? -0.04 : 0.1) * (1 + k));
                m.var_d[k] = float(1 + 0.1 * double(i) + half);
                m.cov_dm[k] = float(0.3 + 0.05 * double(i) + 0.2 * half);
            }
        }
    const auto correction = [&](bool dependent) { return scene::pooledCorrection(grid, w, h, 1, 1, dependent, 16); };
    const Vec3 independent = correction(false), dependent = correction(true);
    EXPECT_GT(std::fabs(independent[0]), 0.0);
    // Independent: change the centre pixel's co-moments, the correction stays.
    std::vector<scene::PixelMoments> saved = grid;
    for (int half = 0; half < 2; ++half) grid[4].half[half].cov_dm = {0.9f, 0.9f, 0.9f};
    EXPECT_EQ(correction(false)[0], independent[0]);
    EXPECT_NE(correction(true)[0], dependent[0]) << "dependent: the pixel's other half does count";
    grid = saved;
    // Dependent: with only the even halves' sums of d non-zero, the correction is (1 - beta_even) sum / N
    // and beta_even must not move when any even half's co-moments do.
    for (scene::PixelMoments& m : grid) m.half[1].sum_d = {0, 0, 0};
    const Vec3 even_only = correction(true);
    for (scene::PixelMoments& m : grid) m.half[0].cov_dm = {0.05f, 0.05f, 0.05f};
    for (scene::PixelMoments& m : grid) m.half[0].var_d = {7, 7, 7};
    EXPECT_EQ(correction(true)[0], even_only[0]);
    for (scene::PixelMoments& m : grid) m.half[1].cov_dm = {0.05f, 0.05f, 0.05f};
    EXPECT_NE(correction(true)[0], even_only[0]) << "the odd halves do count";
}
}  // namespace
}  // namespace ivm
namespace ivm {
namespace {

nlohmann::json readJson(const std::string& path) {
    std::ifstream in(path);
    nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
    EXPECT_FALSE(j.is_discarded()) << path;
    return j;
}

std::string slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

test::CommandResult renderCli(const std::string& scene_path, const std::string& out, std::vector<std::string> extra) {
    std::vector<std::string> args = {test::ivmBinary(), "render", scene_path, "-o", out, "--width", "16", "--height", "12",
                                     "--samples", "4", "--force"};
    args.insert(args.end(), extra.begin(), extra.end());
    return test::runCommand(args);
}

// Rays per effect of one CLI render (--stats=FILE.json).
nlohmann::json effectsOf(const TempDir& dir, const std::string& scene_path, std::vector<std::string> extra = {}) {
    const std::string stats = (dir.path() / "stats.json").string();
    extra.push_back("--stats=" + stats);
    const auto r = renderCli(scene_path, (dir.path() / "out.png").string(), extra);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return readJson(stats)["effects"];
}

TEST(SceneEffects, OnlyWhatTheSceneNeeds) {
    TempDir dir("scene_effects");
    // 16 x 12 pixels, 4 samples: 768 camera rays, every one hitting the ground (camera inside, looking down).
    constexpr uint64_t kPrimary = 16 * 12 * 4;
    {
        const auto e = effectsOf(dir, groundScene(dir, "dark", false, false).gltf);
        EXPECT_EQ(e["primary"]["rays"], kPrimary);
        for (const char* name : {"shadow", "area_light", "environment", "reflection", "glossy", "refraction", "ambient_occlusion", "volume"}) {
            EXPECT_FALSE(e[name]["ran"].get<bool>()) << name;
            EXPECT_EQ(e[name]["rays"], 0u) << name << ": a scene without it spends no rays on it";
        }
        EXPECT_EQ(e["volume"]["openvdb_calls"], 0u);
    }
    {
        const auto e = effectsOf(dir, groundScene(dir, "point", false, false, false, false, true).gltf);
        EXPECT_TRUE(e["shadow"]["ran"].get<bool>());
        EXPECT_EQ(e["shadow"]["rays"], kPrimary) << "one shadow ray per light per diffuse hit";
        EXPECT_EQ(e["area_light"]["rays"], 0u);
    }
    {
        const auto e = effectsOf(dir, groundScene(dir, "area", true, false).gltf);
        EXPECT_EQ(e["shadow"]["rays"], 0u) << "no punctual light: no shadow rays";
        EXPECT_EQ(e["area_light"]["rays"], kPrimary) << "one light sample per diffuse hit (all above the horizon)";
    }
    {
        const auto e = effectsOf(dir, groundScene(dir, "ao", false, false).gltf, {"--ao", "--ao-samples", "3"});
        EXPECT_TRUE(e["ambient_occlusion"]["ran"].get<bool>());
        EXPECT_EQ(e["ambient_occlusion"]["rays"], 3 * kPrimary);
    }
    {
        const auto e = effectsOf(dir, groundScene(dir, "mirror", true, false, true, false).gltf);
        EXPECT_TRUE(e["reflection"]["ran"].get<bool>());
        EXPECT_GT(e["reflection"]["rays"], 0u);
        EXPECT_EQ(e["refraction"]["rays"], 0u);
    }
    {
        const auto e = effectsOf(dir, groundScene(dir, "glass", true, false, false, true).gltf);
        EXPECT_TRUE(e["refraction"]["ran"].get<bool>());
        EXPECT_GT(e["refraction"]["rays"], 0u);
        EXPECT_EQ(e["reflection"]["rays"], 0u);
    }
}

TEST(SceneEffects, NoVolumeNeverTouchesOpenVdb) {
    TempDir dir("scene_novdb");
    scene::Scene s;
    ASSERT_TRUE(load(groundScene(dir, "g", true, false, true, true, true).gltf, &s));
    const uint64_t before = scene::openvdbAccessCount();
    scene::RenderOptions o = smallOptions();
    o.ao = true;
    scene::RenderStats st;
    scene::renderScene(s, o, &st);
    EXPECT_EQ(scene::openvdbAccessCount(), before) << "every effect but the volume ran, and OpenVDB was not called";
    EXPECT_EQ(st.openvdb_calls, 0u);
    EXPECT_EQ(st.effects.at("volume").rays, 0u);
}

TEST(SceneOutput, SameBytesForAnyThreadCountAndSeedMatters) {
    TempDir dir("scene_determinism");
    const std::string g = groundScene(dir, "g", true, true, true, true, true).gltf;
    const std::string a = (dir.path() / "a.exr").string(), b = (dir.path() / "b.exr").string(), c = (dir.path() / "c.exr").string();
    ASSERT_EQ(renderCli(g, a, {"--threads", "1", "--ao"}).exit_code, 0);
    ASSERT_EQ(renderCli(g, b, {"--threads", "2", "--ao"}).exit_code, 0);
    ASSERT_EQ(renderCli(g, c, {"--threads", "2", "--ao", "--seed", "7"}).exit_code, 0);
    EXPECT_EQ(slurp(a), slurp(b));
    EXPECT_NE(slurp(a), slurp(c));
    // Dependent light samples (the area light's beta pooled over neighbours, cross-fitted) too.
    const std::string d1 = (dir.path() / "d1.exr").string(), d2 = (dir.path() / "d2.exr").string();
    ASSERT_EQ(renderCli(g, d1, {"--threads", "1", "--light-samples", "dependent"}).exit_code, 0);
    ASSERT_EQ(renderCli(g, d2, {"--threads", "2", "--light-samples", "dependent"}).exit_code, 0);
    EXPECT_EQ(slurp(d1), slurp(d2));
    // The EXR is readable and holds the picture.
    const std::string bytes = slurp(a);
    scene::FloatImage img;
    std::string error;
    ASSERT_TRUE(scene::decodeExr(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), &img, &error)) << error;
    EXPECT_EQ(img.width, 16u);
    EXPECT_EQ(img.height, 12u);
    double sum = 0;
    for (float f : img.rgb) sum += f;
    EXPECT_GT(sum, 0.0);
}

TEST(SceneOutput, ExrRoundTripAndHalfValues) {
    scene::FloatImage img;
    img.width = 3;
    img.height = 2;
    img.rgb = {0, 1, 2, 0.5f, 1e-5f, 65504, 3.25f, 7, 8, 9, 10, 1e20f, -1, -0.0f, 0.125f, 4, 5, 6};
    const std::vector<uint8_t> bytes = scene::encodeExr(img);
    scene::FloatImage back;
    std::string error;
    ASSERT_TRUE(scene::decodeExr(bytes.data(), bytes.size(), &back, &error)) << error;
    EXPECT_EQ(back.rgb, img.rgb);
    // Half: 1.0 = 0x3C00, -2 = 0xC000, 65504 = 0x7BFF, smallest subnormal 2^-24 = 0x0001.
    EXPECT_EQ(scene::halfToFloat(0x3C00), 1.0f);
    EXPECT_EQ(scene::halfToFloat(0xC000), -2.0f);
    EXPECT_EQ(scene::halfToFloat(0x7BFF), 65504.0f);
    EXPECT_EQ(scene::halfToFloat(0x0001), std::ldexp(1.0f, -24));
    // Truncated and compressed files are refused with a reason.
    EXPECT_FALSE(scene::decodeExr(bytes.data(), bytes.size() - 5, &back, &error));
    EXPECT_NE(error.find("truncated"), std::string::npos) << error;
    std::vector<uint8_t> zip = bytes;
    const std::string key = "compression";
    auto it = std::search(zip.begin(), zip.end(), key.begin(), key.end());
    ASSERT_NE(it, zip.end());
    *(it + 2 * key.size() + 2 + 4) = 3;  // name\0 type\0 size(4) value: ZIP
    EXPECT_FALSE(scene::decodeExr(zip.data(), zip.size(), &back, &error));
    EXPECT_NE(error.find("compression 3"), std::string::npos) << error;
}

TEST(SceneOutput, ProgressBarOnlyOnATerminal) {
    std::string written;
    scene::ProgressBar off(false, [&](const std::string& t) { written += t; });
    off.update(0.5);
    off.update(1.0);
    EXPECT_TRUE(written.empty());
    scene::ProgressBar on(true, [&](const std::string& t) { written += t; });
    on.update(0.0);
    on.update(0.004);  // same percentage: not redrawn
    on.update(0.5);
    on.update(1.0);
    EXPECT_EQ(std::count(written.begin(), written.end(), '\r'), 3);
    EXPECT_NE(written.find(" 50%"), std::string::npos);
    EXPECT_EQ(written.back(), '\n');
    // The command's stderr is a pipe here: no bar, nothing at all on a successful render.
    TempDir dir("scene_progress");
    const auto r = renderCli(groundScene(dir, "g", true, false).gltf, (dir.path() / "o.png").string(), {});
    EXPECT_EQ(r.exit_code, 0);
    EXPECT_EQ(r.err, "");
}

TEST(SceneCli, BadScenesFailCleanlyWithoutOutput) {
    TempDir dir("scene_bad");
    const std::string out = (dir.path() / "o.png").string();
    const std::string broken = dir.write("broken.json", "{\"gltf\": \"missing.gltf\"}");
    auto r = renderCli(broken, out, {});
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(r.err.find("missing.gltf"), std::string::npos) << r.err;
    const std::string unknown = dir.write("unknown.json", "{\"gltf\": \"x.gltf\", \"lights\": []}");
    r = renderCli(unknown, out, {});
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_NE(r.err.find("unknown key 'lights'"), std::string::npos) << r.err;
    const std::string g = groundScene(dir, "g", true, false).gltf;
    r = renderCli(g, (dir.path() / "o.tiff").string(), {});
    EXPECT_EQ(r.exit_code, 2);
    EXPECT_FALSE(std::filesystem::exists(out));
    EXPECT_FALSE(std::filesystem::exists(dir.path() / "o.tiff"));
}

TEST(SceneCli, IvmStatsJsonHasThePrimaryEffect) {
    TempDir dir("scene_ivmstats");
    // An .ivm file through the converter's own in-process path: a tiny quad.
    scene::Mesh m;
    std::string error;
    ASSERT_TRUE(scene::makeMesh("quad", {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0}, {0, 1, 2, 0, 2, 3}, &m, &error)) << error;
    const std::string ivm = dir.write("q.ivm", std::string(m.bytes.begin(), m.bytes.end()));
    const std::string stats = (dir.path() / "s.json").string();
    const auto r = test::runCommand({test::ivmBinary(), "render", ivm, "-o", (dir.path() / "q.png").string(), "--width", "8",
                                     "--height", "8", "--stats=" + stats});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto j = readJson(stats);
    EXPECT_EQ(j["effects"]["primary"]["rays"], 64u);
}

}  // namespace
}  // namespace ivm
namespace ivm {
namespace {

// An equirectangular map, H rows (even: no texel straddles the horizon), radiance a smooth function of
// the direction plus a bright block, channel-independent.
scene::FloatImage testSky(uint32_t w, uint32_t h) {
    scene::FloatImage img;
    img.width = w;
    img.height = h;
    for (uint32_t y = 0; y < h; ++y)
        for (uint32_t x = 0; x < w; ++x) {
            const double theta = kPi * (y + 0.5) / h, phi = 2 * kPi * (x + 0.5) / w - kPi;
            double l = 0.3 + 0.5 * std::max(0.0, std::cos(theta)) + 0.2 * std::sin(phi) * std::sin(theta);
            if (x >= w / 4 && x < w / 4 + 2 && y >= h / 4 && y < h / 4 + 2) l += 6;
            for (int k = 0; k < 3; ++k) img.rgb.push_back(float(l));
        }
    return img;
}

TEST(SceneEstimators, EnvironmentMapUnbiasedOverAGroundPlane) {
    TempDir dir("scene_env");
    const scene::FloatImage sky = testSky(32, 16);
    const std::vector<uint8_t> exr = scene::encodeExr(sky);
    dir.write("sky.exr", std::string(exr.begin(), exr.end()));
    const GroundScene g = groundScene(dir, "ground", false, false);
    const std::string path = test::writeSceneFile(dir.path().string(), "env", "ground.gltf", "sky.exr", 1.0, "", 0);
    scene::Scene s;
    ASSERT_TRUE(load(path, &s));
    ASSERT_TRUE(s.environment);
    // The exact irradiance of the texel-constant map on a surface facing +y: each upper-hemisphere
    // texel contributes L * dphi * (sin^2 theta1 - sin^2 theta0) / 2.
    double e = 0;
    for (uint32_t y = 0; y < sky.height / 2; ++y) {
        const double t0 = kPi * y / sky.height, t1 = kPi * (y + 1) / sky.height;
        for (uint32_t x = 0; x < sky.width; ++x)
            e += sky.rgb[3 * (y * sky.width + x)] * (2 * kPi / sky.width) * 0.5 * (std::sin(t1) * std::sin(t1) - std::sin(t0) * std::sin(t0));
    }
    const double ref = g.albedo / kPi * e;
    scene::RenderOptions o = smallOptions();
    double variance[3] = {0, 0, 0};
    int which = 0;
    for (scene::Estimator est : {scene::Estimator::kImportance, scene::Estimator::kCorrelated, scene::Estimator::kCombined}) {
        o.estimator = est;
        const SeedStatistics st = overSeeds(s, o, kSeeds);
        for (size_t i = 0; i < st.mean.size(); ++i) {
            EXPECT_NEAR(st.mean[i], ref, kSigmas * st.standard_error[i] + kDeterministic * ref) << scene::estimatorName(est) << " pixel " << i;
            variance[which] += st.variance[i];
        }
        ++which;
    }
    std::printf("[ scene ] environment over a plane, summed pixel variance: importance %.4g, correlated %.4g, combined %.4g\n",
                variance[0], variance[1], variance[2]);
    // Measured: correlated 0.0038 and combined 0.0036 of importance sampling's variance (the bright
    // block is a bright-texel term of the approximation, exact per texel; with band-2 SH alone it was
    // 0.51 and 0.37); bounds with a margin of ~5x, and combined within 1.15x of correlated (measured
    // 0.93x with the tabulated beta).
    EXPECT_LT(variance[1], 0.02 * variance[0]);
    EXPECT_LT(variance[2], 0.02 * variance[0]);
    EXPECT_LT(variance[2], 1.15 * variance[1]);
}

// Issue 7's target with DEPENDENT light samples (every pixel shares the same directions) on a sky
// with a sun the SH bands cannot represent: the combination must not be worse than the better of
// importance and correlated sampling. Error measure: the mean squared error against the exact
// irradiance over pixels and seeds (with dependent samples the error is shared by the pixels, so a
// spread over seeds, not within one image, is what measures it).
TEST(SceneEstimators, DependentSamplesOnASunSkyCombinationNotWorseThanTheBetter) {
    TempDir dir("scene_sun_dependent");
    const uint32_t w = 64, h = 32;
    scene::FloatImage sky;
    sky.width = w;
    sky.height = h;
    for (uint32_t y = 0; y < h; ++y)
        for (uint32_t x = 0; x < w; ++x) {
            const double theta = kPi * (y + 0.5) / h;
            double l = 0.4 + 0.6 * std::max(0.0, std::cos(theta));
            if (x >= 20 && x < 22 && y >= 6 && y < 8) l += 400;  // a ~11-degree sun, 45 degrees up
            for (int k = 0; k < 3; ++k) sky.rgb.push_back(float(l));
        }
    const std::vector<uint8_t> exr = scene::encodeExr(sky);
    dir.write("sky.exr", std::string(exr.begin(), exr.end()));
    const GroundScene g = groundScene(dir, "ground", false, false);
    const std::string path = test::writeSceneFile(dir.path().string(), "env", "ground.gltf", "sky.exr", 1.0, "", 0);
    scene::Scene s;
    ASSERT_TRUE(load(path, &s));
    double e = 0;
    for (uint32_t y = 0; y < h / 2; ++y) {
        const double t0 = kPi * y / h, t1 = kPi * (y + 1) / h;
        for (uint32_t x = 0; x < w; ++x)
            e += sky.rgb[3 * (y * w + x)] * (2 * kPi / w) * 0.5 * (std::sin(t1) * std::sin(t1) - std::sin(t0) * std::sin(t0));
    }
    const double ref = g.albedo / kPi * e;
    // The same with independent samples. A pixel's light samples have the same distribution either
    // way (uniform numbers, i.i.d. over the sample index) and this beta is a fixed function of the
    // normal, so each estimator's EXPECTED MSE is the same in both modes; dependent samples only make
    // the MSE over 48 seeds a much noisier statistic (one shared realisation per seed), and the
    // independent run measures the same expectation far more precisely.
    double mse_of[2][3] = {{0, 0, 0}, {0, 0, 0}};
    for (bool dependent : {true, false}) {
        scene::RenderOptions o = smallOptions();
        o.dependent = dependent;
        double* mse = mse_of[dependent ? 0 : 1];
        int which = 0;
        for (scene::Estimator est : {scene::Estimator::kImportance, scene::Estimator::kCorrelated, scene::Estimator::kCombined}) {
            o.estimator = est;
            const SeedStatistics st = overSeeds(s, o, kSeeds);
            for (size_t i = 0; i < st.mean.size(); ++i) {
                EXPECT_NEAR(st.mean[i], ref, kSigmas * st.standard_error[i] + kDeterministic * ref)
                    << scene::estimatorName(est) << " pixel " << i;
                mse[which] += st.variance[i] + (st.mean[i] - ref) * (st.mean[i] - ref);
            }
            ++which;
        }
        std::printf("[ scene ] sun sky, %s samples, summed pixel MSE: importance %.4g, correlated %.4g, combined %.4g\n",
                    dependent ? "dependent" : "independent", mse[0], mse[1], mse[2]);
    }
    // Measured (48 seeds): dependent: importance 2.35, correlated 0.00196 (the sun is the
    // approximation's bright-texel term; with band-2 SH alone correlated was 23x WORSE than
    // importance), combined 0.00203 = 1.036x correlated; independent: correlated 0.00214, combined
    // 0.00205 = 0.958x correlated. Bounds: dependent 1.25x, the MSE over 48 seeds of one shared
    // realisation per seed being itself noisy; independent 1.0x, the target itself, on the precise
    // measurement of the same expectation; correlated below 1 % of importance (measured 0.08 %).
    EXPECT_LE(mse_of[0][2], 1.25 * std::min(mse_of[0][0], mse_of[0][1]));
    EXPECT_LE(mse_of[1][2], std::min(mse_of[1][0], mse_of[1][1]));
    EXPECT_LT(mse_of[0][1], 0.01 * mse_of[0][0]);
}

TEST(SceneEnvironment, RadianceHdrAndShOfAConstantMap) {
    TempDir dir("scene_hdr");
    const scene::FloatImage sky = testSky(16, 8);
    const std::string path = (dir.path() / "sky.hdr").string();
    ASSERT_NE(stbi_write_hdr(path.c_str(), int(sky.width), int(sky.height), 3, sky.rgb.data()), 0);
    scene::FloatImage back;
    std::string error;
    ASSERT_TRUE(scene::loadEnvironmentImage(path, &back, &error)) << error;
    ASSERT_EQ(back.rgb.size(), sky.rgb.size());
    for (size_t i = 0; i < sky.rgb.size(); ++i)
        EXPECT_NEAR(back.rgb[i], sky.rgb[i], sky.rgb[i] / 128) << i;  // RGBE: 8-bit mantissa, shared exponent
    // A constant map is band 0 only: the SH irradiance is pi * L in every direction, up to the
    // midpoint quadrature of the projection leaking into band 2 (measured on this 16 x 8 map: 0.84 %
    // in irradiance, 3.3 % in radiance; bounds 2 % and 5 %).
    scene::FloatImage flat;
    flat.width = 16;
    flat.height = 8;
    flat.rgb.assign(3 * 16 * 8, 2.0f);
    const scene::Environment env(flat);
    for (const Vec3 n : {Vec3{0, 1, 0}, Vec3{1, 0, 0}, scene::normalized({1, -2, 3})}) {
        EXPECT_NEAR(env.shIrradiance(n).x, 2 * kPi, 0.02 * 2 * kPi);
        EXPECT_NEAR(env.shRadiance(n).x, 2.0, 0.05 * 2.0);
    }
    // The sampling density integrates to one (a sum over texels, exactly as stored).
    double total = 0;
    for (uint32_t y = 0; y < 8; ++y)
        for (uint32_t x = 0; x < 16; ++x) {
            const double theta = kPi * (y + 0.5) / 8, phi = 2 * kPi * (x + 0.5) / 16 - kPi;
            const Vec3 d{std::sin(theta) * std::sin(phi), std::cos(theta), -std::sin(theta) * std::cos(phi)};
            total += env.pdf(d) * (2 * kPi / 16) * (std::cos(kPi * y / 8) - std::cos(kPi * (y + 1) / 8));
        }
    EXPECT_NEAR(total, 1.0, 1e-12);
}

// The approximation the correlated estimator integrates (environment.h): band-2 SH plus the bright
// texels' excess, leaving out for each normal the texels that may straddle its horizon. Its claimed
// integral approxIrradiance(n) must be the integral of approxRadiance(w, n) max(0, n.w) dw, for
// normals with the sun overhead, on the horizon (texels left out, the per-texel path), grazing, and
// below. Reference: midpoint quadrature on 8 x 8 cells of equal solid angle per texel.
TEST(SceneEnvironment, BrightTexelTermIsIntegratedExactly) {
    const uint32_t w = 48, h = 24;
    scene::FloatImage sky;
    sky.width = w;
    sky.height = h;
    const Vec3 sun = scene::normalized({0.3, 1.0, -0.5});
    for (uint32_t y = 0; y < h; ++y)
        for (uint32_t x = 0; x < w; ++x) {
            const double theta = kPi * (y + 0.5) / h, phi = 2 * kPi * (x + 0.5) / w - kPi;
            const Vec3 d{std::sin(theta) * std::sin(phi), std::cos(theta), -std::sin(theta) * std::cos(phi)};
            Vec3 c{0.3 + 0.4 * std::max(0.0, d.y), 0.4 + 0.4 * std::max(0.0, d.y), 0.6 + 0.5 * std::max(0.0, d.y)};
            if (scene::dot(d, sun) > std::cos(15 * kPi / 180)) c = c + Vec3{30, 28, 20};
            sky.rgb.push_back(float(c.x));
            sky.rgb.push_back(float(c.y));
            sky.rgb.push_back(float(c.z));
        }
    const scene::Environment env(sky);
    ASSERT_GT(env.brightTexels(), 10u);
    Vec3 t, b;
    scene::basisAround(sun, &t, &b);
    const double tilt[] = {0, 60, 88, 90, 95, 120, 180};  // degrees between the normal and the sun
    for (const double deg : tilt) {
        const double a = deg * kPi / 180;
        const Vec3 n = scene::normalized(sun * std::cos(a) + t * std::sin(a));
        constexpr uint32_t kCells = 8;
        Vec3 quadrature;
        for (uint32_t y = 0; y < h; ++y) {
            const double c0 = std::cos(kPi * y / h), c1 = std::cos(kPi * (y + 1) / h);
            const double cell = (2 * kPi / w / kCells) * (c0 - c1) / kCells;
            for (uint32_t x = 0; x < w; ++x)
                for (uint32_t i = 0; i < kCells; ++i)
                    for (uint32_t j = 0; j < kCells; ++j) {
                        const double ct = c0 + (c1 - c0) * (i + 0.5) / kCells, st = std::sqrt(1 - ct * ct);
                        const double phi = 2 * kPi * (x + (j + 0.5) / kCells) / w - kPi;
                        const Vec3 d{st * std::sin(phi), ct, -st * std::cos(phi)};
                        const double cosine = scene::dot(n, d);
                        if (cosine > 0) quadrature += env.approxRadiance(d, n) * (cosine * cell);
                    }
        }
        const Vec3 exact = env.approxIrradiance(n);
        // Measured worst relative difference 3.1e-5 (the quadrature's own error); bound 5e-4.
        // Deciding by the texel centre alone (straddling texels counted whole) measured 3.7e-3.
        for (int k = 0; k < 3; ++k)
            EXPECT_NEAR(exact[k], quadrature[k], 5e-4 * std::max(1.0, quadrature[k])) << deg << " degrees, channel " << k;
    }
}

// A cube of density 1 over index voxels [0, 15]^3, voxel size 0.1.
std::string writeCubeVdb(const TempDir& dir) {
    openvdb::initialize();
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    grid->setName("density");
    grid->setTransform(openvdb::math::Transform::createLinearTransform(0.1));
    grid->fill(openvdb::CoordBBox(openvdb::Coord(0, 0, 0), openvdb::Coord(15, 15, 15)), 1.0f, true);
    const std::string path = (dir.path() / "cube.vdb").string();
    openvdb::io::File file(path);
    file.write({grid});
    file.close();
    return path;
}

TEST(SceneVolume, DeltaTrackingTransmittanceMatchesBeerLambert) {
    TempDir dir("scene_vdb");
    std::string error;
    const auto volume = scene::Volume::load(writeCubeVdb(dir), "density", 0.5, {0.9, 0.9, 0.9}, &error);
    ASSERT_TRUE(volume) << error;
    // Along x through the middle, trilinear density is 1 over index [0, 15] with linear ramps over
    // [-1, 0] and [15, 16]: optical depth 0.5 * 16 voxels * 0.1 = 0.8.
    const double expected = std::exp(-0.8);
    constexpr int kTrials = 20000;
    int through = 0;
    uint64_t lookups = 0;
    for (int i = 0; i < kTrials; ++i) {
        scene::Rng rng(5, uint64_t(i));
        through += volume->transmits({-1, 0.75, 0.75}, {1, 0, 0}, 0, 10, rng, &lookups);
    }
    const double t = double(through) / kTrials, sigma = std::sqrt(expected * (1 - expected) / kTrials);
    EXPECT_NEAR(t, expected, 5 * sigma);  // binomial standard error, 5 sigma
    EXPECT_GT(lookups, 0u);
}

TEST(SceneVolume, AVolumeSceneRunsTheVolumeEffect) {
    TempDir dir("scene_vdb_cli");
    writeCubeVdb(dir);
    groundScene(dir, "ground", true, false);
    const std::string path = test::writeSceneFile(dir.path().string(), "fog", "ground.gltf", "", 0, "cube.vdb", 2.0);
    // The camera looks down from (0, 0.25, 0): put the cube under it by framing from above instead.
    const auto e = effectsOf(dir, path, {"--eye", "0.75,3,0.75", "--target", "0.75,0,0.75", "--up", "0,0,-1"});
    EXPECT_TRUE(e["volume"]["ran"].get<bool>());
    EXPECT_GT(e["volume"]["rays"], 0u);
    EXPECT_GT(e["volume"]["density_lookups"], 0u);
    EXPECT_GT(e["volume"]["openvdb_calls"], 0u);
}

}  // namespace
}  // namespace ivm
namespace ivm {
namespace {

// Emissive triangles inside a referenced .ivm are area lights exactly when the mesh's material is
// emissive: the ground scene's light as a converted .ivm (the ground too) gives two area lights, one
// light sample (shadow ray) per pixel sample, and the correlated estimate is the rectangle formula at
// every pixel (nothing is occluded: that checks the light's place, winding and radiance); the same
// .ivm with a plain material gives no area light and no area-light rays.
TEST(SceneGltf, EmissiveReferencedIvmIsAnAreaLight) {
    TempDir dir("scene_ivm_light");
    std::string error;
    scene::Mesh ground, light;
    ASSERT_TRUE(scene::makeMesh("ground", {-4, 0, -4, -4, 0, 4, 4, 0, 4, 4, 0, -4}, {0, 1, 2, 0, 2, 3}, &ground, &error)) << error;
    // Front side (v1 - v0) x (v2 - v0) = -y: facing the ground.
    ASSERT_TRUE(scene::makeMesh("light", {-0.5, 1, -0.5, 0.5, 1, -0.5, 0.5, 1, 0.5, -0.5, 1, 0.5}, {0, 1, 2, 0, 2, 3}, &light, &error))
        << error;
    dir.write("ground.ivm", std::string(ground.bytes.begin(), ground.bytes.end()));
    dir.write("light.ivm", std::string(light.bytes.begin(), light.bytes.end()));
    // metallicFactor 0 spelled out: glTF's default is 1, a rough metal (the GGX lobe, not diffuse).
    const auto gltf = [&](int light_material) {
        return dir.write("ivm_light_" + std::to_string(light_material) + ".gltf",
                         R"({"asset": {"version": "2.0"}, "extensionsUsed": ["KHR_materials_emissive_strength"],
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1], "metallicFactor": 0}},
                      {"pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1], "metallicFactor": 0}, "emissiveFactor": [1, 1, 1],
                       "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 5}}}],
        "meshes": [{"primitives": [{"attributes": {}, "material": 0}], "extras": {"ivm": "ground.ivm"}},
                   {"primitives": [{"attributes": {}, "material": )" +
                             std::to_string(light_material) + R"(}], "extras": {"ivm": "light.ivm"}}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.6981317007977318, "znear": 0.01}}],
        "nodes": [{"mesh": 0}, {"mesh": 1}, {"camera": 0, "translation": [0, 0.25, 0], "rotation": [-0.7071067811865476, 0, 0, 0.7071067811865476]}],
        "scenes": [{"nodes": [0, 1, 2]}], "scene": 0})");
    };
    scene::RenderOptions o = smallOptions();
    o.estimator = scene::Estimator::kCorrelated;
    {
        scene::Scene s;
        ASSERT_TRUE(load(gltf(1), &s));
        ASSERT_EQ(s.area_lights.size(), 2u);
        EXPECT_NEAR(s.area_lights[0].area + s.area_lights[1].area, 1.0, 1e-12);
        EXPECT_EQ(s.area_lights[0].normal.y, -1.0);
        scene::RenderStats st;
        const scene::FloatImage img = scene::renderScene(s, o, &st);
        EXPECT_TRUE(st.effects.at("area_light").ran);
        // Every pixel sample hits the ground, which sees the light: one shadow ray each.
        EXPECT_EQ(st.effects.at("area_light").rays, uint64_t(o.width) * o.height * o.samples);
        EXPECT_EQ(st.effects.at("shadow").rays, 0u);
        for (uint32_t y = 0; y < o.height; ++y)
            for (uint32_t x = 0; x < o.width; ++x) {
                const Vec3 p = groundPoint(s, o, x, y);
                ASSERT_NEAR(p.y, 0.0, 1e-12) << "the camera looks straight down";
                const double ref = 0.5 / kPi * rectangleIrradiance(5, 1, -0.5 - p.x, 0.5 - p.x, -0.5 - p.z, 0.5 - p.z);
                EXPECT_NEAR(img.rgb[3 * (size_t(y) * o.width + x)], ref, kDeterministic * ref) << x << "," << y;
            }
    }
    {
        scene::Scene s;
        ASSERT_TRUE(load(gltf(0), &s));
        EXPECT_TRUE(s.area_lights.empty());
        scene::RenderStats st;
        const scene::FloatImage img = scene::renderScene(s, o, &st);
        EXPECT_FALSE(st.effects.at("area_light").ran);
        EXPECT_EQ(st.effects.at("area_light").rays, 0u);
        EXPECT_EQ(img.rgb[3 * (4 * 8 + 4)], 0.0f) << "no light, no lighting";
    }
}

TEST(SceneGltf, InstancesShareOneMeshAndExtrasNameAnIvmFile) {
    TempDir dir("scene_instances");
    SceneBuilder b;
    const int quad = b.quad({-1, -1, 0}, {2, 0, 0}, {0, 2, 0}, b.material({}));
    b.node(quad, {0, 0, 0});
    b.node(quad, {5, 0, 0}, 2.0);
    scene::Scene s;
    ASSERT_TRUE(load(b.write(dir.path().string(), "two"), &s));
    EXPECT_EQ(s.meshes.size(), 1u) << "one .ivm for the mesh";
    ASSERT_EQ(s.instances.size(), 2u);
    EXPECT_NEAR(s.instances[1].lo.x, 3.0, 1e-6);  // translated by 5 and scaled by 2: x in [3, 7]
    EXPECT_NEAR(s.instances[1].hi.x, 7.0, 1e-6);

    // A mesh whose extras name a converted file: the quad [-1, 1]^2 at z = 0, placed at z = -3.
    scene::Mesh m;
    std::string error;
    ASSERT_TRUE(scene::makeMesh("quad", {-1, -1, 0, 1, -1, 0, 1, 1, 0, -1, 1, 0}, {0, 1, 2, 0, 2, 3}, &m, &error)) << error;
    dir.write("q.ivm", std::string(m.bytes.begin(), m.bytes.end()));
    const std::string gltf = dir.write("ref.gltf", R"({"asset": {"version": "2.0"},
        "meshes": [{"primitives": [], "extras": {"ivm": "q.ivm"}}],
        "nodes": [{"mesh": 0, "translation": [0, 0, -3]}], "scenes": [{"nodes": [0]}], "scene": 0})");
    scene::Scene r;
    ASSERT_TRUE(load(gltf, &r));
    ASSERT_EQ(r.instances.size(), 1u);
    EXPECT_NEAR(r.instances[0].lo.z, -3.0, 1e-6);
    // Seen head-on with ambient occlusion only: a lone quad is never occluded, so the centre pixel is
    // exactly the default albedo 0.8 times the ambient radiance 1 (float storage).
    scene::RenderOptions o = smallOptions();
    o.ao = true;
    r.camera.eye = {0, 0, 0};
    r.camera.target = {0, 0, -3};
    r.camera.given = true;
    const scene::FloatImage img = scene::renderScene(r, o);
    EXPECT_FLOAT_EQ(img.rgb[3 * (4 * 8 + 4)], 0.8f);
}

}  // namespace
}  // namespace ivm
namespace ivm {
namespace {

// The estimator test's ground, made a rough metal (base 0.9, roughness 0.7: glTF's GGX lobe only,
// no diffuse part), under the same square light, optionally with the point light too.
std::string glossyGround(const TempDir& dir, const std::string& name, bool point_light) {
    SceneBuilder b;
    test::GltfMaterial metal;
    metal.base = {0.9, 0.9, 0.9};
    metal.metallic = 1;
    metal.roughness = 0.7;
    b.node(b.quad({-4, 0, -4}, {0, 0, 8}, {8, 0, 0}, b.material(metal)));
    test::GltfMaterial emitter;
    emitter.base = {0, 0, 0};
    emitter.emissive = {1, 1, 1};
    emitter.emissive_strength = 5;
    b.node(b.quad({-0.5, 1, -0.5}, {1, 0, 0}, {0, 0, 1}, b.material(emitter)));
    if (point_light) b.pointLight({1.5, 2, 0}, {1, 1, 1}, 10);  // beside the square, not shadowed by it
    b.camera({0, 0.25, 0}, {0, 0, 0}, {0, 0, -1}, 40);
    return b.write(dir.path().string(), name);
}

// The radiance the lobe reflects from the light square (radiance 5, y = 1, facing down) towards the
// eye at ground point p: the midpoint rule on an n x n grid of the integrand f L cos_x cos_l / r^2.
double glossyFromSquare(Vec3 p, Vec3 eye, int n) {
    const Vec3 v = scene::normalized(eye - p), up{0, 1, 0};
    const double alpha = scene::ggx::alphaOf(0.7), cell = 1.0 / n;
    double sum = 0;
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
            const Vec3 q{-0.5 + (i + 0.5) * cell, 1, -0.5 + (j + 0.5) * cell};
            const Vec3 to = q - p;
            const double r2 = scene::dot(to, to);
            const Vec3 l = to * (1 / std::sqrt(r2));
            sum += scene::ggx::evaluate(up, v, l, {0.9, 0.9, 0.9}, alpha).x * 5 * l.y * l.y / r2;
        }
    return sum * cell * cell;
}

TEST(SceneGlossy, RoughMetalPixelsUnbiasedAgainstTheQuadrature) {
    TempDir dir("scene_glossy");
    scene::Scene s;
    ASSERT_TRUE(load(glossyGround(dir, "glossy", false), &s));
    scene::RenderOptions o = smallOptions();
    const SeedStatistics st = overSeeds(s, o, kSeeds);
    const Vec3 eye = scene::cameraFor(s, o).eye;
    double variance = 0;
    for (uint32_t y = 0; y < o.height; ++y)
        for (uint32_t x = 0; x < o.width; ++x) {
            const size_t i = size_t(y) * o.width + x;
            const Vec3 p = groundPoint(s, o, x, y);
            const double coarse = glossyFromSquare(p, eye, 100), ref = glossyFromSquare(p, eye, 200);
            // The midpoint rule's error falls as 1 / n^2: that of the 200-grid is about a third of the
            // difference to the 100-grid; the whole difference is allowed.
            const double quadrature = std::fabs(ref - coarse);
            EXPECT_NEAR(st.mean[i], ref, kSigmas * st.standard_error[i] + kDeterministic * ref + quadrature)
                << "pixel " << x << "," << y;
            EXPECT_GT(ref, 0.1) << "the light is in the lobe";
            variance += st.variance[i];
        }
    EXPECT_GT(variance, 0.0) << "light-sampled, so noisy: the test sees the estimator, not a closed form";
}

// The segment after a glossy bounce skips the emitters it meets, counting on every emissive
// triangle being an area light that the glossy point light-sampled. That holds for a glTF file
// (RoughMetalPixelsUnbiasedAgainstTheQuadrature) and for an emissive referenced .ivm
// (SceneGltf.EmissiveReferencedIvmIsAnAreaLight); here for the same glTF inside a JSON scene file:
// the same area lights, and the same image to the bit.
TEST(SceneGlossy, JsonSceneEmittersAreAreaLightsToo) {
    TempDir dir("scene_glossy_json");
    const std::string gltf = glossyGround(dir, "glossy", false);
    const std::string json =
        test::writeSceneFile(dir.path().string(), "wrapped", std::filesystem::path(gltf).filename().string(), "", 1.0, "", 0);
    scene::Scene plain, wrapped;
    ASSERT_TRUE(load(gltf, &plain));
    ASSERT_TRUE(load(json, &wrapped));
    ASSERT_EQ(plain.area_lights.size(), 2u);
    ASSERT_EQ(wrapped.area_lights.size(), plain.area_lights.size());
    for (size_t i = 0; i < plain.area_lights.size(); ++i)
        for (int c = 0; c < 3; ++c) {
            EXPECT_EQ(wrapped.area_lights[i].v[c].x, plain.area_lights[i].v[c].x);
            EXPECT_EQ(wrapped.area_lights[i].v[c].y, plain.area_lights[i].v[c].y);
            EXPECT_EQ(wrapped.area_lights[i].v[c].z, plain.area_lights[i].v[c].z);
        }
    scene::RenderOptions o = smallOptions();
    scene::RenderStats st;
    const scene::FloatImage a = scene::renderScene(plain, o), b = scene::renderScene(wrapped, o, &st);
    EXPECT_TRUE(st.effects.at("glossy").ran);
    EXPECT_GT(st.effects.at("glossy").rays, 0u);
    EXPECT_TRUE(a.rgb == b.rgb) << "the JSON scene renders the glTF scene's image";
}

TEST(SceneGlossy, PointLightThroughTheLobeIsExact) {
    // The point light's part is the difference of two renders with the same seed, with and without it.
    TempDir dir("scene_glossy_point");
    scene::Scene with, without;
    ASSERT_TRUE(load(glossyGround(dir, "with", true), &with));
    ASSERT_TRUE(load(glossyGround(dir, "without", false), &without));
    scene::RenderOptions o = smallOptions();
    o.samples = 4;
    const scene::FloatImage a = scene::renderScene(with, o), b = scene::renderScene(without, o);
    const Vec3 eye = scene::cameraFor(with, o).eye;
    for (uint32_t y = 0; y < o.height; ++y)
        for (uint32_t x = 0; x < o.width; ++x) {
            const Vec3 p = groundPoint(with, o, x, y), to = Vec3{1.5, 2, 0} - p;
            const double r2 = scene::dot(to, to);
            const Vec3 l = to * (1 / std::sqrt(r2));
            const double ref = scene::ggx::evaluate({0, 1, 0}, scene::normalized(eye - p), l, {0.9, 0.9, 0.9},
                                                    scene::ggx::alphaOf(0.7)).x * 10 * l.y / r2;
            // Same seed, same light streams: the area light's part cancels exactly up to float32 storage.
            const size_t i = 3 * (size_t(y) * o.width + x);
            EXPECT_NEAR(double(a.rgb[i]) - b.rgb[i], ref, kDeterministic * (ref + b.rgb[i])) << x << "," << y;
        }
}

TEST(SceneGlossy, TheGlossyEffectRunsOnlyForARoughMetal) {
    TempDir dir("scene_glossy_effects");
    const auto rough = effectsOf(dir, glossyGround(dir, "rough", false));
    EXPECT_TRUE(rough["glossy"]["ran"].get<bool>());
    // 16 x 12 x 4 camera rays on the metal, one glossy bounce each unless reflected below the surface.
    EXPECT_GT(rough["glossy"]["rays"], 0u);
    EXPECT_LE(rough["glossy"]["rays"], 16u * 12 * 4);
    EXPECT_FALSE(rough["reflection"]["ran"].get<bool>()) << "rough metal is not a mirror";
    const auto plain = effectsOf(dir, groundScene(dir, "plain", true, false, true, false).gltf);
    EXPECT_FALSE(plain["glossy"]["ran"].get<bool>());
    EXPECT_EQ(plain["glossy"]["rays"], 0u);
}

}  // namespace
}  // namespace ivm
namespace ivm {
namespace {

TEST(SceneGltf, VertexNormalsAreInterpolatedForShading) {
    // A diffuse quad [-0.5, 0.5]^2 at y = 0 whose corner normals are the affine field N(x, z) =
    // (4x, 1, -2z) at its corners, all of one length sqrt(6), written unit: interpolating them over
    // either triangle gives N(p) / sqrt(6) exactly, so the reference shading normal is unit(N(p)).
    TempDir dir("scene_vertex_normals");
    SceneBuilder b;
    test::GltfMaterial grey;
    grey.base = {0.5, 0.5, 0.5};
    const double k = 1 / std::sqrt(6.0);
    const auto field = [&](double x, double z) { return test::Vec{4 * x * k, k, -2 * z * k}; };
    b.node(b.quad({-0.5, 0, -0.5}, {0, 0, 1}, {1, 0, 0}, b.material(grey),
                  {field(-0.5, -0.5), field(-0.5, 0.5), field(0.5, 0.5), field(0.5, -0.5)}));
    const Vec3 to_light = scene::normalized({0.3, 1, -0.2});
    b.directionalLight({-to_light.x, -to_light.y, -to_light.z}, {1, 1, 1}, 2);
    b.camera({0, 0.25, 0}, {0, 0, 0}, {0, 0, -1}, 40);
    scene::Scene s;
    ASSERT_TRUE(load(b.write(dir.path().string(), "normals"), &s));
    ASSERT_EQ(s.meshes[0].corner_normals.size(), 18u);
    scene::RenderOptions o = smallOptions();
    o.samples = 1;
    const scene::FloatImage img = scene::renderScene(s, o);
    double largest_tilt_effect = 0;
    for (uint32_t y = 0; y < o.height; ++y)
        for (uint32_t x = 0; x < o.width; ++x) {
            const Vec3 p = groundPoint(s, o, x, y);
            const Vec3 ns = scene::normalized({4 * p.x, 1, -2 * p.z});
            const double ref = 0.5 / kPi * 2 * scene::dot(ns, to_light), flat = 0.5 / kPi * 2 * to_light.y;
            // Deterministic: the directional light has no samples to average.
            EXPECT_NEAR(img.rgb[3 * (size_t(y) * o.width + x)], ref, kDeterministic * ref) << x << "," << y;
            largest_tilt_effect = std::max(largest_tilt_effect, std::fabs(ref - flat) / ref);
        }
    EXPECT_GT(largest_tilt_effect, 1e3 * kDeterministic) << "the geometric normal would fail the bound";
}

}  // namespace
}  // namespace ivm
