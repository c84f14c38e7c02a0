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

namespace {

// beta per channel from the samples with index parity `parity`.
Vec3 betaOf(const LightSamples& s, size_t parity) {
    Vec3 mh, md;
    size_t n = 0;
    for (size_t i = parity; i < s.h.size(); i += 2, ++n) {
        mh += s.h[i];
        md += s.d[i];
    }
    Vec3 beta{1, 1, 1};
    if (n < 2) return beta;
    mh = mh * (1.0 / n);
    md = md * (1.0 / n);
    Vec3 cov, var, scale;
    for (size_t i = parity; i < s.h.size(); i += 2) {
        const Vec3 dh = s.h[i] - mh, dd = s.d[i] - md;
        cov += dh * dd;
        var += dd * dd;
        scale += s.d[i] * s.d[i];
    }
    for (int k = 0; k < 3; ++k)
        if (var[k] > 1e-12 * scale[k] && var[k] > 0) beta[k] = std::clamp(cov[k] / var[k], 0.0, 1.0);
    return beta;
}

}  // namespace

Vec3 estimate(const LightSamples& s, Estimator e, size_t pixel_samples) {
    if (!pixel_samples) return {};
    const size_t n = s.h.size();
    Vec3 sum;
    if (e == Estimator::kImportance || e == Estimator::kCorrelated || n < 4) {
        const bool correlated = e != Estimator::kImportance;
        for (size_t i = 0; i < n; ++i) sum += correlated ? s.h[i] - s.d[i] : s.h[i];
        return sum * (1.0 / pixel_samples);
    }
    if (s.beta_applied) {
        for (size_t i = 0; i < n; ++i) sum += s.h[i] - s.d[i];
        return sum * (1.0 / pixel_samples);
    }
    // Cross-fitting: the even samples use the odd half's beta and the other way round.
    const Vec3 beta_even = betaOf(s, 1), beta_odd = betaOf(s, 0);
    for (size_t i = 0; i < n; ++i) sum += s.h[i] - (i % 2 ? beta_odd : beta_even) * s.d[i];
    return sum * (1.0 / pixel_samples);
}

}  // namespace ivm::scene
