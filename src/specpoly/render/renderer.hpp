// A noise-free caustics renderer: pinhole camera rays follow delta reflection and
// refraction (Fresnel, both branches of a dielectric), and at a diffuse point gather direct light
// (shadow rays) plus every specular chain to each light found by the solver, weighted by
// METHOD.md section 5: E = I T / |dA/domega|, radiance rho E / pi. Point lights are exact; an
// area light is sampled at light_samples points per pixel sample, each a point light of
// intensity Le A cos(theta_y) / light_samples (unbiased; the noise is that of the light's size).
//
// Path space, without double counting: light -> diffuse -> (delta)* -> camera is direct
// lighting; light -> chain -> diffuse -> (delta)* -> camera is a caustic, one term per solver
// path. Diffuse interreflection is not rendered. An R vertex lies on any specular triangle (a
// conductor, or a dielectric's Fresnel reflection on either side), a T vertex on a dielectric's.
// A chain's candidates are the triangle tuples of matching materials whose light-side beams hold
// the shading point (render/beams.hpp, built once per light and chain), or that the specular
// hierarchy cannot exclude there (render/hierarchy.hpp), or all of them (RenderConfig::pruning).
// light -> camera (an area light seen directly or through delta bounces) adds its radiance.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <tuple>
#include <vector>

#include "specpoly/geometry/bvh.hpp"
#include "specpoly/render/beams.hpp"
#include "specpoly/render/hierarchy.hpp"
#include "specpoly/render/scene.hpp"
#include "specpoly/render/splat.hpp"
#include "specpoly/math/vec3.hpp"
#include "specpoly/solver/config.hpp"

