// A minimal OpenEXR reader and writer of our own (Debian 12's libopenexr-dev is not among the
// project's packages): single-part scanline files without compression, channels R, G, B (A and any
// other channel ignored on reading) of type HALF or FLOAT. Written files are FLOAT, one scanline per
// block, increasing Y, with the eight attributes the format requires.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace ivm::scene {

// Linear RGB, rows top to bottom (y = 0 first), 3 floats per pixel.
struct FloatImage {
    uint32_t width = 0, height = 0;
    std::vector<float> rgb;
};

std::vector<uint8_t> encodeExr(const FloatImage& image);
// False with `error` naming what is wrong (compression, tiles, missing channels, truncation, ...).
bool decodeExr(const uint8_t* data, size_t size, FloatImage* out, std::string* error);

float halfToFloat(uint16_t h);

}  // namespace ivm::scene
