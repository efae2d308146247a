// What a render is asked to do (RenderConfig: samples, chains, pruning, beams, splats, the
// solver) and what it reports (RenderStats): shared by the renderer, its integrator and the
// parts it calls.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "specpoly/render/beams.hpp"
#include "specpoly/render/chain_spec.hpp"
#include "specpoly/render/manifold_config.hpp"
#include "specpoly/render/splat.hpp"
#include "specpoly/render/timer.hpp"
#include "specpoly/solver/config.hpp"

namespace specpoly {

// How a shading point finds the triangles (one vertex) or pairs (two) that may hold a path:
// light-side beams built once per light (beams.hpp), the specular hierarchy's node tests at every
// point (hierarchy.hpp), or every tuple of matching materials. All return the same paths.
enum class Pruning : int { exhaustive = 0, hierarchy = 1, beams = 2 };

struct RenderConfig {
    int spp = 1;             // samples per pixel (1: the pixel centre; more: seeded jitter)
    int light_samples = 1;   // points on each area light per pixel sample (seeded, uniform in area)
    int max_delta = 4;       // camera-side delta bounces before a diffuse point
    std::vector<std::string> chains{"R", "T"};  // distinct, at most kMaxRenderChains (validated)
    // chains from the camera's centre to point lights (glints.hpp): distinct, R and RR only;
    // render_region does not draw them (Renderer::find_glints does)
    std::vector<std::string> glint_chains;
    Pruning pruning = Pruning::beams;  // how candidates are found (every choice: the same image)
    // Candidates (and light-side beams) through which a path would cross the surface of a closed
    // dielectric body are not solved (closed_bodies.hpp: such paths are occluded); false: every
    // candidate is solved and left to the visibility test (for bodies that intersect themselves).
    bool closed_bodies = true;
    // Candidates with the receiver or the light behind every shading normal of a one-sided
    // conductor vertex are not solved (behind_one_sided, chain_gather.hpp): such a vertex reflects
    // no light from behind, so path_irradiance would drop their paths. Tests: false solves them
    // (the same image).
    bool cull_one_sided = true;
    BeamConfig beams;                  // the light-side beams' refinement
    SplatConfig splat;                 // light-side pixel integration of focused caustics (off by default)
    std::uint64_t seed = 0;
    // pixel positions seeded and uniform in the pixel even at spp 1 (progressive renders made of
    // 1-spp passes); false: the pixel centre at spp 1
    bool jitter = false;
    CausticMethod caustics = CausticMethod::solver;  // how chains are estimated (the solver or a baseline)
    ManifoldConfig manifold;                          // the MNEE and SMS baselines' walks
    SolverConfig solver;
};

// Throws std::invalid_argument naming the field unless cfg is valid: spp and light_samples >= 1,
// max_delta in 0..16 (the dielectrics' two branches make up to 2^max_delta rays), distinct chains
// of one or two letters R, T (at most kMaxRenderChains), distinct glint chains R or RR, beams with a finite positive target,
// max_depth in 0..20, max_pieces >= 1 and light_grid in 0..64, splat samples in
// 0..kMaxSplatSamples and min_count >= 1, a known caustics method, walks with iterations in
// 1..10000, threshold and step in (0, 1], 0 < min_step <= step, uniqueness in (0, 1], max_trials
// in 1..2^24, biased_seeds in 1..kMaxBiasedSeeds, and a valid solver config.
void check_render_config(const RenderConfig &cfg);

struct RenderStats {
    std::uint64_t camera_rays = 0, shading_points = 0, candidates = 0, paths = 0, shadow_rays = 0, nodes = 0;
    std::array<std::uint64_t, kMaxRenderChains> chain_paths{};  // paths per chain, in RenderConfig::chains order
    // candidates not solved: a path through them would cross a closed body's surface (closed_bodies.hpp)
    std::uint64_t body_occluded = 0;
    // candidates not solved: an endpoint lies behind every shading normal of a one-sided
    // conductor vertex, which reflects no light from there (behind_one_sided)
    std::uint64_t behind_one_sided = 0;
    // Light-side beams used (summed over chains and lights) and the wall time spent building them
    // in this call (0 when cached from an earlier one); not part of the threads' time below.
    std::uint64_t beams = 0;
    std::uint64_t beam_candidates = 0;  // triangles or pairs the light-side search kept
    std::uint64_t beam_unbounded = 0;   // beams without a direction bound (they hold every point)
    std::uint64_t beam_budget_hits = 0; // candidates whose refinement stopped at its budget
    std::uint64_t beam_memory = 0;      // bytes the tables in use hold
    std::uint64_t beam_coarsened = 0;   // tables built coarser than asked, to fit max_memory_mb
    double beam_seconds = 0.0;
    // Splats (splat.hpp): light-side samples traced in this call (0 when cached), pixels that
    // took a splat (counted once per pixel, chain and light), and the build's wall time.
    std::uint64_t splat_samples = 0, splat_pixels = 0;
    double splat_seconds = 0.0;
    // The solver's counters over every query of the render: `truncated` (root isolation out of
    // space or budget) and `dropped` (solutions beyond a full output buffer) say what was lost.
    SolveStats solver;
    // The sampling baselines (sampled_caustics.hpp): manifold walks started and converged, SMS's
    // Bernoulli trials, and the solutions whose trials reached max_trials (under-weighted).
    std::uint64_t walks = 0, walks_converged = 0, sms_trials = 0, sms_capped = 0;
    // Thread time (summed over threads), in exclusive parts: total = prune + solve + rays + shading.
    double total_seconds = 0.0;  // everything render_region's threads did
    double prune_seconds = 0.0;  // finding candidates: beam queries or the hierarchy's node tests
    double solve_seconds = 0.0;  // the solver (solve_vertex, solve_two_vertex)
    double ray_seconds = 0.0;    // BVH traversals: camera, delta and shadow rays
    // Each query's solve time (the caustics' solver calls), in nanoseconds by powers of two: the
    // tail that a mean hides (a few hard pairs can hold most of solve_seconds).
    LogHistogram solve_times;
    [[nodiscard]] double shading_seconds() const { return total_seconds - prune_seconds - solve_seconds - ray_seconds; }
    RenderStats &operator+=(const RenderStats &o) {
        camera_rays += o.camera_rays;
        shading_points += o.shading_points;
        candidates += o.candidates;
        body_occluded += o.body_occluded;
        behind_one_sided += o.behind_one_sided;
        paths += o.paths;
        shadow_rays += o.shadow_rays;
        nodes += o.nodes;
        for (int c = 0; c < kMaxRenderChains; ++c) chain_paths[static_cast<std::size_t>(c)] += o.chain_paths[static_cast<std::size_t>(c)];
        beams += o.beams;
        beam_candidates += o.beam_candidates;
        beam_unbounded += o.beam_unbounded;
        beam_budget_hits += o.beam_budget_hits;
        beam_memory += o.beam_memory;
        beam_coarsened += o.beam_coarsened;
        beam_seconds += o.beam_seconds;
        splat_samples += o.splat_samples;
        splat_pixels += o.splat_pixels;
        splat_seconds += o.splat_seconds;
        solver += o.solver;
        walks += o.walks;
        walks_converged += o.walks_converged;
        sms_trials += o.sms_trials;
        sms_capped += o.sms_capped;
        total_seconds += o.total_seconds;
        prune_seconds += o.prune_seconds;
        solve_seconds += o.solve_seconds;
        ray_seconds += o.ray_seconds;
        solve_times += o.solve_times;
        return *this;
    }
};

}  // namespace specpoly
