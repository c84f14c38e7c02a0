// ivm render: a picture of an .ivm file traced by the reference CPU tracer or the Vulkan one, as PNG.
#include <CLI/CLI.hpp>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "backend.h"
#include "commands.h"
#include "diagnostics.h"
#include "exit_codes.h"
#include "open_ivm.h"
#include "render.h"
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
    bool force = false, stats = false;
};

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

    OpenedIvm opened;
    Finding finding;
    std::string io_error;
    if (!openIvm(o.input, IVM_CHECK_ALL, &opened, &finding, &io_error)) {
        reportError(o.input, io_error.empty() ? formatFinding(finding) : io_error);
        return kExitFailed;
    }
    // The CPU tracer frames the default camera (its world bounds) for either backend.
    const Tracer tracer(opened.file);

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
        if (!openVulkanTracer(opened.file, o.input, &gpu, &code)) return code;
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
    if (o.stats) {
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
        "Headlight shading: warm grey front faces (vertices counter-clockwise), blue back faces.");
    auto o = std::make_shared<RenderOptions>();
    cmd->add_option("file", o->input, "The .ivm file to render")->required();
    cmd->add_option("-o,--output", o->output, "The PNG file to write (required)")->required();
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
    cmd->add_flag("--stats", o->stats, "Print size, ray count, time and rays/s on stderr (default: off)");
    cmd->callback([o, exit_code]() { *exit_code = run(*o); });
    return cmd;
}

}  // namespace ivm
