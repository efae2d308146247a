// The manifold walk of the sampling baselines (MNEE, Hanika et al. 2015; specular manifold
// sampling, Zeltner et al. 2020): Newton's method on the specular constraints of a chain's
// vertices, which move over the scene's specular meshes (a step may carry a vertex onto a
// neighbouring triangle), from a seed path to a specular path between a shading point x and a
// light point y. Unlike the solver (solver/), a walk finds at most one path per seed, the one
// whose basin of attraction holds it, and says nothing of the others.
//
// Parameters: each vertex's barycentrics on its current triangle (extended beyond its edges).
// A step solves J d = -C (the Jacobian by central differences of the constraints in the 2k
// barycentrics), moves every vertex by beta d on its triangle's plane, and projects the moved
// vertices back onto the scene by ray tracing: vertex 1 is the first surface hit by the ray
// from x towards its moved position, vertex 2 that of the ray from the new vertex 1 towards its
// own (Zeltner et al., section 4.3). The hit must be a specular face that can hold the vertex's
// letter (R: a conductor or a dielectric, T: a dielectric). A step that fails (no such hit,
// constraints undefined, or no decrease of |C|) halves beta and counts as an iteration; an
// accepted one doubles it up to 1. The walk converges when every constraint is below the
// threshold, and fails once beta falls below min_step or the iterations run out.
//
// Constraints per vertex (two numbers each):
//  * half_vector (MNEE): the generalized half-vector h = eta_prev w_prev + eta_next w_next
//    (R: w_prev + w_next), normalized, in the tangent plane of the shading normal;
//  * angle_difference (SMS): the spherical angles (theta, phi) in the shading frame of the
//    direction to the next vertex minus those of the ideal specular scattering of the
//    direction from the previous one (undefined under total internal reflection).
// Sides and indices are those of METHOD.md section 2 (the geometric side of each neighbour).
// A converged walk is finished by the solver's Newton polish on its final triangles and its
// admissibility test (solver/chain.hpp), so that its path is evaluated exactly like the
// solver's (contribution.hpp traces it forward to the point to a tolerance of 1e-6 of the
// scene); this changes how precisely a found path is evaluated, never which path a walk finds.
#pragma once

#include <cstdint>

#include "specpoly/math/vec3.hpp"
#include "specpoly/render/chain_spec.hpp"
#include "specpoly/render/manifold_config.hpp"
#include "specpoly/render/render_context.hpp"

namespace specpoly {

// A vertex of a walk: a face and barycentrics on it (inside it, after each projection).
struct WalkVertex {
    std::int64_t face = -1;
    double u = 0.0, v = 0.0;
};

// The specular path a converged walk ends at, polished (see above): its faces and world
// vertices, counted from the shading point.
struct WalkPath {
    std::int64_t faces[kMaxRenderVertices] = {-1, -1};
    Vec3 x[kMaxRenderVertices];
};

// Walks `chain` from the seed vs[0..k) towards a specular path from x to y. True when it
// converged and its polished path is admissible (then `out` holds it); vs holds where the walk
// ended either way.
[[nodiscard]] bool manifold_walk(const RenderContext &ctx, const ChainSpec &chain, const Vec3 &x, const Vec3 &y,
                                 const WalkParams &p, WalkVertex *vs, WalkPath &out);

// The constraints of `chain` at vertices vs (faces and barycentrics, which may lie outside
// their triangles) between x and y: 2 per vertex into c. False where they are undefined (a
// degenerate direction, total internal reflection for angle_difference).
[[nodiscard]] bool walk_constraints(const RenderContext &ctx, const ChainSpec &chain, const Vec3 &x, const Vec3 &y,
                                    WalkConstraint kind, const WalkVertex *vs, double *c);

// The first surface the ray from o along d (t > its offset) hits, as a walk vertex, when it is
// a specular face that can hold a vertex of type t; else false.
[[nodiscard]] bool project_vertex(const RenderContext &ctx, VertexType t, const Vec3 &o, const Vec3 &d, WalkVertex &out);

// The position of walk vertex w (on its triangle's plane).
[[nodiscard]] Vec3 walk_position(const RenderContext &ctx, const WalkVertex &w);

// The direction a path arriving along unit d leaves face f at walk vertex w with: reflected
// (reflect) or refracted (indices by the geometric side d arrives from) about the shading
// normal. False under total internal reflection.
[[nodiscard]] bool scatter_direction(const RenderContext &ctx, const WalkVertex &w, const Vec3 &d, bool reflect, Vec3 &out);

}  // namespace specpoly
