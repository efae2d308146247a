// The polynomial solver for two-vertex chains RR, RT, TR and TT (METHOD.md section 3.2).
//
// Vertex 1's law holds by construction of the rational coordinate mapping (mapping.hpp): from
// (u1, v1) the exactly reflected or refracted direction is traced into triangle 2's plane. What
// is left are two bivariate polynomials in (u1, v1), coplanarity C2 and the law at vertex 2, L2,
// whose common roots inside triangle 1 with an image inside triangle 2 are the chains.
//
// Their degrees (8 and 15, 22 for a refraction at vertex 2; refraction at vertex 1 adds a square
// root s = sqrt(beta) that enters linearly, handled exactly as a + s b) make a resultant in v1 of
// degree 120 to 176. Measured on forward-built RR pairs, that determinant spans more orders of
// magnitude over [0, 1] than a double holds: a global Chebyshev interpolant recalled 83% of the
// roots, per-piece interpolation 91% at 0.86 s per pair (benchmarks/RESULTS.md). The roots are
// therefore isolated in two dimensions instead, by certified subdivision of triangle 1:
//   * exclusion: a piece goes when a Bernstein bound (bernstein.hpp) proves that C2 or L2 keeps
//     one sign on it, or that its image misses triangle 2 (a barycentric of vertex 2 below
//     -domain_margin, or the ray runs backwards), or that refraction at vertex 1 is total;
//   * uniqueness: when the interval Jacobian of (C2, L2) on the piece is regular (its
//     determinant's bounds exclude zero), the piece holds at most one root (mean value theorem
//     on a convex set), and Newton's method on (C2, L2) from its centroid finds it or shows it
//     is elsewhere (the piece is then subdivided further);
//   * each child is tested on its triangle grown by 10% about its centroid (kGrow), so a root near a
//     shared edge is certified by one piece instead of chased to the depth limit by all of them;
//   * around a base point of the mapping (x1 in triangle 2's plane and the ray parallel to it,
//     as on the shared edge of two neighbours) every polynomial vanishes and no bound holds: a
//     piece there goes when the chain's geometry excludes it instead (grazing_excluded: the ray
//     from the piece within its direction box, the law at every part of triangle 2);
//   * pieces still unsettled (at the depth limit or the budget) are covered by the same search
//     of the reversed query (x2 first), whose mapping is regular there as a rule; the query counts
//     as truncated only where neither settles and chain_excluded cannot rule out every pair of
//     pieces the two left.
// Every root found is polished by Newton on the exact law of both vertices (chain_newton) and
// validated (chain_admissible): inside both triangles, sides, residual. TR is solved as the
// reversed RT (the law is reciprocal), so refraction at vertex 1 is needed only for TT.
#pragma once

#include <algorithm>
#include <span>

#include "specpoly/solver/chain.hpp"
#include "specpoly/solver/config.hpp"

namespace specpoly {

// Deepest subdivision (pieces of 2^-kPairMaxDepth of triangle 1's size) and most pieces of one
// search (4-splits; the bisecting nets' search, twice as many). What a search leaves unsettled
// there goes to the reversed query's search; a query that neither settles counts in
// SolveStats::truncated.
inline constexpr int kPairMaxDepth = 28;
inline constexpr int kPairMaxPieces = 4096;
// The budget of a query's first search; where it stops there, the reversed search follows, and
// the first is run again on kPairMaxPieces only if that does not settle the query either.
inline constexpr int kPairFirstPieces = 512;

// A box of one triangle's barycentrics (u, v) known to hold the vertex there of every admissible
// chain of a query (the light-side beams give one per candidate pair: render/beams.hpp). The
// search of that triangle then starts on the part of it the box covers (search_root) instead of
// the whole. The default covers the whole triangle.
struct UvBox {
    double u_lo = 0.0, u_hi = 1.0, v_lo = 0.0, v_hi = 1.0;
    void grow(const UvBox &o) {
        u_lo = std::min(u_lo, o.u_lo);
        u_hi = std::max(u_hi, o.u_hi);
        v_lo = std::min(v_lo, o.v_lo);
        v_hi = std::max(v_hi, o.v_hi);
    }
};

// Every admissible chain of q (q.k == 2, q.reflect[0] or both vertices T: build a TR query
// reversed, as RT). Solutions are de-duplicated (cfg.duplicate_distance), sorted by the first
// vertex's (v, u); at most out.size() are written and the count is returned. `domain`, where
// given: boxes on triangles 1 and 2 that hold every admissible chain's vertices (UvBox); they
// change where the search looks, not what it returns (but for rounding, chain_refine). No
// allocation, no exceptions.
[[nodiscard]] int solve_chain_polynomial(const ChainQuery &q, const SolverConfig &cfg, std::span<ChainSolution> out,
                                         SolveStats *stats = nullptr, const UvBox *domain = nullptr);

// A two-vertex chain from world inputs with either method (cfg.method): builds the query (false
// when no path can exist, e.g. an endpoint on a triangle's plane), solves TR as the reversed RT
// for the polynomial method, and returns the count of solutions written, vertices counted from
// a. types: two letters; tris: the two triangles, counted from a; domain: as for
// solve_chain_polynomial, a box per triangle of tris (the polynomial method only).
[[nodiscard]] int solve_two_vertex(const char types[2], const Triangle tris[2], const Vec3 &a, const Vec3 &b,
                                   const SolverConfig &cfg, std::span<ChainSolution> out, SolveStats *stats,
                                   bool *side_rejected = nullptr, const UvBox *domain = nullptr);

}  // namespace specpoly
