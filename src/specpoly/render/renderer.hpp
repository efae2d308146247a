// The render core: owns the scene, its BVH, the specular faces and their hierarchies, and the
// caches of light-side beams and splats; render_region parses the config once, builds what it
// asks for, and runs the film loop (pixels, their samples and seeds, splats, cancellation, rows
// done, stats) over threads, handing every camera ray to the integrator (integrator.hpp; the
// caustics integrator, caustics_integrator.hpp, which says what an image holds, with the solver
// or a sampling baseline for its chains).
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
#include "specpoly/render/closed_bodies.hpp"
#include "specpoly/math/vec3.hpp"
#include "specpoly/render/beams.hpp"
#include "specpoly/render/hierarchy.hpp"
#include "specpoly/render/manifold_walk.hpp"
#include "specpoly/render/render_config.hpp"
#include "specpoly/render/render_context.hpp"
#include "specpoly/render/scene.hpp"
#include "specpoly/render/glints.hpp"
#include "specpoly/render/splat.hpp"

namespace specpoly {

class Renderer {
  public:
    explicit Renderer(RenderScene scene);  // builds the BVH; throws std::invalid_argument on bad input
    // The scene's closed dielectric bodies (closed_bodies.hpp) and the BVH over its faces.
    [[nodiscard]] const ClosedBodies &bodies() const { return bodies_; }
    [[nodiscard]] const Bvh &bvh() const { return bvh_; }
    [[nodiscard]] const RenderScene &scene() const { return s_; }
    [[nodiscard]] double scale() const { return scale_; }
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

    // Every glint of cfg.glint_chains (glints.hpp), the candidates found as cfg.pruning says
    // (beams: the hierarchy, which the camera's centre needs). `cancel`: as render_region's; a
    // cancelled search returns an incomplete table.
    [[nodiscard]] GlintTable find_glints(const RenderConfig &cfg, int threads, const std::atomic<bool> *cancel = nullptr) const;
    [[nodiscard]] const RenderCamera &camera() const { return s_.camera; }

    // One manifold walk (manifold_walk.hpp) of `chain` (letters from x) from the seed vs towards
    // a specular path from x to y, with cfg's solver polish: true with the path in out when it
    // converged to an admissible one; vs holds where the walk ended. For tests and studies of
    // the baselines; throws std::invalid_argument on a bad chain, seed face or config.
    [[nodiscard]] bool walk(const std::string &chain, const Vec3 &x, const Vec3 &y, const WalkParams &p,
                            const RenderConfig &cfg, WalkVertex *vs, WalkPath &out) const;

  private:
    // Builds the specular hierarchies (first use), and where `pairs` holds their pairs' bounds for
    // two-vertex chains; false when `cancel` stopped the bounds (nothing of them kept).
    [[nodiscard]] bool prepare_trees(const std::vector<ChainSpec> &chains, const std::atomic<bool> *cancel,
                                     bool pairs = true) const;
    // The splats of one render: per chain (in RenderConfig::chains order) and light (point lights,
    // then area lights); empty where splats are off.
    struct SplatTable {
        std::vector<const CausticSplat *> splats;
        std::size_t lights = 0;
        bool cancelled = false;
    };
    // The splats of every chain and point light of cfg (built on first use, then cached).
    SplatTable prepare_splats(const RenderConfig &cfg, const std::vector<ChainSpec> &chains, int threads,
                              const std::atomic<bool> *cancel, std::uint64_t &traced) const;
    // The beams of every chain and light of cfg (built on first use, then cached).
    BeamTable prepare_beams(const RenderConfig &cfg, const std::vector<ChainSpec> &chains, int threads,
                            const std::atomic<bool> *cancel) const;
    // One table of prepare_beams (chain, light l, its grid g and cell own) within what
    // cfg.beams.max_memory_mb leaves of the cache: the cached tables bt does not use are
    // dropped first, then the build is coarsened (BeamConfig::max_memory_mb); nullptr when
    // cancelled; throws std::runtime_error naming the option when even max_depth 1 does not fit.
    std::unique_ptr<LightBeams> build_within_memory(const ChainSpec &chain, std::size_t l, int g, int own,
                                                    const std::vector<BeamTriangle> &near, const std::vector<BeamTriangle> &far,
                                                    const RenderConfig &cfg, const BeamTable &bt, int threads,
                                                    const std::atomic<bool> *cancel) const;
    // Corner k of face f, and its vertex normal.
    [[nodiscard]] const Vec3 &corner(std::int64_t f, int k) const {
        return s_.positions[static_cast<std::size_t>(s_.faces[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)])];
    }
    [[nodiscard]] const Vec3 &corner_normal(std::int64_t f, int k) const {
        return s_.normals[static_cast<std::size_t>(s_.faces[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)])];
    }
    // The box of light `light`'s points, or of its cell `cell` in a grid x grid grid.
    [[nodiscard]] Box light_box(int light, int grid = 1, int cell = 0) const;
    // The grid of `light`'s beams for a chain whose light-side triangles are `far`.
    [[nodiscard]] int light_grid(int light, const std::vector<BeamTriangle> &far, const BeamConfig &cfg) const;

    RenderScene s_;
    Bvh bvh_;
    std::vector<std::int64_t> reflective_faces_, dielectric_faces_;  // R vertices: conductors and dielectrics
    std::vector<double> reflective_area_cdf_, dielectric_area_cdf_;  // their cumulative areas
    std::vector<BeamTriangle> reflective_beam_tris_, dielectric_beam_tris_;
    std::vector<Box> receiver_boxes_;  // boxes holding every diffuse triangle
    // Light-side beams by (chain, light, refinement), built under beams_mutex_ before a render's
    // threads start. Shared: a table dropped to make room (build_within_memory) lives on in the
    // BeamTable of a render still using it.
    mutable std::map<std::tuple<std::string, int, int, int, double, int, int, double, bool>, std::shared_ptr<const LightBeams>>
        beam_cache_;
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
    ClosedBodies bodies_;          // the closed dielectric bodies, and each face's
    double scale_ = 1.0;  // scene size, for ray epsilons
};

}  // namespace specpoly
