// The sampling baselines the solver is compared with (RenderConfig::caustics): each estimates
// the same quantity as gather_chain (chain_gather.hpp), the irradiance at a diffuse point x of
// every path of the render's chains, and adds it to e. Camera rays, delta bounces and direct
// light stay the caustics integrator's, so that two images differ only in this estimate.
//
// * Path tracing (pt_caustics): light_samples directions per shading point, cosine-weighted
//   about the point's geometric normal (a glossy receiver's BSDF weights them), traced through
//   the specular surfaces (a conductor reflects; a dielectric reflects with the Fresnel
//   probability, else refracts, radiance scaled by (eta_i / eta_t)^2); a ray that meets an area
//   light after a sequence of vertices that is one of the render's chains adds its radiance.
//   Next-event estimation is the integrator's direct light; there is no MIS, since the two
//   estimate disjoint path sets. Point lights are never hit: path tracing has no caustic from
//   them.
// * MNEE (mnee_chain; Hanika et al. 2015): the straight segment from x to the emitter's point
//   is the seed; when it crosses exactly the chain's vertices (dielectric faces, one per T
//   letter) a manifold walk with half-vector constraints (manifold_walk.hpp) goes from there,
//   and the path it ends at adds its exact contribution. At most one path per chain and emitter;
//   chains with a reflection are not seeded (a straight segment does not meet the mirror that
//   reflects between its ends), as in Cycles.
// * Specular manifold sampling (sms_chain; Zeltner et al. 2020): seeds are a point uniform in
//   area over the faces that can hold the chain's first vertex, and (two vertices) the ray from
//   x through it scattered by the chain's first letter to the next hit. Unbiased: one seed's
//   walk finds a path s; then seeds are drawn until one walks to s again, and the count of
//   trials K (geometric with mean 1 / p(s)) weighs s's contribution (capped at max_trials,
//   counted). Biased: biased_seeds seeds, each distinct path found adds its contribution once.
// Not implemented: MNEE's and SMS's handling of glossy or normal-mapped casters, SMS's
// two-stage seeding for glints and its restriction of seeds to the casters' visible parts, and
// Russian roulette.
#pragma once

#include <cstddef>
#include <cstdint>

#include "specpoly/render/receiver_bsdf.hpp"
#include "specpoly/render/render_context.hpp"

namespace specpoly {

// MNEE's estimate of chain ctx.chains[ci] from em at x (geometric normal ng, the viewer's
// side), weighted by a glossy receiver's BSDF where given.
void mnee_chain(const RenderContext &ctx, std::size_t ci, const Emitter &em, const Vec3 &x, const Vec3 &ng,
                const ReceiverBsdf *glossy, RenderStats &st, double e[3]);

// SMS's estimate (unbiased, or biased when `biased`) of chain ctx.chains[ci] from em at x; `key`
// seeds its random choices.
void sms_chain(const RenderContext &ctx, std::size_t ci, const Emitter &em, const Vec3 &x, const Vec3 &ng,
               const ReceiverBsdf *glossy, bool biased, std::uint64_t key, RenderStats &st, double e[3]);

// Path tracing's estimate at x of every chain of the render from every area light.
void pt_caustics(const RenderContext &ctx, const Vec3 &x, const Vec3 &ng, const ReceiverBsdf *glossy, std::uint64_t key,
                 RenderStats &st, double e[3]);

}  // namespace specpoly
