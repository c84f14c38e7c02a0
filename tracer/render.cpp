#include "render.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csetjmp>

#include <png.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "vec3.h"

namespace ivm {
namespace {

constexpr double kPi = 3.14159265358979323846;

using vec3::cross;
using vec3::dot;
using vec3::sub;

double normalize(double* v) {
    const double l = std::sqrt(dot(v, v));
    if (l > 0)
        for (int k = 0; k < 3; ++k) v[k] /= l;
    return l;
}

// Orthonormal camera frame: forward, right, up.
struct Basis {
    double f[3], r[3], u[3];
};
Basis basisOf(const Camera& c) {
    Basis b;
    sub(c.target, c.eye, b.f);
    normalize(b.f);
    cross(b.f, c.up, b.r);
    normalize(b.r);
    cross(b.r, b.f, b.u);
    return b;
}

uint8_t quantize(double v) {
    v = std::min(255.0, std::max(0.0, v));
    return static_cast<uint8_t>(std::lround(v));
}

}  // namespace

bool validCamera(const Camera& c, std::string* why) {
    auto fail = [&](const char* w) {
        if (why) *why = w;
        return false;
    };
    for (int k = 0; k < 3; ++k)
        if (!std::isfinite(c.eye[k]) || !std::isfinite(c.target[k]) || !std::isfinite(c.up[k]))
            return fail("camera vectors must be finite");
    if (!(c.fov_deg > 0 && c.fov_deg < 180)) return fail("field of view must be between 0 and 180 degrees");
    double f[3], r[3];
    sub(c.target, c.eye, f);
    if (normalize(f) == 0) return fail("eye and target are the same point");
    double up[3] = {c.up[0], c.up[1], c.up[2]};
    if (normalize(up) == 0) return fail("up vector is zero");
    cross(f, up, r);
    if (std::sqrt(dot(r, r)) < 1e-9) return fail("up vector is parallel to the view direction");
    return true;
}

Camera defaultCamera(const Tracer& tracer, uint32_t width, uint32_t height, double fov_deg) {
    double lo[3] = {-0.5, -0.5, -0.5}, hi[3] = {0.5, 0.5, 0.5};
    tracer.worldBounds(lo, hi);
    Camera cam;
    cam.fov_deg = fov_deg;
    double radius = 0;
    for (int k = 0; k < 3; ++k) {
        cam.target[k] = 0.5 * lo[k] + 0.5 * hi[k];
        radius += (hi[k] - lo[k]) * (hi[k] - lo[k]);
    }
    radius = 0.5 * std::sqrt(radius);
    if (!(radius > 0)) radius = 1;  // a point-like mesh still gets a sensible view
    cam.up[0] = 0;
    cam.up[1] = 1;
    cam.up[2] = 0;
    double dir[3] = {0.55, 0.45, 1.0};  // from the target towards the eye
    normalize(dir);
    for (int k = 0; k < 3; ++k) cam.eye[k] = cam.target[k] + dir[k];  // for the basis only
    const Basis b = basisOf(cam);

    // The nearest eye distance at which every corner of the box projects inside the picture, with a
    // margin of about 8% on each side: a corner at (x, y) across and z towards the eye needs
    // distance >= z + |x| / tan(half horizontal fov) and >= z + |y| / tan(half vertical fov).
    const double aspect = height ? double(width) / height : 1.0;
    const double tan_v = 0.92 * std::tan(0.5 * fov_deg * kPi / 180), tan_h = tan_v * aspect;
    double distance = 0.01 * radius;
    for (int corner = 0; corner < 8; ++corner) {
        double p[3];
        for (int k = 0; k < 3; ++k) p[k] = ((corner >> k) & 1 ? hi[k] : lo[k]) - cam.target[k];
        const double x = dot(p, b.r), y = dot(p, b.u), z = -dot(p, b.f);
        distance = std::max({distance, z + std::fabs(x) / tan_h, z + std::fabs(y) / tan_v, z + 0.01 * radius});
    }
    for (int k = 0; k < 3; ++k) cam.eye[k] = cam.target[k] + distance * dir[k];
    return cam;
}

Ray primaryRay(const Camera& c, uint32_t width, uint32_t height, uint32_t x, uint32_t y) {
    const Basis b = basisOf(c);
    const double th = std::tan(0.5 * c.fov_deg * kPi / 180);
    const double aspect = double(width) / height;
    const double px = (2.0 * (x + 0.5) / width - 1.0) * th * aspect;
    const double py = (1.0 - 2.0 * (y + 0.5) / height) * th;
    Ray ray;
    for (int k = 0; k < 3; ++k) {
        ray.origin[k] = c.eye[k];
        ray.dir[k] = (b.f[k] + px * b.r[k]) + py * b.u[k];
    }
    normalize(ray.dir);
    return ray;
}

void shadePixel(const Ray& ray, const Hit& hit, Shading shading, uint8_t rgb[3]) {
    if (!hit.valid()) {
        for (int k = 0; k < 3; ++k) rgb[k] = kBackground[k];
        return;
    }
    if (shading == Shading::kNormals) {
        for (int k = 0; k < 3; ++k) rgb[k] = quantize(127.5 * (double(hit.normal[k]) + 1.0));
        return;
    }
    double nd = 0;
    for (int k = 0; k < 3; ++k) nd += double(hit.normal[k]) * ray.dir[k];
    const double shade = kAmbient + (1 - kAmbient) * std::fabs(nd);
    // Front faces (seen from their counter-clockwise side) warm, back faces blue.
    static const double front[3] = {235, 225, 205}, back[3] = {120, 150, 230};
    const double* base = nd <= 0 ? front : back;
    for (int k = 0; k < 3; ++k) rgb[k] = quantize(base[k] * shade);
}

Image render(const Tracer& tracer, const Camera& camera, const RenderSettings& s, RenderStats* stats) {
    Image img;
    img.width = s.width;
    img.height = s.height;
    img.rgb.assign(3ull * s.width * s.height, 0);
    if (!s.width || !s.height) return img;
    const uint32_t ts = std::max(1u, s.tile_size);
    const uint32_t tiles_x = (s.width + ts - 1) / ts, tiles_y = (s.height + ts - 1) / ts;
    std::vector<uint64_t> tile_hits(size_t(tiles_x) * tiles_y, 0);

    auto shadeTile = [&](uint32_t tile) {
        const uint32_t x0 = (tile % tiles_x) * ts, y0 = (tile / tiles_x) * ts;
        const uint32_t x1 = std::min(s.width, x0 + ts), y1 = std::min(s.height, y0 + ts);
        uint64_t hits = 0;
        for (uint32_t y = y0; y < y1; ++y)
            for (uint32_t x = x0; x < x1; ++x) {
                const Ray ray = primaryRay(camera, s.width, s.height, x, y);
                const Hit hit = tracer.intersect(ray);
                hits += hit.valid();
                shadePixel(ray, hit, s.shading, &img.rgb[3 * (size_t(y) * s.width + x)]);
            }
        tile_hits[tile] = hits;
    };

    const auto start = std::chrono::steady_clock::now();
    tbb::task_arena arena(s.threads ? static_cast<int>(s.threads) : tbb::task_arena::automatic);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<uint32_t>(0, tiles_x * tiles_y, 1), [&](const tbb::blocked_range<uint32_t>& r) {
            for (uint32_t t = r.begin(); t != r.end(); ++t) shadeTile(t);
        });
    });
    const auto end = std::chrono::steady_clock::now();
    if (stats) {
        stats->rays = uint64_t(s.width) * s.height;
        stats->hits = 0;
        for (uint64_t h : tile_hits) stats->hits += h;
        stats->seconds = std::chrono::duration<double>(end - start).count();
    }
    return img;
}

