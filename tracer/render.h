// Pictures of a traced mesh: a pinhole camera, headlight shading, PNG encoding.
//
// The picture depends only on the mesh, the camera and the size: every pixel is one primary ray
// through its centre, so any number of threads gives the same bytes.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tracer.h"

namespace ivm {

struct Camera {
    double eye[3] = {0, 0, 1};     // world coordinates
    double target[3] = {0, 0, 0};  // the centre of the picture looks at this point
    double up[3] = {0, 1, 0};      // need not be orthogonal to the view direction
    double fov_deg = 45;           // vertical field of view, degrees, in (0, 180)
};

// Whether the camera can make a picture: finite, eye != target, up not parallel to the view, fov in
// (0, 180). `why` says what is wrong.
bool validCamera(const Camera& camera, std::string* why);

// A camera that frames the tracer's world bounds: looks at the box centre from a fixed oblique
// direction (+x, +y, +z side, up +y), as close as it can while all eight corners of the box stay in
// the picture with a margin. For an empty mesh, the unit box at the origin.
Camera defaultCamera(const Tracer& tracer, uint32_t width, uint32_t height, double fov_deg = 45);

// 8-bit RGB, rows top to bottom.
struct Image {
    uint32_t width = 0, height = 0;
    std::vector<uint8_t> rgb;  // 3 * width * height
    const uint8_t* pixel(uint32_t x, uint32_t y) const { return &rgb[3 * (size_t(y) * width + x)]; }
};

enum class Shading {
    kHeadlight,  // grey by ambient + (1 - ambient) |n.d|: warm for front faces, blue for back faces
    kNormals,    // the unit geometric normal n as colour: 255 * (n + 1) / 2 per channel
};

struct RenderSettings {
    uint32_t width = 800, height = 600;
    Shading shading = Shading::kHeadlight;
    uint32_t threads = 0;        // 0: all cores; the picture is the same for any count
    uint32_t tile_size = 16;     // pixels per tile side; tiles are the unit of parallel work
};

struct RenderStats {
    uint64_t rays = 0;
    uint64_t hits = 0;
    double seconds = 0;  // wall time of the tracing alone
};

// Background colour and shading: a hit is shaded grey by the headlight term
// ambient + (1 - ambient) * |n . d| (d the unit ray direction), a miss is the background.
inline constexpr uint8_t kBackground[3] = {24, 26, 32};
inline constexpr double kAmbient = 0.12;

// The primary ray of pixel (x, y) (centre of the pixel), direction of unit length.
Ray primaryRay(const Camera& camera, uint32_t width, uint32_t height, uint32_t x, uint32_t y);

// The colour of a pixel whose primary ray is `ray` and whose closest hit is `hit` (invalid: a miss).
void shadePixel(const Ray& ray, const Hit& hit, Shading shading, uint8_t rgb[3]);

Image render(const Tracer& tracer, const Camera& camera, const RenderSettings& settings, RenderStats* stats = nullptr);

// PNG bytes of an image (8-bit RGB, no time or text chunks: deterministic). False with `error` set
// when libpng fails.
bool encodePng(const Image& image, std::vector<uint8_t>* out, std::string* error);

}  // namespace ivm
