#include "specpoly/render/render_config.hpp"

#include <cmath>
#include <stdexcept>

namespace specpoly {

void check_render_config(const RenderConfig &cfg) {
    auto fail = [](const std::string &what) { throw std::invalid_argument(what); };
    if (cfg.spp < 1) fail("spp: must be at least 1");
    if (cfg.light_samples < 1) fail("light_samples: must be at least 1");
    if (cfg.max_delta < 0 || cfg.max_delta > 16) fail("max_delta: must be in 0..16");
    (void)parse_chains(cfg.chains);
    (void)parse_chains(cfg.glint_chains);
    for (const std::string &c : cfg.glint_chains)
        if (c != "R" && c != "RR") fail("glint_chains: '" + c + "': glints are chains of reflections, R or RR");
    if (!(cfg.beams.target_half > 0.0) || !std::isfinite(cfg.beams.target_half))
        fail("beam_target: must be a positive angle in radians");
    if (cfg.beams.max_depth < 0 || cfg.beams.max_depth > 20) fail("beam_max_depth: must be in 0..20");
    if (cfg.beams.max_pieces < 1) fail("beam_max_pieces: must be at least 1");
    if (cfg.beams.light_grid < 0 || cfg.beams.light_grid > 64) fail("beam_light_grid: must be in 0..64 (0: automatic)");
    if (!((cfg.beams.max_memory_mb >= 1.0 || cfg.beams.max_memory_mb == 0.0) && std::isfinite(cfg.beams.max_memory_mb)))
        fail("beam_max_memory_mb: must be a finite number of MiB, at least 1 (0: half the machine's or container's memory)");
    if (cfg.splat.samples < 0 || cfg.splat.samples > kMaxSplatSamples) fail("splat_samples: must be in 0..2^30 (0: off)");
    if (cfg.splat.min_count < 1) fail("splat_min_count: must be at least 1");
    if (static_cast<int>(cfg.caustics) < 0 || static_cast<int>(cfg.caustics) > static_cast<int>(CausticMethod::sms_biased))
        fail("caustics: unknown method");
    auto check_walk = [&](const WalkParams &w, const std::string &name) {
        if (w.iterations < 1 || w.iterations > kMaxIterations) fail(name + ".iterations: must be in 1..10000");
        if (!(w.threshold > 0.0 && w.threshold <= 1.0)) fail(name + ".threshold: must be in (0, 1]");
        if (!(w.step > 0.0 && w.step <= 1.0)) fail(name + ".step: must be in (0, 1]");
        if (!(w.min_step > 0.0 && w.min_step <= w.step)) fail(name + ".min_step: must be in (0, step]");
        if (static_cast<int>(w.constraint) < 0 || static_cast<int>(w.constraint) > 1) fail(name + ".constraint: unknown");
    };
    check_walk(cfg.manifold.mnee, "manifold.mnee");
    check_walk(cfg.manifold.sms, "manifold.sms");
    if (!(cfg.manifold.uniqueness > 0.0 && cfg.manifold.uniqueness <= 1.0)) fail("manifold.uniqueness: must be in (0, 1]");
    if (cfg.manifold.max_trials < 1 || cfg.manifold.max_trials > (1 << 24)) fail("manifold.max_trials: must be in 1..2^24");
    if (cfg.manifold.biased_seeds < 1 || cfg.manifold.biased_seeds > kMaxBiasedSeeds)
        fail("manifold.biased_seeds: must be in 1..256");
    if (cfg.splat.light_points < 1 || cfg.splat.light_points > kMaxSplatLightPoints)
        fail("splat_light_points: must be in 1..65536");
    check_config(cfg.solver, 2);
}

}  // namespace specpoly
