// Light-side pixel integration of a chain's caustic (a "splat"), for the pixels where point
// samples cannot converge.
//
// The renderer's caustic estimate at a shading point is exact: E = I T / |dA/domega| summed over
// the chain's paths (METHOD.md section 5). A pixel's value is the average of that over the
// pixel, and near a caustic surface (a fold, or the focus of a lens, where dA/domega vanishes)
// the integrand is singular: E grows like d^-1/2 towards a fold and like 1/r towards a focal
// line, both integrable, but with a second moment that diverges logarithmically. The average of
// point samples there has infinite variance: a glass ball's focus (8 pixels of 96x96 holding
// nearly all of the image's squared caustic) was off by 20-50% at 1, 4, 16 and 64 spp alike.
//
// The same average is a flux: (1 / A_pixel) sum over the light's rays that land, through the
// chain, in the part of the scene the pixel sees, of I T domega times the camera's
// |d(image plane) / d(area)|. In the light's parameters everything is smooth (the singularity
// is the map's, not the flux's), so a deterministic quadrature over the light-side triangles
// (midpoint rule on m x m sub-triangles, m chosen per triangle so that every sample subtends
// about the same solid angle) traced forward through the chain converges like the area of a
// region with a smooth boundary, with no heavy tail. Each sample follows the chain's law exactly
// as the solver's paths do (METHOD.md section 2: sides and indices by the geometric plane,
// interpolated normals, both roots of a refraction where both keep the geometric sides right),
// with the renderer's Fresnel factors and visibility of every segment, and lands on the first
// surface its last segment meets; it counts when that surface is diffuse, lit on the side the
// camera sees, and seen directly by the camera (no camera-side delta bounce, no area light in
// front). A pixel takes its splat for a chain and point light when at least `min_count` samples
// land in it (the bright, focused pixels); every other pixel keeps the solver's point samples,
// and a pixel never counts a chain twice.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "specpoly/geometry/bvh.hpp"
#include "specpoly/render/scene.hpp"

namespace specpoly {

struct SplatConfig {
    // Light-side samples per chain and point light; 0: no splat (every pixel point-sampled).
    // At most kMaxSplatSamples (a pixel's sample count then fits 32 bits).
    std::int64_t samples = 0;
    // A pixel takes the splat when at least this many samples land in it: the quadrature's
    // relative error in a pixel falls roughly like count^-3/4 (its boundary samples), about 1.5%
    // at the default.
    std::int64_t min_count = 256;
};

inline constexpr std::int64_t kMaxSplatSamples = std::int64_t{1} << 30;

// One chain's splat from one point light, over the whole film.
struct CausticSplat {
    std::vector<double> rgb;           // width x height x 3: the pixel's radiance through the chain
    std::vector<std::uint32_t> count;  // width x height: samples landing in the pixel
    std::uint64_t samples = 0;         // light-side samples traced (vertex points on the light side)
    bool complete = false;             // false: cancelled before the end (nothing may use it)
};

// The splat of `chain` (letters counted from the receiver, as RenderConfig::chains) lit by
// point light `light` of scene `s` (whose BVH is `bvh`, size `scale` for ray epsilons), with
// about `samples` light-side samples (every light-side triangle gets at least one). Threads split
// the triangles; the result does not depend on their number. A set `cancel` stops it early
// (complete stays false). No exceptions beyond std::bad_alloc.
[[nodiscard]] CausticSplat splat_chain(const RenderScene &s, const Bvh &bvh, double scale, const std::string &chain,
                                       int light, std::int64_t samples, int threads, const std::atomic<bool> *cancel);

}  // namespace specpoly
