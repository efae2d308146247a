// Textures of a diffuse reflectance, evaluated as Mitsuba 3 evaluates its `checkerboard` and
// `bitmap` plugins at a shading point's texture coordinates (tests/scene/test_textures.py checks
// the two against Mitsuba's own Texture.eval on random points: relative error below 1e-4).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace specpoly {

enum class TextureType : int { checkerboard = 0, bitmap = 1 };
// How a bitmap's texel index outside [0, size) comes back in (Mitsuba's wrap_mode).
enum class WrapMode : int { repeat = 0, mirror = 1, clamp = 2 };

struct RenderTexture {
    TextureType type = TextureType::checkerboard;
    // to_uv, the rows of a 2 x 3 affine map applied to (u, v, 1) before the lookup
    double to_uv[6] = {1, 0, 0, 0, 1, 0};
    // checkerboard: color0 where the fractional parts of u and v are both above 0.5 or both not
    double color0[3] = {0.4, 0.4, 0.4}, color1[3] = {0.2, 0.2, 0.2};
    // bitmap: width x height texels of linear RGB, row-major, row 0 at v in [0, 1 / height)
    int width = 0, height = 0;
    std::vector<double> texels;
    bool bilinear = true;  // false: nearest texel
    WrapMode wrap = WrapMode::repeat;

    void eval(double u, double v, double out[3]) const {
        const double s = to_uv[0] * u + to_uv[1] * v + to_uv[2], t = to_uv[3] * u + to_uv[4] * v + to_uv[5];
        if (type == TextureType::checkerboard) {
            const bool a = s - std::floor(s) > 0.5, b = t - std::floor(t) > 0.5;
            const double *c = a == b ? color0 : color1;
            for (int k = 0; k < 3; ++k) out[k] = c[k];
            return;
        }
        if (!bilinear) {
            const std::int64_t i = wrap_index(static_cast<std::int64_t>(std::floor(s * width)), width);
            const std::int64_t j = wrap_index(static_cast<std::int64_t>(std::floor(t * height)), height);
            const double *p = texel(i, j);
            for (int k = 0; k < 3; ++k) out[k] = p[k];
            return;
        }
        // texel centres at (i + 1/2) / width: bilinear between the four around (s, t)
        const double x = s * width - 0.5, y = t * height - 0.5;
        const double x0 = std::floor(x), y0 = std::floor(y), fx = x - x0, fy = y - y0;
        const auto i0 = static_cast<std::int64_t>(x0), j0 = static_cast<std::int64_t>(y0);
        const std::int64_t i1 = wrap_index(i0 + 1, width), j1 = wrap_index(j0 + 1, height);
        const std::int64_t ia = wrap_index(i0, width), ja = wrap_index(j0, height);
        const double *p00 = texel(ia, ja), *p10 = texel(i1, ja), *p01 = texel(ia, j1), *p11 = texel(i1, j1);
        for (int k = 0; k < 3; ++k)
            out[k] = (1.0 - fy) * ((1.0 - fx) * p00[k] + fx * p10[k]) + fy * ((1.0 - fx) * p01[k] + fx * p11[k]);
    }

  private:
    [[nodiscard]] std::int64_t wrap_index(std::int64_t i, std::int64_t n) const {
        if (wrap == WrapMode::clamp) return std::clamp<std::int64_t>(i, 0, n - 1);
        if (wrap == WrapMode::repeat) return ((i % n) + n) % n;
        const std::int64_t m = ((i % (2 * n)) + 2 * n) % (2 * n);  // mirror: 0..n-1, then back
        return m < n ? m : 2 * n - 1 - m;
    }
    [[nodiscard]] const double *texel(std::int64_t i, std::int64_t j) const {
        return texels.data() + 3 * (j * width + i);
    }
};

}  // namespace specpoly