namespace specpoly {

// How a shading point finds the triangles (one vertex) or pairs (two) that may hold a path:
// light-side beams built once per light (beams.hpp), the specular hierarchy's node tests at every
// point (hierarchy.hpp), or every tuple of matching materials. All return the same paths.
enum class Pruning : int { exhaustive = 0, hierarchy = 1, beams = 2 };

// Most chains one render gathers: every chain of one or two vertices (R, T, RR, RT, TR, TT) once.
inline constexpr int kMaxRenderChains = 6;

struct RenderConfig {
    int spp = 1;             // samples per pixel (1: the pixel centre; more: seeded jitter)
    int light_samples = 1;   // points on each area light per pixel sample (seeded, uniform in area)
    int max_delta = 4;       // camera-side delta bounces before a diffuse point
    std::vector<std::string> chains{"R", "T"};  // distinct, at most kMaxRenderChains (validated)
    Pruning pruning = Pruning::beams;  // how candidates are found (every choice: the same image)
    BeamConfig beams;                  // the light-side beams' refinement
    SplatConfig splat;                 // light-side pixel integration of focused caustics (off by default)
    std::uint64_t seed = 0;
    SolverConfig solver;
};

// Throws std::invalid_argument naming the field unless cfg is valid: spp and light_samples >= 1,
// max_delta in 0..16 (the dielectrics' two branches make up to 2^max_delta rays), distinct chains
// of one or two letters R, T (at most kMaxRenderChains), beams with a finite positive target,
// max_depth in 0..20, max_pieces >= 1 and light_grid in 0..64, splat samples in
// 0..kMaxSplatSamples and min_count >= 1, and a valid solver config.
void check_render_config(const RenderConfig &cfg);

struct RenderStats {
    std::uint64_t camera_rays = 0, shading_points = 0, candidates = 0, paths = 0, shadow_rays = 0, nodes = 0;
    std::array<std::uint64_t, kMaxRenderChains> chain_paths{};  // paths per chain, in RenderConfig::chains order
    // Light-side beams used (summed over chains and lights) and the wall time spent building them
    // in this call (0 when cached from an earlier one); not part of the threads' time below.
    std::uint64_t beams = 0;
    std::uint64_t beam_candidates = 0;  // triangles or pairs the light-side search kept
    std::uint64_t beam_unbounded = 0;   // beams without a direction bound (they hold every point)
    std::uint64_t beam_budget_hits = 0; // candidates whose refinement stopped at its budget
    double beam_seconds = 0.0;
    // Splats (splat.hpp): light-side samples traced in this call (0 when cached), pixels that
    // took a splat (counted once per pixel, chain and light), and the build's wall time.
    std::uint64_t splat_samples = 0, splat_pixels = 0;
    double splat_seconds = 0.0;
    // The solver's counters over every query of the render: `truncated` (root isolation out of
    // space or budget) and `dropped` (solutions beyond a full output buffer) say what was lost.
    SolveStats solver;
    // Thread time (summed over threads), in exclusive parts: total = prune + solve + rays + shading.
    double total_seconds = 0.0;  // everything render_region's threads did
    double prune_seconds = 0.0;  // finding candidates: beam queries or the hierarchy's node tests
    double solve_seconds = 0.0;  // the solver (solve_vertex, solve_two_vertex)
    double ray_seconds = 0.0;    // BVH traversals: camera, delta and shadow rays
    [[nodiscard]] double shading_seconds() const { return total_seconds - prune_seconds - solve_seconds - ray_seconds; }
    RenderStats &operator+=(const RenderStats &o) {
        camera_rays += o.camera_rays;
        shading_points += o.shading_points;
        candidates += o.candidates;
        paths += o.paths;
        shadow_rays += o.shadow_rays;
        nodes += o.nodes;
        for (int c = 0; c < kMaxRenderChains; ++c) chain_paths[static_cast<std::size_t>(c)] += o.chain_paths[static_cast<std::size_t>(c)];
        beams += o.beams;
        beam_candidates += o.beam_candidates;
        beam_unbounded += o.beam_unbounded;
        beam_budget_hits += o.beam_budget_hits;
        beam_seconds += o.beam_seconds;
        splat_samples += o.splat_samples;
        splat_pixels += o.splat_pixels;
        splat_seconds += o.splat_seconds;
        solver += o.solver;
        total_seconds += o.total_seconds;
        prune_seconds += o.prune_seconds;
        solve_seconds += o.solve_seconds;
        ray_seconds += o.ray_seconds;
        return *this;
    }
};

class Renderer {
  public:
    explicit Renderer(RenderScene scene);  // builds the BVH; throws std::invalid_argument on bad input
    // Linear RGB radiance of pixels [x0, x1) x [y0, y1), row-major, 3 doubles each. Threads split
    // the rows; the result does not depend on the thread count.
    // `cancel` (optional, set by another thread): the threads look at it before every pixel and
    // every pixel sample and stop as soon as it is true; unfinished pixels stay 0 and the stats
    // count the work done. `rows_done` (optional): resized to the region's height (after
    // clamping), entry r is 1 when every pixel of row y0 + r was finished, else 0. The pixels of
    // a finished row are those an uncancelled render gives, bit for bit.
    [[nodiscard]] std::vector<double> render_region(int x0, int y0, int x1, int y1, const RenderConfig &cfg, int threads,
                                                    RenderStats *stats, const std::atomic<bool> *cancel = nullptr,
                                                    std::vector<std::uint8_t> *rows_done = nullptr) const;

