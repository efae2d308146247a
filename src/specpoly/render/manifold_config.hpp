// The sampling baselines' parameters (plain aggregates, bound to Python with their fields): how
// a manifold walk steps (manifold_walk.hpp) and how MNEE and specular manifold sampling use it
// (sampled_caustics.hpp).
#pragma once

namespace specpoly {

// How a diffuse point's specular chains are estimated. `solver`: every path the solver finds
// (with SolverConfig::method, the polynomial solver or the Newton baseline on the pruning's
// candidates); the others are the sampling baselines compared with it (sampled_caustics.hpp):
// path tracing (BSDF sampling from the point), MNEE, and specular manifold sampling, unbiased
// or biased. Camera rays, delta bounces and direct light are the same for all.
enum class CausticMethod : int { solver = 0, path_tracing = 1, mnee = 2, sms = 3, sms_biased = 4 };

// Most seeds of biased SMS per shading point, chain and emitter (check_render_config).
inline constexpr int kMaxBiasedSeeds = 256;

enum class WalkConstraint : int { half_vector = 0, angle_difference = 1 };

// One manifold walk's parameters (manifold_walk.hpp).
struct WalkParams {
    WalkConstraint constraint = WalkConstraint::half_vector;
    int iterations = 64;      // steps tried, failed ones included
    double threshold = 1e-3;  // converged when every constraint's magnitude is below this
    double step = 0.1;        // the first step's beta (halved on a failed step, doubled up to 1 on a good one)
    double min_step = 1e-4;   // a walk whose beta falls below this fails
};

// MNEE's defaults are Cycles' (Hanika et al. 2015 as Blender ships it): half-vector
// constraints, 64 iterations, threshold 1e-3. Specular manifold sampling's are those published
// with it (Zeltner et al. 2020): angle-difference constraints, 20 iterations, threshold 1e-5,
// full first steps, and solutions closer than 1e-4 (here: of the scene's size) taken as one.
struct ManifoldConfig {
    WalkParams mnee{WalkConstraint::half_vector, 64, 1e-3, 0.1, 1e-4};
    WalkParams sms{WalkConstraint::angle_difference, 20, 1e-5, 1.0, 1e-4};
    double uniqueness = 1e-4;
    // Unbiased SMS: Bernoulli trials per found solution at most. A solution whose basin of
    // attraction is smaller than 1 / max_trials of the casters' area is under-weighted when the
    // cap is reached (RenderStats::sms_capped counts how often).
    int max_trials = 1000;
    // Biased SMS: seeds per shading point, chain and emitter (the distinct solutions they reach
    // are summed, each once).
    int biased_seeds = 16;
};

}  // namespace specpoly
