// The interface the render core calls for every camera ray: an integrator turns one pixel
// sample's ray into radiance, using the parts a RenderContext offers (visibility, emitters,
// chain gathering). Renderer::render_region owns the film loop (the Film and its pixel samples,
// film.hpp; splats, cancellation, rows done, stats) and hands each ray to the integrator.
//
// A new integrator is one file that implements this over a RenderContext, and the line in
// Renderer::render_region (and its binding) that chooses it.
#pragma once

#include <cstdint>

#include "specpoly/math/vec3.hpp"
#include "specpoly/render/render_config.hpp"

namespace specpoly {

class Integrator {
  public:
    virtual ~Integrator() = default;
    // Adds the radiance arriving at the camera along o + t d, t > 0 (linear RGB) to out.
    // `key` seeds the pixel sample's random choices; `skip` (nullptr: none) marks, per chain and
    // light (chain-major), what the pixel takes from a splat instead.
    virtual void camera_ray(const Vec3 &o, const Vec3 &d, std::uint64_t key, const std::uint8_t *skip, double out[3],
                            RenderStats &st) const = 0;
};

}  // namespace specpoly
