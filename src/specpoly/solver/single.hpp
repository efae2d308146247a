// Every admissible single-vertex specular path (chain "R" or "T") between two endpoints through
// one triangle (METHOD.md sections 2-3).
#pragma once

#include <span>

#include "specpoly/geometry/triangle.hpp"
#include "specpoly/math/vec3.hpp"
#include "specpoly/solver/config.hpp"

namespace specpoly {

// Solves one vertex: `type` is 'R' (mirror) or 'T' (refraction, using tri.eta for the inside).
// `a` is the start endpoint (x0) and `b` the end (x2), in world units. Writes up to `max_out`
// solutions (kMaxVertexSolutions always suffices), sorted by v then u, each admissible: inside
// the triangle, on the right sides, with residual <= cfg.residual_tolerance. Returns the count.
// The triangle must pass check_triangle; the kernel neither allocates nor throws.
// With cfg.method == Method::newton this is the Path Cuts baseline (no completeness guarantee).
[[nodiscard]] int solve_vertex(char type, const Triangle &tri, const Vec3 &a, const Vec3 &b, const SolverConfig &cfg,
                               std::span<VertexSolution> out, SolveStats *stats = nullptr);

}  // namespace specpoly
