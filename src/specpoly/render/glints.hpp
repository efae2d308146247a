// Glints: every specular path from the camera's centre to a point light through a chain of
// reflections (R: one mirror vertex; RR: two, on one mesh or on two), found with the camera's
// centre as the chain's receiver end, and the film's pixel values they add.
//
// A path's irradiance at the camera's centre, on the plane across its last segment, is
// E = I T / |dA/domega| (the light Jacobian of METHOD.md section 5 traced to that plane: I the
// light's intensity along the path, T the Fresnel factors). A pinhole camera's pixel is the mean
// radiance over its image-plane area a (the film at unit distance), and the solid angle of
// image-plane area da at angle theta to the optical axis is da cos^3 theta, so the path adds
// E / (a cos^3 theta) to the pixel its direction crosses (a box reconstruction filter, as
// Mitsuba's hdrfilm with a box rfilter). Point and spot lights: an area light's glints are what
// camera rays see of it through mirrors (caustics_integrator.hpp), so they are not added again.
#pragma once

#include <atomic>
#include <cstdint>
#include <vector>

#include "specpoly/render/chain_spec.hpp"
#include "specpoly/render/render_config.hpp"
#include "specpoly/render/render_context.hpp"
#include "specpoly/render/scene.hpp"

namespace specpoly {

struct Glint {
    double px = 0, py = 0;    // film position (pixels, y down, (0, 0) the top-left corner)
    double value[3] = {0, 0, 0};  // what it adds to its pixel (linear RGB)
    int light = 0;            // the point light
    int chain = 0;            // index into the glint chains
    std::int64_t faces[2] = {-1, -1};  // counted from the camera; faces[1] = -1 for one vertex
    Vec3 x[2];                // the path's vertices, counted from the camera
};

// What the glints of one render cost and found (wall time of their search, over its threads).
struct GlintStats {
    std::uint64_t candidates = 0, paths = 0, nodes = 0, shadow_rays = 0, outside = 0;  // outside: off the film
    std::uint64_t behind_one_sided = 0;  // candidates not solved (RenderStats::behind_one_sided)
    double seconds = 0.0;  // wall time
    double prune_seconds = 0.0, solve_seconds = 0.0, ray_seconds = 0.0;  // summed over threads
    SolveStats solver;
};

// Every glint of every point light through each of `chains` (letters R only, one or two), in a
// fixed order (light, chain, candidate, solution) whatever the thread count; ctx.cfg.pruning
// picks the candidates (beams do not apply to the camera's centre: the hierarchy serves
// instead, built by the caller). Paths whose direction leaves the film are counted in
// stats.outside and not returned. A set `cancel` stops the search: `complete` is then false and
// `glints` empty.
struct GlintTable {
    std::vector<Glint> glints;
    GlintStats stats;
    bool complete = true;
};
[[nodiscard]] GlintTable find_glints(const RenderContext &ctx, const std::vector<ChainSpec> &chains, int threads,
                                     const std::atomic<bool> *cancel);

}  // namespace specpoly
