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
// front). Each sample spreads its flux over the square of its footprint in the image (the area its
// solid angle covers, by the chain's exact Jacobian), which removes most of the error of a lattice
// cut by pixel edges. A pixel takes its splat for a chain and light when at least `min_count`
// samples land in it (the bright, focused pixels); every other pixel keeps the solver's point
// samples, and a pixel never counts a chain twice. An area light's splat is a quadrature over
// `light_points` points of it, each a point emitter.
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
    // A pixel takes the splat when at least this many samples land in it. Measured (96x96, one
    // sample per pixel elsewhere, region relMSE against converged references): 16 is the best of
    // 16, 64 and 256 on the ring (2^16 samples: 3.5e-5, 2.0e-4, 1.6e-3) and on the ball (7.8e-5,
    // 7.8e-5, 9.5e-5); where fewer land, the pixel's point samples are the better estimate.
    std::int64_t min_count = 16;
    // An area light's quadrature points (a rank-1 lattice over its sample parameters), each a
    // point emitter of an equal share of the samples. At most kMaxSplatLightPoints.
    int light_points = 64;
};

inline constexpr int kMaxSplatLightPoints = 1 << 16;

inline constexpr std::int64_t kMaxSplatSamples = std::int64_t{1} << 30;

// A point that emits for the splat: a point light (intensity I), or one of an area light's
// quadrature points (I = radiance x area / points, times the cosine to its normal n).
struct SplatEmitter {
    Vec3 y, n;
    double I[3] = {0, 0, 0};
    bool oriented = false;
    const RenderPointLight *point = nullptr;  // a point light's profile (spots), or none
};

// One chain's splat from one light, over the whole film.
struct CausticSplat {
    std::vector<double> rgb;           // width x height x 3: the pixel's radiance through the chain
    std::vector<std::uint32_t> count;  // width x height: samples landing in the pixel
    std::uint64_t samples = 0;         // light-side samples traced (vertex points on the light side)
    bool complete = false;             // false: cancelled before the end (nothing may use it)
};

// The splat of `chain` (letters counted from the receiver, as RenderConfig::chains, at most 8)
// lit by `emitters` (a point light, or an area light's quadrature points) in scene `s` (whose
// BVH is `bvh`, size `scale` for ray epsilons), with about `samples` light-side samples in all,
// shared equally by the emitters (every light-side triangle gets at least one per emitter).
// Threads split the triangles; the result does not depend on their number. A set `cancel` stops
// it early (complete stays false). No exceptions beyond std::bad_alloc.
[[nodiscard]] CausticSplat splat_chain(const RenderScene &s, const Bvh &bvh, double scale, const std::string &chain,
                                       const std::vector<SplatEmitter> &emitters, std::int64_t samples, int threads,
                                       const std::atomic<bool> *cancel);

}  // namespace specpoly