  private:
    // An emitter as the shading sees it: a point light, or a point y sampled on an area light
    // with unit normal n, whose radiant intensity towards direction w is I max(0, n . w)
    // (I = radiance x area / samples: the estimator of METHOD.md section 5's E with density
    // 1 / area).
    struct Emitter {
        Vec3 y, n;
        double I[3];
        bool oriented;
        int light;     // point lights 0.., then area lights
        int cell = 0;  // an area light's sample: its cell of the light's beam grid
    };
    // The light-side beams of one render: per chain (in RenderConfig::chains order), per light.
    // A light's beams are one set for a point light, and one per cell of a grid x grid grid over
    // an area light's sample parameters (row-major in (s1, s2)).
    struct BeamTable {
        std::vector<std::vector<const LightBeams *>> beams;  // per chain and light: the cells
        std::vector<int> grid;                                // per light
        std::size_t lights = 0;
        bool cancelled = false;  // the build was cancelled: nothing may be rendered
        [[nodiscard]] const LightBeams *at(std::size_t chain, int light, int cell) const {
            if (beams.empty()) return nullptr;
            const auto &cells = beams[chain * lights + static_cast<std::size_t>(light)];
            return cells.empty() ? nullptr : cells[static_cast<std::size_t>(cell)];
        }
        // the cell of sample parameters (s1, s2) in [0, 1)^2 of `light`
        [[nodiscard]] int cell(int light, double s1, double s2) const {
            if (grid.empty()) return 0;
            const int g = grid[static_cast<std::size_t>(light)];
            const int i = std::min(g - 1, static_cast<int>(s1 * g)), j = std::min(g - 1, static_cast<int>(s2 * g));
            return i * g + j;
        }
    };
    // The splats of one render: per chain (in RenderConfig::chains order) and light (point lights,
    // then area lights); empty where splats are off.
    struct SplatTable {
        std::vector<const CausticSplat *> splats;
        std::size_t lights = 0;
        bool cancelled = false;
    };
    // `skip` (nullptr: none): per chain and light (chain-major), whether the pixel takes
    // that splat instead; radiance passes it to a diffuse point seen directly (depth 0) only.
    void radiance(const Vec3 &o, const Vec3 &d, int depth, const double weight[3], const RenderConfig &cfg,
                  const BeamTable &bt, std::uint64_t key, const std::uint8_t *skip, double out[3], RenderStats &st) const;
    void shade_diffuse(const Vec3 &x, const Vec3 &ng, const Vec3 &wo, const RenderMaterial &m, const RenderConfig &cfg,
                       const BeamTable &bt, std::uint64_t key, const std::uint8_t *skip, double out[3],
                       RenderStats &st) const;
    // The splats of every chain and point light of cfg (built on first use, then cached).
    SplatTable prepare_splats(const RenderConfig &cfg, int threads, const std::atomic<bool> *cancel,
                              std::uint64_t &traced) const;
    // The beams of every chain and light of cfg (built on first use, then cached).
    BeamTable prepare_beams(const RenderConfig &cfg, int threads, const std::atomic<bool> *cancel) const;
    // The box of light `light`'s points, or of its cell `cell` in a grid x grid grid.
    [[nodiscard]] Box light_box(int light, int grid = 1, int cell = 0) const;
    // The grid of `light`'s beams for a chain whose light-side triangles are `far`.
    [[nodiscard]] int light_grid(int light, const std::vector<BeamTriangle> &far, const BeamConfig &cfg) const;
    [[nodiscard]] bool visible(const Vec3 &a, const Vec3 &b, RenderStats &st) const;

    RenderScene s_;
    Bvh bvh_;
    std::vector<std::int64_t> reflective_faces_, dielectric_faces_;  // R vertices: conductors and dielectrics
    std::vector<BeamTriangle> reflective_beam_tris_, dielectric_beam_tris_;
    std::vector<Box> receiver_boxes_;  // boxes holding every diffuse triangle
    // Light-side beams by (chain, light, refinement), built under beams_mutex_ before a render's
    // threads start.
    mutable std::map<std::tuple<std::string, int, int, int, double, int, int>, std::unique_ptr<LightBeams>> beam_cache_;
    mutable std::mutex beams_mutex_;
    // Splats by (chain, light, samples, an area light's quadrature points), built under beams_mutex_ before a render's threads start.
    mutable std::map<std::tuple<std::string, int, std::int64_t, int>, std::unique_ptr<CausticSplat>> splat_cache_;
    // mutable: render_region builds the hierarchies on the first render that prunes with them,
    // and the nearby-triangle bounds of the pair test on the first two-vertex one (caches; under
    // pairs_mutex_, before its threads start)
    mutable SpecularHierarchy reflective_tree_, dielectric_tree_;
    mutable bool trees_ready_ = false;
    mutable std::mutex pairs_mutex_;
    double dielectric_eta_ = 1.5;  // the dielectrics' one index, or 0 when they differ
    double scale_ = 1.0;  // scene size, for ray epsilons
};

}  // namespace specpoly