namespace {
struct PngSink {
    std::vector<uint8_t>* out;
    std::string message;
};
void pngWrite(png_structp png, png_bytep data, png_size_t size) {
    auto* sink = static_cast<PngSink*>(png_get_io_ptr(png));
    sink->out->insert(sink->out->end(), data, data + size);
}
void pngFlush(png_structp) {}
void pngError(png_structp png, png_const_charp msg) {
    auto* sink = static_cast<PngSink*>(png_get_error_ptr(png));
    sink->message = msg ? msg : "libpng error";
    png_longjmp(png, 1);
}
void pngWarning(png_structp, png_const_charp) {}
}  // namespace

bool encodePng(const Image& image, std::vector<uint8_t>* out, std::string* error) {
    out->clear();
    if (!image.width || !image.height || image.rgb.size() != 3ull * image.width * image.height) {
        if (error) *error = "image is empty or inconsistent";
        return false;
    }
    PngSink sink{out, {}};
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &sink, pngError, pngWarning);
    if (!png) {
        if (error) *error = "cannot create PNG encoder";
        return false;
    }
    png_infop info = png_create_info_struct(png);
    if (!info || setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, info ? &info : nullptr);
        if (error) *error = sink.message.empty() ? "PNG encoding failed" : sink.message;
        out->clear();
        return false;
    }
    png_set_write_fn(png, &sink, pngWrite, pngFlush);
    png_set_IHDR(png, info, image.width, image.height, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (uint32_t y = 0; y < image.height; ++y)
        png_write_row(png, const_cast<png_bytep>(image.pixel(0, y)));
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
    return true;
}

}  // namespace ivm
