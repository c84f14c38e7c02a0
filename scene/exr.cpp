// OpenEXR 2 scanline files, uncompressed (see exr.h). Layout (openexr.com "OpenEXR File Layout"):
// magic 20000630, version 2 with no flag bits, header attributes (name\0 type\0 int32 size, value)
// ended by a 0 byte, a table of one uint64 offset per scanline block, then blocks of
// (int32 y, int32 byte count, each channel's values for the line, channels in the header's order).
#include "exr.h"

#include <algorithm>
#include <cstring>
#include <map>

namespace ivm::scene {
namespace {

void put32(std::vector<uint8_t>* o, uint32_t v) {
    for (int k = 0; k < 4; ++k) o->push_back(uint8_t(v >> (8 * k)));
}
void put64(std::vector<uint8_t>* o, uint64_t v) {
    for (int k = 0; k < 8; ++k) o->push_back(uint8_t(v >> (8 * k)));
}
void putFloat(std::vector<uint8_t>* o, float f) {
    uint32_t u;
    std::memcpy(&u, &f, 4);
    put32(o, u);
}
void putString(std::vector<uint8_t>* o, const char* s) { o->insert(o->end(), s, s + std::strlen(s) + 1); }
void attribute(std::vector<uint8_t>* o, const char* name, const char* type, const std::vector<uint8_t>& value) {
    putString(o, name);
    putString(o, type);
    put32(o, uint32_t(value.size()));
    o->insert(o->end(), value.begin(), value.end());
}
uint32_t get32(const uint8_t* p) { return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24; }
uint64_t get64(const uint8_t* p) { return uint64_t(get32(p)) | uint64_t(get32(p + 4)) << 32; }

}  // namespace

float halfToFloat(uint16_t h) {
    const uint32_t sign = uint32_t(h >> 15) << 31, exponent = (h >> 10) & 31, mantissa = h & 1023;
    uint32_t bits;
    if (exponent == 0) {
        if (mantissa == 0) {
            bits = sign;
        } else {  // subnormal: value = mantissa * 2^-24
            const float f = float(mantissa) * (1.0f / 16777216.0f);
            std::memcpy(&bits, &f, 4);
            bits |= sign;
        }
    } else if (exponent == 31) {
        bits = sign | 0x7F800000u | (mantissa << 13);
    } else {
        bits = sign | ((exponent + 112) << 23) | (mantissa << 13);
    }
    float f;
    std::memcpy(&f, &bits, 4);
    return f;
}

std::vector<uint8_t> encodeExr(const FloatImage& img) {
    std::vector<uint8_t> o;
    put32(&o, 20000630);
    put32(&o, 2);
    std::vector<uint8_t> v;
    for (const char* c : {"B", "G", "R"}) {  // channel list, sorted by name as the format requires
        putString(&v, c);
        put32(&v, 2);  // FLOAT
        put32(&v, 0);  // pLinear (1 byte) + 3 reserved
        put32(&v, 1);  // xSampling
        put32(&v, 1);  // ySampling
    }
    v.push_back(0);
    attribute(&o, "channels", "chlist", v);
    attribute(&o, "compression", "compression", {0});
    v.clear();
    for (uint32_t x : {0u, 0u, img.width - 1, img.height - 1}) put32(&v, x);
    attribute(&o, "dataWindow", "box2i", v);
    attribute(&o, "displayWindow", "box2i", v);
    attribute(&o, "lineOrder", "lineOrder", {0});
    v.clear();
    putFloat(&v, 1.0f);
    attribute(&o, "pixelAspectRatio", "float", v);
    v.clear();
    putFloat(&v, 0.0f);
    putFloat(&v, 0.0f);
    attribute(&o, "screenWindowCenter", "v2f", v);
    v.clear();
    putFloat(&v, 1.0f);
    attribute(&o, "screenWindowWidth", "float", v);
    o.push_back(0);
    const uint64_t block = 8 + 12ull * img.width;
    const uint64_t table_end = o.size() + 8ull * img.height;
    for (uint32_t y = 0; y < img.height; ++y) put64(&o, table_end + y * block);
    for (uint32_t y = 0; y < img.height; ++y) {
        put32(&o, y);
        put32(&o, uint32_t(12ull * img.width));
        for (int channel : {2, 1, 0})
            for (uint32_t x = 0; x < img.width; ++x) putFloat(&o, img.rgb[3 * (size_t(y) * img.width + x) + channel]);
    }
    return o;
}

bool decodeExr(const uint8_t* data, size_t size, FloatImage* out, std::string* error) {
    const auto fail = [&](const std::string& why) {
        *error = why;
        return false;
    };
    if (size < 8 || get32(data) != 20000630) return fail("not an OpenEXR file (bad magic number)");
    const uint32_t version = get32(data + 4);
    if ((version & 0xFF) != 2) return fail("OpenEXR version " + std::to_string(version & 0xFF) + " is not supported");
    if (version & ~0xFFu) return fail("tiled, deep or multi-part OpenEXR files are not supported (only plain scanlines)");
    size_t p = 8;
    struct Channel {
        std::string name;
        uint32_t type;
    };
    std::vector<Channel> channels;
    int compression = -1;
    int32_t window[4] = {0, 0, -1, -1};
    bool have_window = false;
    const auto cstring = [&](std::string* s) {
        const uint8_t* end = static_cast<const uint8_t*>(std::memchr(data + p, 0, size - p));
        if (!end) return false;
        s->assign(reinterpret_cast<const char*>(data + p), size_t(end - (data + p)));
        p = size_t(end - data) + 1;
        return true;
    };
    for (;;) {
        if (p >= size) return fail("truncated header");
        if (data[p] == 0) {
            ++p;
            break;
        }
        std::string name, type;
        if (!cstring(&name) || !cstring(&type) || p + 4 > size) return fail("truncated header");
        const uint32_t length = get32(data + p);
        p += 4;
        if (length > size - p) return fail("attribute '" + name + "' runs past the end of the file");
        const uint8_t* value = data + p;
        if (name == "channels") {
            size_t q = 0;
            while (q < length && value[q] != 0) {
                const uint8_t* end = static_cast<const uint8_t*>(std::memchr(value + q, 0, length - q));
                if (!end || size_t(end - value) + 17 > length) return fail("broken channel list");
                Channel c;
                c.name.assign(reinterpret_cast<const char*>(value + q), size_t(end - (value + q)));
                q = size_t(end - value) + 1;
                c.type = get32(value + q);
                if (get32(value + q + 8) != 1 || get32(value + q + 12) != 1)
                    return fail("channel '" + c.name + "' is subsampled (not supported)");
                if (c.type > 2) return fail("channel '" + c.name + "' has an unknown pixel type");
                q += 16;
                channels.push_back(c);
            }
        } else if (name == "compression") {
            if (length < 1) return fail("broken compression attribute");
            compression = value[0];
        } else if (name == "dataWindow") {
            if (length < 16) return fail("broken dataWindow attribute");
            for (int k = 0; k < 4; ++k) window[k] = int32_t(get32(value + 4 * k));
            have_window = true;
        }
        p += length;
    }
    if (compression != 0)
        return fail("OpenEXR compression " + std::to_string(compression) + " is not supported (only uncompressed files)");
    if (!have_window || window[2] < window[0] || window[3] < window[1]) return fail("missing or empty dataWindow");
    const uint64_t width = uint64_t(int64_t(window[2]) - window[0] + 1), height = uint64_t(int64_t(window[3]) - window[1] + 1);
    if (width > 65536 || height > 65536) return fail("image larger than 65536 pixels on a side");
    int rgb_channel[3] = {-1, -1, -1};
    uint64_t line_bytes = 0;
    std::vector<uint64_t> channel_offset;
    for (size_t c = 0; c < channels.size(); ++c) {
        channel_offset.push_back(line_bytes);
        line_bytes += width * (channels[c].type == 1 ? 2 : 4);
        if (channels[c].name == "R") rgb_channel[0] = int(c);
        if (channels[c].name == "G") rgb_channel[1] = int(c);
        if (channels[c].name == "B") rgb_channel[2] = int(c);
    }
    if (rgb_channel[0] < 0 || rgb_channel[1] < 0 || rgb_channel[2] < 0) return fail("the file has no R, G and B channels");
    if (p + 8 * height > size) return fail("truncated line offset table");
    out->width = uint32_t(width);
    out->height = uint32_t(height);
    out->rgb.assign(3 * width * height, 0.0f);
    std::vector<bool> seen(height, false);
    for (uint64_t line = 0; line < height; ++line) {
        const uint64_t offset = get64(data + p + 8 * line);
        if (offset > size || size - offset < 8 + line_bytes) return fail("scanline block " + std::to_string(line) + " is truncated");
        const int64_t y = int64_t(int32_t(get32(data + offset))) - window[1];
        if (y < 0 || uint64_t(y) >= height || get32(data + offset + 4) != line_bytes)
            return fail("scanline block " + std::to_string(line) + " has a wrong line number or size");
        seen[size_t(y)] = true;
        const uint8_t* row = data + offset + 8;
        for (int k = 0; k < 3; ++k) {
            const Channel& c = channels[size_t(rgb_channel[k])];
            const uint8_t* values = row + channel_offset[size_t(rgb_channel[k])];
            for (uint64_t x = 0; x < width; ++x) {
                float f;
                if (c.type == 1) {
                    f = halfToFloat(uint16_t(values[2 * x] | values[2 * x + 1] << 8));
                } else if (c.type == 2) {
                    uint32_t u = get32(values + 4 * x);
                    std::memcpy(&f, &u, 4);
                } else {
                    f = float(get32(values + 4 * x));
                }
                out->rgb[3 * (size_t(y) * width + x) + k] = f;
            }
        }
    }
    if (std::find(seen.begin(), seen.end(), false) != seen.end()) return fail("some scanlines are missing");
    return true;
}

}  // namespace ivm::scene
