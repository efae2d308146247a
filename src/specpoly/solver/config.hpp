// Configuration and result records of the specular path solvers.
#pragma once

#include <atomic>

#include <cstdint>
#include <string>

#include "specpoly/math/vec3.hpp"

namespace specpoly {

enum class Method : int {
    polynomial = 0,  // elimination + certified root isolation (METHOD.md section 3)
    newton = 1,      // the Path Cuts baseline: a fixed number of Newton steps from seeds
};

struct SolverConfig {
    Method method = Method::polynomial;
    // Newton baseline: iterations per seed, and seeds per triangle (1 = the centroid; more =
    // centroids of sub-triangles spread over the whole triangle: seeds.hpp). A k-vertex chain
    // tries every k-tuple of seeds, newton_seeds^k <= kMaxNewtonSeedTuples (check_config).
    int newton_iterations = 5;
    int newton_seeds = 1;
    // Newton steps on the exact constraints after the polynomial solve (stops early on convergence).
    int polish_iterations = 8;
    // Admissibility (METHOD.md section 2): |normalize(h) x normalize(n)| below this ...
    double residual_tolerance = 1e-9;
    // ... and u, v >= -tol, u + v <= 1 + tol in barycentric units.
    double inside_tolerance = 1e-12;
    // Roots are searched on the triangle grown by this margin (barycentric), so that solutions
    // on an edge whose root lands just outside it are still polished and tested.
    double domain_margin = 1e-5;
    // Two solutions closer than this (barycentric, max norm) are one. Near a double root (a
    // caustic fold) Newton's method converges only to ~1e-8 from different starts, so a tighter
    // value reports one solution twice (measured on the oracle's near-focus concave mirrors).
    double duplicate_distance = 1e-7;
    // Certified early exit (both methods): a query whose coplanarity polynomial keeps one sign
    // over the triangle has no solution and is skipped. Results are identical with it off.
    bool exclusion_test = true;
    // Tests only: two-vertex chains with a reflection first rebuild every piece's polynomials from
    // the geometry (the reference path) instead of subdividing the root piece's Bernstein nets.
    bool pair_reference = false;
    // Two-vertex RR and TT searches begin from the end whose triangle lies farther from it, up to
    // twice as far as the other (the cheaper start, as a rule: pair.cpp, begin_reversed); false:
    // always from the first vertex (tests: the reference for the choice; the same paths).
    bool pair_choose_start = true;
    // Benchmarks only: stop the polynomial pipeline after stage 1 (coefficients), 2 (elimination),
    // 3 (roots) or run it whole (4). Results are empty unless 4. Two-vertex chains: stage 1 is
    // the pair exclusion test, later stages run the whole subdivision.
    int stop_after_stage = 4;
    // C++ only (not bound): a set flag stops a two-vertex search within 256 pieces, its query
    // then incomplete and counted as truncated (solve_batch sets it to its own cancel: a single
    // query near a base point or a fold runs up to a second, ten under the sanitizers).
    const std::atomic<bool> *cancel = nullptr;
};

// One specular vertex of a solution.
struct VertexSolution {
    double u = 0.0, v = 0.0;
    Vec3 x;
    double residual = 0.0;
};

// Counters accumulated over solves (per thread, then summed).
struct SolveStats {
    std::uint64_t queries = 0;      // triangles (or tuples) given to the solver
    std::uint64_t side_rejected = 0;  // rejected by the side test before any work
    std::uint64_t excluded = 0;     // proven empty by the exclusion test
    std::uint64_t candidates = 0;   // (u, v) candidates produced by elimination (or Newton seeds)
    std::uint64_t accepted = 0;     // paths that passed validation after polishing
    std::uint64_t degenerate = 0;   // elimination found a resultant that vanishes identically
    std::uint64_t truncated = 0;    // root isolation ran out of output space or budget
    std::uint64_t dropped = 0;      // admissible distinct solutions not returned: the output was full
    std::uint64_t pieces = 0;       // two-vertex chains: pieces of triangle 1 examined by subdivision
    double sink = 0.0;              // benchmarks: keeps partial pipelines from being optimised away

    SolveStats &operator+=(const SolveStats &o) {
        queries += o.queries;
        side_rejected += o.side_rejected;
        excluded += o.excluded;
        candidates += o.candidates;
        accepted += o.accepted;
        degenerate += o.degenerate;
        truncated += o.truncated;
        dropped += o.dropped;
        pieces += o.pieces;
        sink += o.sink;
        return *this;
    }
};

// Sides (METHOD.md section 2) are decided robustly: a point closer to a vertex's geometric plane
// than this, relative to the query's scale (the longest edge) and to the point's own distance
// from the vertex, is on neither side. A path through it would run inside the plane, where the
// computed side is rounding noise (coplanar neighbours of a mesh, an endpoint on a plane's
// extension); it carries no light. The band is wider than the inside tolerance's effect on a
// distance (1e-12 of an edge), so a pair of coplanar triangles is excluded by their corners
// alone (chain_excluded).
inline constexpr double kSideTolerance = 1e-10;

// Most solutions one vertex returns from one solve. An isolated solution is a common root of
// coplanarity (degree 2) and the law (R: degree 4, T: 6), so by Bezout's theorem there are at
// most 8 (R) or 12 (T) of them; more arise only where the solutions form a curve (normals all
// pointing at coincident endpoints: every point reflects), and those beyond the buffer are counted
// in SolveStats::dropped.
inline constexpr int kMaxVertexSolutions = 16;

// Bounds of the configuration, checked at the API boundary (check_config): the Newton baseline
// tries newton_seeds^k seed tuples per k-vertex query, at most 2^24 (measured about 0.3 us per
// seed for one vertex and 1 us per tuple for two: seconds per query at the bound), and runs
// at most kMaxIterations steps per seed or polish.
inline constexpr std::int64_t kMaxNewtonSeedTuples = std::int64_t{1} << 24;
inline constexpr int kMaxIterations = 10000;

// Validates every field of cfg for chains of `vertices` vertices (solve_batch calls it): throws
// std::invalid_argument naming the field ("config.newton_seeds: ...") for counts out of range
// (newton_seeds^vertices above kMaxNewtonSeedTuples included), tolerances that are NaN,
// negative or above 1, and stop_after_stage outside 1..4.
void check_config(const SolverConfig &cfg, int vertices);

// Validates a chain string for a method as solve_batch does (throws the same errors).
void check_chain(const std::string &chain, Method method);

// The one check of a chain's letters, for every entry point that takes a chain: 1 to
// max_vertices letters 'R' (reflection) and 'T' (refraction), counted from the start point.
// Throws std::invalid_argument naming `arg` for an empty chain or another letter, and
// std::domain_error for more vertices than max_vertices.
void check_chain_letters(const std::string &chain, int max_vertices, const std::string &arg = "chain");

}  // namespace specpoly
