// PNG / EXR output and the progress bar (see output.h).
#include "output.h"

#include <algorithm>
#include <cmath>

#include "render.h"

namespace ivm::scene {

uint8_t srgb8(double v) {
    if (!(v > 0)) return 0;
    if (v >= 1) return 255;
    const double s = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
    return uint8_t(std::lround(255 * s));
}

bool encodeImage(const FloatImage& image, const std::string& path, std::vector<uint8_t>* bytes, std::string* error) {
    std::string ext = path.size() >= 4 ? path.substr(path.size() - 4) : "";
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    if (ext == ".exr") {
        *bytes = encodeExr(image);
        return true;
    }
    if (ext != ".png") {
        *error = "the output must end in .png or .exr";
        return false;
    }
    Image png;
    png.width = image.width;
    png.height = image.height;
    png.rgb.resize(image.rgb.size());
    for (size_t i = 0; i < image.rgb.size(); ++i) png.rgb[i] = srgb8(image.rgb[i]);
    return encodePng(png, bytes, error);
}

void ProgressBar::update(double fraction) {
    if (!enabled_) return;
    const int percent = int(std::floor(100 * std::clamp(fraction, 0.0, 1.0)));
    if (percent == last_percent_) return;
    last_percent_ = percent;
    constexpr int kWidth = 40;
    const int filled = percent * kWidth / 100;
    std::string line = "\r[" + std::string(size_t(filled), '#') + std::string(size_t(kWidth - filled), '.') + "] ";
    line += (percent < 100 ? (percent < 10 ? "  " : " ") : "") + std::to_string(percent) + "%";
    if (percent == 100) line += "\n";
    write_(line);
}

}  // namespace ivm::scene
