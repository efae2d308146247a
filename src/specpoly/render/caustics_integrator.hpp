// The caustics integrator: pinhole camera rays follow delta reflection and refraction (Fresnel,
// both branches of a dielectric), and at a diffuse point gather direct light (shadow rays) plus
// every specular chain to each emitter found by the solver (chain_gather.hpp), weighted by
// METHOD.md section 5: E = I T / |dA/domega|, radiance rho E / pi. Point lights are exact; an
// area light is sampled at light_samples points per pixel sample (light_sampling.hpp), each a
// point light of intensity Le A cos(theta_y) / light_samples (unbiased; the noise is that of the
// light's size).
//
// Path space, without double counting: light -> diffuse -> (delta)* -> camera is direct
// lighting; light -> chain -> diffuse -> (delta)* -> camera is a caustic, one term per solver
// path. Diffuse interreflection is not rendered. An R vertex lies on any specular triangle (a
// conductor, or a dielectric's Fresnel reflection on either side), a T vertex on a dielectric's.
// light -> camera (an area light seen directly or through delta bounces) adds its radiance.
// The chains' term is the solver's every path (gather_chain) or, for comparisons, a sampling
// baseline's estimate of the same term (RenderConfig::caustics, sampled_caustics.hpp).
#pragma once

#include "specpoly/render/integrator.hpp"
#include "specpoly/render/receiver_bsdf.hpp"
#include "specpoly/render/render_context.hpp"

namespace specpoly {

class CausticsIntegrator final : public Integrator {
  public:
    explicit CausticsIntegrator(const RenderContext &ctx) : ctx_(ctx) {}
    void camera_ray(const Vec3 &o, const Vec3 &d, std::uint64_t key, const std::uint8_t *skip, double out[3],
                    RenderStats &st) const override {
        const double one[3] = {1, 1, 1};
        radiance(o, d, 0, one, key, skip, out, st);
    }

  private:
    // Adds weight x the radiance along o + t d after `depth` delta bounces to out; `skip` passes
    // to a diffuse point seen directly (depth 0) only.
    void radiance(const Vec3 &o, const Vec3 &d, int depth, const double weight[3], std::uint64_t key, const std::uint8_t *skip,
                  double out[3], RenderStats &st) const;
    // Adds the radiance a receiver's point x (geometric normal ng, towards wo the viewer) of BSDF
    // b sends towards wo to out: direct light and every chain from every emitter.
    void shade(const Vec3 &x, const Vec3 &ng, const Vec3 &wo, const ReceiverBsdf &b, std::uint64_t key,
                       const std::uint8_t *skip, double out[3], RenderStats &st) const;

    const RenderContext &ctx_;
};

}  // namespace specpoly
