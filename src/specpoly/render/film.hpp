// The film of one render_region call and how its pixels are sampled. A pixel is the mean of its
// samples (a box reconstruction filter over the pixel, as Mitsuba's hdrfilm with its box
// rfilter), plus the splats it takes instead of their point samples (splat.hpp). Sample
// positions and seeds are a hash of the render's seed, the pixel and the sample index, so that
// they do not depend on which thread renders the pixel.
#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "specpoly/render/sampling.hpp"

namespace specpoly {

struct PixelSample {
    double px, py;      // film position (pixels, y down, (0, 0) the top-left corner)
    std::uint64_t key;  // seeds the sample's other random choices (an area light's points)
};

// Sample s of spp of pixel (x, y): the pixel's centre when spp is 1 and not `jitter`, else a
// seeded position uniform in the pixel.
[[nodiscard]] inline PixelSample pixel_sample(std::uint64_t seed, int x, int y, int s, int spp, bool jitter = false) {
    const std::uint64_t key =
        mix(seed ^ mix((static_cast<std::uint64_t>(y) << 32) ^ static_cast<std::uint64_t>(x)) ^ mix(static_cast<std::uint64_t>(s)));
    double jx = 0.5, jy = 0.5;
    if (spp > 1 || jitter) {
        jx = unit(key);
        jy = unit(mix(key));
    }
    return {x + jx, y + jy, key};
}

// Pixels [x0, x1) x [y0, y1) of the film, row-major, linear RGB (3 doubles each), 0 until set.
// Threads may set and add to distinct pixels at once.
class Film {
  public:
    Film(int x0, int y0, int x1, int y1)
        : x0_(x0), y0_(y0), w_(x1 - x0), rgb_(static_cast<std::size_t>(x1 - x0) * static_cast<std::size_t>(y1 - y0) * 3, 0.0) {}
    // Pixel (x, y) (film coordinates) from the sum of its spp samples: their mean.
    void set_from_samples(int x, int y, const double sum[3], int spp) {
        double *p = at(x, y);
        for (int k = 0; k < 3; ++k) p[k] = sum[k] / spp;
    }
    // Adds rgb (3 values) to pixel (x, y): a splat.
    void add(int x, int y, const double *rgb) {
        double *p = at(x, y);
        for (int k = 0; k < 3; ++k) p[k] += rgb[k];
    }
    [[nodiscard]] std::vector<double> take() && { return std::move(rgb_); }

  private:
    double *at(int x, int y) {
        return rgb_.data() + (static_cast<std::size_t>(y - y0_) * static_cast<std::size_t>(w_) + static_cast<std::size_t>(x - x0_)) * 3;
    }
    int x0_, y0_, w_;
    std::vector<double> rgb_;
};

}  // namespace specpoly
