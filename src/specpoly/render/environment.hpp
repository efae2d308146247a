// Light from infinity: Mitsuba 3's `constant` emitter (one radiance from every direction) and its
// `envmap` (an equirectangular image), evaluated as Mitsuba evaluates them
// (tests/scene/test_mitsuba_fidelity.py: against its emitter's eval on random directions).
// The renderer samples their direct light; they cast no caustics.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "specpoly/math/constants.hpp"
#include "specpoly/math/vec3.hpp"

namespace specpoly {

struct RenderEnvironment {
    std::array<double, 3> radiance{0, 0, 0};  // a constant emitter's (the sum, where several)
    // An envmap, where width > 0: Mitsuba's texels, height rows of width + 2 (column 0 repeats
    // the image's last column and the last its first, for the wrap), linear RGB, row 0 at the
    // +y pole of the map's frame; to_local takes world directions into that frame (to_world's
    // inverse, row-major 3 x 3); the radiance is the texels' times scale.
    int width = 0, height = 0;
    std::vector<double> texels;
    double to_local[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    double scale = 1.0;

    [[nodiscard]] bool active() const {
        return width > 0 || radiance[0] > 0.0 || radiance[1] > 0.0 || radiance[2] > 0.0;
    }

    // The radiance arriving from direction d (any length, pointing away from the scene).
    void eval(const Vec3 &d, double out[3]) const {
        for (int k = 0; k < 3; ++k) out[k] = radiance[static_cast<std::size_t>(k)];
        if (width <= 0) return;
        const Vec3 v = normalize(Vec3{to_local[0] * d.x + to_local[1] * d.y + to_local[2] * d.z,
                                      to_local[3] * d.x + to_local[4] * d.y + to_local[5] * d.z,
                                      to_local[6] * d.x + to_local[7] * d.y + to_local[8] * d.z});
        // latitude-longitude coordinates as Mitsuba's envmap takes them: u from atan2(x, -z),
        // texel i's centre at u = (i + 1/2) / width (padded column i + 1); v from acos(y), the
        // rows at v = j / (height - 1)
        double u = std::atan2(v.x, -v.z) / (2.0 * kPi);
        u -= std::floor(u);
        const double vv = std::acos(std::clamp(v.y, -1.0, 1.0)) / kPi;
        const double x = u * width + 0.5, y = vv * (height - 1);
        const double x0 = std::floor(x), y0 = std::floor(y), fx = x - x0, fy = y - y0;
        const std::int64_t cols = width + 2;
        auto at = [&](double i, double j) {
            const std::int64_t a = std::clamp<std::int64_t>(static_cast<std::int64_t>(i), 0, cols - 1);
            const std::int64_t b = std::clamp<std::int64_t>(static_cast<std::int64_t>(j), 0, height - 1);
            return texels.data() + 3 * (b * cols + a);
        };
        const double *p00 = at(x0, y0), *p10 = at(x0 + 1, y0), *p01 = at(x0, y0 + 1), *p11 = at(x0 + 1, y0 + 1);
        for (int k = 0; k < 3; ++k)
            out[k] += scale * ((1.0 - fy) * ((1.0 - fx) * p00[k] + fx * p10[k]) + fy * ((1.0 - fx) * p01[k] + fx * p11[k]));
    }
};

}  // namespace specpoly
