// ivm render: a picture of an .ivm file traced by the reference CPU tracer or the Vulkan one, as PNG
// (headlight or normals shading); or of a scene (glTF 2.0, or the JSON scene file of
// docs/scene-format.md) rendered by scene/renderer.h with only the effects the scene calls for, as
// PNG or EXR.
#include <CLI/CLI.hpp>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "backend.h"
#include "commands.h"
#include "diagnostics.h"
#include "exit_codes.h"
#include "open_ivm.h"
#include "output.h"
#include "render.h"
#include "renderer.h"
#include "scene.h"
#include "tracer.h"
#include "writer.h"

#ifdef IVM_HAVE_VULKAN
#include "vulkan_render.h"
#endif

namespace ivm {
namespace {

struct RenderOptions {
    std::string input, output;
    uint32_t width = 800, height = 600;
    std::string eye, target, up;
    double fov = 45;
    std::string shade = "headlight";
    std::string backend = "cpu";
    uint32_t threads = 0;
    bool force = false, stats = false, watertight = false;
    std::string stats_path;  // --stats FILE.json
    // Scenes only.
    uint32_t samples = 16;
    uint64_t seed = 1;
    std::string estimator = "combined", light_samples = "independent";
    bool ao = false, no_jitter = false;
    uint32_t ao_samples = 4;
};

// An .ivm file (by extension or by its identifier) is drawn as before; anything else is a scene.
bool isIvmInput(const std::string& path) {
    if (path.size() >= 4 && path.compare(path.size() - 4, 4, ".ivm") == 0) return true;
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return true;  // let openIvm report the unreadable file as before
    unsigned char head[4] = {0, 0, 0, 0};
    const size_t n = std::fread(head, 1, 4, f);
    std::fclose(f);
    return n == 4 && head[0] == 0x89 && head[1] == 'I' && head[2] == 'V' && head[3] == 'M';
}

bool writeText(const std::string& path, const std::string& text, bool force) {
    std::string why;
    if (writeFileAtomic(path, std::vector<uint8_t>(text.begin(), text.end()), force, &why) != WriteStatus::kOk) {
        reportError(path, why);
        return false;
    }
    return true;
}

// "X,Y,Z" with three finite numbers.
bool parseVector(const std::string& text, double out[3]) {
    const char* p = text.c_str();
    for (int k = 0; k < 3; ++k) {
        char* end = nullptr;
        errno = 0;
        out[k] = std::strtod(p, &end);
        if (end == p || errno == ERANGE || !std::isfinite(out[k])) return false;
        p = end;
        if (k < 2) {
            if (*p != ',') return false;
            ++p;
        }
    }
    return *p == '\0';
}

int runScene(const RenderOptions& o, const double* eye, const double* target, const double* up) {
    if (o.shade != "headlight") {
        reportError("", "--shade applies to .ivm files only", "a scene is shaded by its materials and lights");
        return kExitUsage;
    }
    if (o.backend != "cpu") {
        reportError("", "--backend applies to .ivm files only", "scenes are rendered on the CPU");
        return kExitUsage;
    }
    if (o.watertight) {
        reportError("", "--watertight applies to .ivm files only", "scenes are traced with the plain test");
        return kExitUsage;
    }
    std::string why;
    std::vector<uint8_t> probe;
    if (!scene::encodeImage(scene::FloatImage{1, 1, {0, 0, 0}}, o.output, &probe, &why)) {
        reportError(o.output, why);
        return kExitUsage;
    }
    scene::Scene s;
    if (!scene::loadScene(o.input, &s, &why)) {
        reportError(o.input, why);
        return kExitFailed;
    }
    scene::RenderOptions ro;
    ro.width = o.width;
    ro.height = o.height;
    ro.samples = o.samples;
    ro.seed = o.seed;
    ro.threads = o.threads;
    ro.estimator = o.estimator == "importance"   ? scene::Estimator::kImportance
                   : o.estimator == "correlated" ? scene::Estimator::kCorrelated
                                                 : scene::Estimator::kCombined;
    ro.dependent = o.light_samples == "dependent";
    ro.jitter = !o.no_jitter;
    ro.ao = o.ao;
    ro.ao_samples = o.ao_samples;
    if (eye || target || up) {
        scene::SceneCamera c = scene::cameraFor(s, ro);
        for (int k = 0; k < 3; ++k) {
            if (eye) c.eye[k] = eye[k];
            if (target) c.target[k] = target[k];
            if (up) c.up[k] = up[k];
        }
        c.yfov_deg = o.fov;
        c.given = true;
        s.camera = c;
    }
    const scene::SceneCamera c = scene::cameraFor(s, ro);
    Camera check;
    for (int k = 0; k < 3; ++k) {
        check.eye[k] = c.eye[k];
        check.target[k] = c.target[k];
        check.up[k] = c.up[k];
    }
    check.fov_deg = c.yfov_deg;
    if (!validCamera(check, &why)) {
        reportError(o.input, "invalid camera", why);
        return kExitUsage;
    }
    scene::ProgressBar bar(::isatty(STDERR_FILENO) == 1, [](const std::string& text) { writeStderr(text); });
    if (bar.enabled()) ro.progress = [&bar](double f) { bar.update(f); };
    scene::RenderStats stats;
    const scene::FloatImage image = scene::renderScene(s, ro, &stats);
    std::vector<uint8_t> bytes;
    if (!scene::encodeImage(image, o.output, &bytes, &why)) {
        reportError(o.output, "cannot encode the image", why);
        return kExitCannotWrite;
    }
    if (writeFileAtomic(o.output, bytes, o.force, &why) != WriteStatus::kOk) {
        reportError(o.output, why);
        return kExitCannotWrite;
    }
    if (!o.stats_path.empty() && !writeText(o.stats_path, stats.json(ro, o.input), o.force)) return kExitCannotWrite;
    if (o.stats && o.stats_path.empty()) {
        std::string line = std::to_string(o.width) + "x" + std::to_string(o.height) + ", " + std::to_string(o.samples) +
                           " samples, " + std::to_string(stats.seconds) + " s; rays:";
        for (const auto& [name, e] : stats.effects)
            if (e.ran) line += " " + name + " " + std::to_string(e.rays);
        report(Severity::kInfo, o.output, line);
    }
    return kExitOk;
}

int run(const RenderOptions& o) {
    // Usage problems first, before touching any file.
    double eye[3], target[3], up[3];
    const struct {
        const std::string* text;
        const char* name;
        double* out;
    } vectors[] = {{&o.eye, "--eye", eye}, {&o.target, "--target", target}, {&o.up, "--up", up}};
    for (const auto& v : vectors) {
        if (!v.text->empty() && !parseVector(*v.text, v.out)) {
            reportError("", std::string(v.name) + " must be three numbers X,Y,Z", "got '" + *v.text + "'");
            return kExitUsage;
        }
    }
    if (!(o.fov > 0 && o.fov < 180)) {
        reportError("", "--fov must be between 0 and 180 degrees", "got " + std::to_string(o.fov));
        return kExitUsage;
    }

    if (!isIvmInput(o.input)) return runScene(o, o.eye.empty() ? nullptr : eye, o.target.empty() ? nullptr : target,
                                              o.up.empty() ? nullptr : up);

    OpenedIvm opened;
    if (!openIvmOrReport(o.input, IVM_CHECK_ALL, &opened)) return kExitFailed;
    // The CPU tracer frames the default camera (its world bounds) for either backend.
    Tracer::Settings tracer_settings;
    tracer_settings.watertight = o.watertight;
    const Tracer tracer(opened.file, tracer_settings);

    Camera camera = defaultCamera(tracer, o.width, o.height, o.fov);
    for (int k = 0; k < 3; ++k) {
        if (!o.eye.empty()) camera.eye[k] = eye[k];
        if (!o.target.empty()) camera.target[k] = target[k];
        if (!o.up.empty()) camera.up[k] = up[k];
    }
    std::string why;
    if (!validCamera(camera, &why)) {
        reportError("", "invalid camera", why);
        return kExitUsage;
    }

    RenderSettings settings;
    settings.width = o.width;
    settings.height = o.height;
    settings.threads = o.threads;
    settings.shading = o.shade == "normals" ? Shading::kNormals : Shading::kHeadlight;
    RenderStats stats;
    Image image;
    std::string device = "cpu";
    if (o.backend == "vulkan") {
        VulkanTracerPtr gpu;
        int code = kExitOk;
        if (!openVulkanTracer(opened.file, o.input, &gpu, &code, o.watertight)) return code;
#ifdef IVM_HAVE_VULKAN
        device = "vulkan on " + gpu->device().name;
        try {
            image = gpu::renderVulkan(*gpu, camera, settings, &stats);
        } catch (const gpu::GpuError& e) {
            reportError(o.input, "the vulkan backend failed", e.what());
            return kExitFailed;
        }
#endif
    } else {
        image = render(tracer, camera, settings, &stats);
    }

    std::vector<uint8_t> png;
    if (!encodePng(image, &png, &why)) {
        reportError(o.output, "cannot encode PNG", why);
        return kExitCannotWrite;
    }
    if (writeFileAtomic(o.output, png, o.force, &why) != WriteStatus::kOk) {
        reportError(o.output, why);
        return kExitCannotWrite;
    }
    if (!o.stats_path.empty()) {
        nlohmann::ordered_json j;
        j["generator"] = generatorName();
        j["scene"] = o.input;
        j["width"] = o.width;
        j["height"] = o.height;
        j["seconds"] = stats.seconds;
        j["effects"]["primary"] = {{"ran", true}, {"rays", stats.rays}};
        j["rays"] = stats.rays;
        if (!writeText(o.stats_path, j.dump(2) + "\n", o.force)) return kExitCannotWrite;
    }
    if (o.stats && o.stats_path.empty()) {
        char line[512];
        std::snprintf(line, sizeof line,
                      "%ux%u, %u of %u triangles traceable, %llu rays (%llu hits) in %.3f s: %.3f Mrays/s; "
                      "eye %.9g,%.9g,%.9g target %.9g,%.9g,%.9g; %s",
                      o.width, o.height, tracer.traceableTriangles(), opened.file.triangle_count,
                      static_cast<unsigned long long>(stats.rays), static_cast<unsigned long long>(stats.hits),
                      stats.seconds, stats.seconds > 0 ? stats.rays / stats.seconds * 1e-6 : 0.0, camera.eye[0],
                      camera.eye[1], camera.eye[2], camera.target[0], camera.target[1], camera.target[2], device.c_str());
        report(Severity::kInfo, o.output, line);
    }
    return kExitOk;
}

}  // namespace

CLI::App* addRenderCommand(CLI::App& app, int* exit_code) {
    CLI::App* cmd = app.add_subcommand(
        "render", "Render a picture of an .ivm file (CPU or Vulkan tracer, headlight shading) as PNG.");
    cmd->footer(
        "Example: ivm render bunny.ivm -o bunny.png --width 1024 --height 768\n"
        "The file is fully validated first (as 'ivm check' does); an invalid file is refused.\n"
        "Headlight shading: warm grey front faces (vertices counter-clockwise), blue back faces.\n"
        "Scenes: ivm render scene.gltf -o out.exr --samples 64 --stats=stats.json; only the effects the scene "
        "calls for are simulated; a progress bar is drawn when stderr is a terminal.");
    auto o = std::make_shared<RenderOptions>();
    cmd->add_option("file", o->input, "The .ivm file or scene (.gltf, .glb, scene .json) to render")->required();
    cmd->add_option("-o,--output", o->output, "The image to write: PNG; scenes also EXR (by extension) (required)")->required();
    cmd->add_option("--width", o->width, "Picture width in pixels (default: 800)")->check(CLI::Range(1u, 16384u));
    cmd->add_option("--height", o->height, "Picture height in pixels (default: 600)")->check(CLI::Range(1u, 16384u));
    cmd->add_option("--eye", o->eye,
                    "Camera position X,Y,Z in world coordinates (default: framing the mesh from the +x+y+z side)");
    cmd->add_option("--target", o->target, "Point the camera looks at, X,Y,Z (default: the centre of the mesh's bounds)");
    cmd->add_option("--up", o->up, "Camera up direction X,Y,Z (default: 0,1,0)");
    cmd->add_option("--fov", o->fov, "Vertical field of view in degrees, in (0, 180) (default: 45)");
    cmd->add_option("--shade", o->shade,
                    "headlight: grey by |n.d|, front faces warm, back faces blue; normals: the geometric normal "
                    "as RGB (default: headlight)")
        ->check(CLI::IsMember({"headlight", "normals"}));
    cmd->add_option("--backend", o->backend, kBackendHelp)->check(CLI::IsMember({"cpu", "vulkan"}));
    cmd->add_option("--threads", o->threads, "Render threads; 0: all cores; the picture is the same for any (default: 0)");
    cmd->add_flag("--force", o->force, "Overwrite an existing output (default: off)");
    cmd->add_flag("--watertight", o->watertight,
                  ".ivm files: the watertight test, no ray slips between triangles sharing an edge (default: off)");
    cmd->add_option("--stats", o->stats_path,
                    "Alone: print size, rays and time on stderr. With FILE.json (--stats=FILE.json, or last): write "
                    "the effects that ran, rays per effect and time as JSON (default: off)")
        ->expected(0, 1);
    cmd->add_option("--samples", o->samples, "Scenes: pixel samples (default: 16)")->check(CLI::Range(1u, 1u << 20));
    cmd->add_option("--seed", o->seed, "Scenes: random seed; the same seed gives the same bytes (default: 1)");
    cmd->add_option("--estimator", o->estimator,
                    "Scenes: direct light from area lights and the environment by importance, correlated or "
                    "combined sampling (default: combined)")
        ->check(CLI::IsMember({"importance", "correlated", "combined"}));
    cmd->add_option("--light-samples", o->light_samples,
                    "Scenes: independent (per pixel) or dependent (shared by all pixels) light samples (default: independent)")
        ->check(CLI::IsMember({"independent", "dependent"}));
    cmd->add_flag("--ao", o->ao, "Scenes: add ambient occlusion (an ambient light of radiance 1 shadowed by AO rays) (default: off)");
    cmd->add_option("--ao-samples", o->ao_samples, "Scenes: AO rays per shading point (default: 4)")->check(CLI::Range(1u, 1024u));
    cmd->add_flag("--no-jitter", o->no_jitter, "Scenes: every pixel sample through the pixel centre (default: off)");
    cmd->callback([o, cmd, exit_code]() {
        o->stats = cmd->count("--stats") > 0;
        *exit_code = run(*o);
    });
    return cmd;
}

}  // namespace ivm
