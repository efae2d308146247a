// Specular chains of several vertices: the exact law at every vertex, its Newton solver, the
// admissibility test, and the Newton baseline for chains (METHOD.md section 2). Single-vertex
// chains have their own, faster path (single.hpp); the polynomial solver for two vertices
// (pair.hpp) uses this law for its polish and validation.
#pragma once

#include <span>

#include "specpoly/geometry/triangle.hpp"
#include "specpoly/math/vec3.hpp"
#include "specpoly/solver/config.hpp"

namespace specpoly {

// Longest chain the fixed-size kernels accept.
inline constexpr int kMaxChain = 4;
// Most solutions one chain query returns.
inline constexpr int kMaxChainSolutions = 32;

// A chain query in one local frame: origin at the first triangle's p0, lengths divided by the
// longest edge over all triangles, each triangle's normals divided by its longest normal.
struct ChainQuery {
    int k = 0;
    Vec3 origin;
    double scale = 1.0;
    Vec3 p0[kMaxChain], e1[kMaxChain], e2[kMaxChain];
    Vec3 n0[kMaxChain], dn1[kMaxChain], dn2[kMaxChain];
    Vec3 g[kMaxChain];  // unit geometric normals, oriented like n0 + n1 + n2
    Vec3 a, b;          // the endpoints x_0 and x_{k+1}
    bool reflect[kMaxChain] = {};
    // Required side (+1 outside, -1 inside) of each vertex's previous and next neighbour, and
    // the index of the medium there.
    int side_prev[kMaxChain] = {}, side_next[kMaxChain] = {};
    double eta_prev[kMaxChain] = {}, eta_next[kMaxChain] = {};

    [[nodiscard]] Vec3 position(int i, double u, double v) const { return p0[i] + u * e1[i] + v * e2[i]; }
    [[nodiscard]] Vec3 normal(int i, double u, double v) const { return n0[i] + u * dn1[i] + v * dn2[i]; }
};

// One admissible chain: barycentrics and world positions per vertex (counted from the start),
// and the largest |normalize(h) x normalize(n)| over the vertices.
struct ChainSolution {
    double uv[kMaxChain][2] = {};
    Vec3 x[kMaxChain];
    double residual = 0.0;
};

// Builds the query. The sides of the first vertex's previous neighbour (the start) and of the
// last vertex's next neighbour (the end) are fixed; the rules (R: same side, T: opposite sides)
// then fix the other side of those vertices. Middle vertices (k >= 3) are not supported yet.
// Returns false when no path can exist (an endpoint on a triangle's plane). 1 <= k <= 2.
[[nodiscard]] bool make_chain_query(std::span<const char> types, std::span<const Triangle> tris, const Vec3 &a,
                                    const Vec3 &b, ChainQuery &q);

// max over vertices of |normalize(h) x normalize(n)| at barycentrics uv (+inf where undefined).
[[nodiscard]] double chain_residual(const ChainQuery &q, const double (*uv)[2]);

// Newton's method on the exact law at every vertex jointly (2k unknowns, 2k equations: the
// tangential components of h x n at each vertex). At most `iterations` steps; stops when a step
// is below 1e-15. Returns false on a singular Jacobian or a non-finite iterate.
bool chain_newton(const ChainQuery &q, double (*uv)[2], int iterations);

// Finishes a root that chain_newton has converged to (within ~1e-15) by Newton steps whose
// residual is evaluated in double-double arithmetic (math/double_double.hpp): the iterate comes
// within ~1e-26 of the root (times its condition), so rounding it to double gives the same
// value whatever search found it (another piece, another starting point), unless the root lies
// that close to a point halfway between two doubles. Returns false
// on a singular Jacobian or a non-finite iterate.
inline constexpr int kRefineIterations = 2;
bool chain_refine(const ChainQuery &q, double (*uv)[2]);

// Inside every triangle (cfg.inside_tolerance), every neighbour on its required side, distinct
// consecutive points, residual <= cfg.residual_tolerance.
[[nodiscard]] bool chain_admissible(const ChainQuery &q, const double (*uv)[2], const SolverConfig &cfg,
                                    double &residual);

// Certified exclusion for a two-vertex query (k == 2): the cone test of law.hpp at each vertex,
// with the directions between the two triangles bounded by those between their vertices (the
// difference set T2 - T1 is the convex hull of the nine vertex differences). True proves that no
// admissible path exists; false claims nothing.
[[nodiscard]] bool chain_excluded(const ChainQuery &q);

// Adds the solution (uv, residual) of a k-vertex chain to out[0..count) unless one within
// duplicate_distance (max norm over every vertex's barycentrics) is there already, which then
// keeps the smaller residual. False when the solution is new and out is full.
bool add_chain_solution(int k, const double (*uv)[2], double residual, double duplicate_distance,
                        std::span<ChainSolution> out, int &count);

// Sorts out[0..count) in the order every solver returns: the first vertex's v, then u.
void sort_chain_solutions(std::span<ChainSolution> out, int count);

// World positions of out[0..count), then sort_chain_solutions.
void finish_chain_solutions(const ChainQuery &q, std::span<ChainSolution> out, int count);

// Near a fold (a caustic of the light field) two solutions lie close together, about along the
// direction e that the law's Jacobian nearly annihilates, and a search that separates roots to a
// finite depth may hold only one. For each of out[0..count) whose Jacobian is nearly singular,
// the fold's middle along e (where det J(uv + t e) vanishes, one secant step: t_m) is mirrored,
// and Newton's method from uv + (2, 1.5, 3) t_m e adds a distinct admissible twin. Returns the
// new count.
// A twin that finds out full is counted in st.dropped.
int chain_fold_twins(const ChainQuery &q, const SolverConfig &cfg, std::span<ChainSolution> out, int count, SolveStats &st);

// The Newton baseline for a chain: cfg.newton_iterations steps from every combination of
// per-triangle seeds (cfg.newton_seeds per triangle; 1 = the centroids), validated and
// de-duplicated; with cfg.exclusion_test, queries proven empty by chain_excluded are skipped. Writes up to out.size() solutions and returns the count.
[[nodiscard]] int solve_chain_newton(const ChainQuery &q, const SolverConfig &cfg, std::span<ChainSolution> out,
                                     SolveStats *stats = nullptr);

}  // namespace specpoly
