// Writing a rendered FloatImage: PNG (clamped, sRGB-encoded 8 bit) or OpenEXR (linear float), chosen
// by the output's extension; and the terminal progress bar.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "exr.h"

namespace ivm::scene {

// The sRGB transfer function of linear value v in [0, 1] (IEC 61966-2-1), to 8 bits.
uint8_t srgb8(double v);

// PNG when `path` ends in .png, EXR when it ends in .exr (case-insensitive); false with `error` otherwise.
bool encodeImage(const FloatImage& image, const std::string& path, std::vector<uint8_t>* bytes, std::string* error);

// A one-line progress bar redrawn in place ("\r[#####.....]  50%"), only when `terminal` is true:
// the command passes isatty(stderr), so pipes and log files never receive it. Redraws only when the
// whole percentage changes, and ends the line at 100%.
class ProgressBar {
public:
    ProgressBar(bool terminal, std::function<void(const std::string&)> write) : enabled_(terminal), write_(std::move(write)) {}
    void update(double fraction);
    bool enabled() const { return enabled_; }

private:
    bool enabled_;
    int last_percent_ = -1;
    std::function<void(const std::string&)> write_;
};

}  // namespace ivm::scene
