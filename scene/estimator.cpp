// The combination of importance and correlated sampling (see estimator.h).
#include "estimator.h"

#include <algorithm>

namespace ivm::scene {

const char* estimatorName(Estimator e) {
    switch (e) {
        case Estimator::kImportance: return "importance";
        case Estimator::kCorrelated: return "correlated";
        case Estimator::kCombined: return "combined";
    }
    return "?";
}

Vec3 estimate(const LightSamples& s, Estimator e, size_t pixel_samples) {
    if (!pixel_samples) return {};
    const bool subtract_d = e == Estimator::kCorrelated || (e == Estimator::kCombined && s.beta_applied);
    Vec3 sum;
    for (size_t i = 0; i < s.h.size(); ++i) sum += subtract_d ? s.h[i] - s.d[i] : s.h[i];
    return sum * (1.0 / pixel_samples);
}

PixelMoments momentsOf(const LightSamples& s) {
    Vec3 sum_h[2], sum_d[2];
    size_t n[2] = {0, 0};
    for (size_t i = 0; i < s.h.size(); ++i) {
        sum_h[s.odd[i]] += s.h[i];
        sum_d[s.odd[i]] += s.d[i];
        ++n[s.odd[i]];
    }
    Vec3 md[2], mm[2], var[2], cov[2];
    for (int half = 0; half < 2; ++half)
        if (n[half]) {
            md[half] = sum_d[half] * (1.0 / n[half]);
            mm[half] = md[half] - sum_h[half] * (1.0 / n[half]);
        }
    for (size_t i = 0; i < s.h.size(); ++i) {
        const int half = s.odd[i];
        const Vec3 dd = s.d[i] - md[half];
        var[half] += dd * dd;
        cov[half] += ((s.d[i] - s.h[i]) - mm[half]) * dd;
    }
    PixelMoments m;
    for (int half = 0; half < 2; ++half) {
        HalfMoments& out = m.half[half];
        out.count = float(n[half]);
        for (int k = 0; k < 3; ++k) {
            out.sum_d[k] = float(sum_d[half][k]);
            out.var_d[k] = float(var[half][k]);
            out.cov_dm[k] = float(cov[half][k]);
        }
    }
    return m;
}

namespace {

// The pooled within-half regression slope of h on d, 1 - sum cov_dm / sum var_d, over the halves
// `use(dx, dy, half)` accepts of the pixels (x + dx, y + dy) within kPoolRadius, per channel, as
// its distance from 1 (`miss`, clamped to [0, 1]), and the degrees of freedom behind it (sum of
// count - 1); miss 0 where a channel has no variance.
struct Pooled {
    Vec3 miss;
    double dof = 0;
};
template <typename Use>
Pooled pool(const std::vector<PixelMoments>& grid, uint32_t width, uint32_t height, uint32_t x, uint32_t y, Use use) {
    Vec3 var, cov;
    Pooled p;
    for (int dy = -kPoolRadius; dy <= kPoolRadius; ++dy)
        for (int dx = -kPoolRadius; dx <= kPoolRadius; ++dx) {
            const int64_t nx = int64_t(x) + dx, ny = int64_t(y) + dy;
            if (nx < 0 || ny < 0 || nx >= int64_t(width) || ny >= int64_t(height)) continue;
            const PixelMoments& m = grid[size_t(ny) * width + size_t(nx)];
            for (int half = 0; half < 2; ++half) {
                const HalfMoments& hm = m.half[half];
                if (!use(dx, dy, half) || hm.count < 2) continue;
                p.dof += hm.count - 1;
                for (int k = 0; k < 3; ++k) {
                    var[k] += hm.var_d[k];
                    cov[k] += hm.cov_dm[k];
                }
            }
        }
    for (int k = 0; k < 3; ++k)
        if (var[k] > 0) p.miss[k] = std::clamp(cov[k] / var[k], 0.0, 1.0);
    return p;
}

// The slope shrunk towards the unoccluded optimum 1 with weight n / (n + kShrinkSamples), n the number
// of independent light samples behind it; 1 from fewer than 3 degrees of freedom.
Vec3 shrunk(const Pooled& p, double independent_samples) {
    if (p.dof < 3) return {1, 1, 1};
    const double n = std::max(0.0, independent_samples), weight = n / (n + kShrinkSamples);
    Vec3 beta;
    for (int k = 0; k < 3; ++k) beta[k] = 1 - weight * p.miss[k];
    return beta;
}

}  // namespace

Vec3 pooledCorrection(const std::vector<PixelMoments>& grid, uint32_t width, uint32_t height, uint32_t x, uint32_t y,
                      bool dependent, size_t pixel_samples) {
    if (!pixel_samples) return {};
    const PixelMoments& own = grid[size_t(y) * width + x];
    Vec3 beta[2];
    if (dependent) {
        // Cross-fitted: half j's beta from the other halves of the 3 x 3, pixel included. Their
        // samples of one index share its light sample numbers in every pixel, so they hold as many
        // independent light samples as one pixel's half: that is the n of the shrinkage.
        for (int half = 0; half < 2; ++half) {
            const Pooled p = pool(grid, width, height, x, y, [half](int, int, int h) { return h != half; });
            beta[half] = shrunk(p, own.half[1 - half].count - 1.0);
        }
    } else {
        // The 8 neighbours, both halves: independent of every sample of this pixel.
        const Pooled p = pool(grid, width, height, x, y, [](int dx, int dy, int) { return dx || dy; });
        beta[0] = beta[1] = shrunk(p, p.dof);
    }
    // mean(h) - sum_j beta_j sum_j d / N = mean(h - d) + sum_j (1 - beta_j) sum_j d / N: the second
    // form, so that float storage of sum_d rounds only the (small) step away from correlated sampling.
    Vec3 sum;
    for (int half = 0; half < 2; ++half)
        for (int k = 0; k < 3; ++k) sum[k] += (1 - beta[half][k]) * own.half[half].sum_d[k];
    return sum * (1.0 / pixel_samples);
}

}  // namespace ivm::scene
