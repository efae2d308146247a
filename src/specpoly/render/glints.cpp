#include "specpoly/render/glints.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <utility>

#include "specpoly/math/parallel.hpp"
#include "specpoly/render/chain_gather.hpp"
#include "specpoly/render/timer.hpp"

namespace specpoly {

namespace {

// Candidates a worker takes at a time. Their costs are very uneven (an RR pair that the solver
// subdivides to its budget costs 0.2 s, most cost microseconds, and the sorted order clusters
// the expensive ones: with 64-candidate blocks two threads ran mirror-pair no faster than one),
// so the unit is small; the shared counter is touched once per unit.
constexpr std::size_t kGlintUnit = 4;

// What one worker found: glints tagged with their candidate's index (in solution order within a
// candidate), and its counters.
struct GlintWorker {
    std::vector<std::pair<std::size_t, Glint>> found;
    RenderStats st;
    std::uint64_t outside = 0;
};

}  // namespace

GlintTable find_glints(const RenderContext &ctx, const std::vector<ChainSpec> &chains, int threads,
                       const std::atomic<bool> *cancel) {
    GlintTable out;
    const auto wall0 = std::chrono::steady_clock::now();
    const std::uint64_t tick0 = ticks();
    const RenderScene &s = ctx.scene;
    const RenderCamera &cam = s.camera;
    const CameraFrame frame(cam);
    const Vec3 c = cam.origin;
    // the image-plane area of a pixel at unit distance
    const double pixel_area = (2.0 * frame.tx / cam.width) * (2.0 * frame.ty / cam.height);
    ChainCandidates candidates;
    const std::vector<ChainCandidate> &found = candidates.list;
    std::vector<GlintWorker> workers(static_cast<std::size_t>(std::max(1, threads)));
    for (std::size_t li = 0; li < s.point_lights.size(); ++li) {
        const RenderPointLight &pl = s.point_lights[li];
        const Emitter em{pl.position, Vec3{}, {pl.intensity[0], pl.intensity[1], pl.intensity[2]}, false, static_cast<int>(li),
                         0, &pl};
        for (std::size_t ci = 0; ci < chains.size(); ++ci) {
            const ChainSpec &chain = chains[ci];
            RenderStats pst;
            chain_candidates(ctx, chain, nullptr, c, em.y, pst, candidates, cancel, static_cast<int>(workers.size()));
            out.stats.nodes += pst.nodes;
            out.stats.prune_seconds += pst.prune_seconds;
            std::atomic<std::size_t> next{0};
            const int n = static_cast<int>(std::clamp<std::size_t>(found.size() / kGlintUnit + 1, 1, workers.size()));
            run_workers(n, [&](int t) {
                GlintWorker &w = workers[static_cast<std::size_t>(t)];
                for (;;) {
                    if (cancel && cancel->load(std::memory_order_relaxed)) return;
                    const std::size_t i0 = next.fetch_add(kGlintUnit);
                    if (i0 >= found.size()) return;
                    for (std::size_t i = i0; i < std::min(found.size(), i0 + kGlintUnit); ++i)
                        solve_candidate(ctx, chain, found[i], nullptr, c, em.y, w.st, [&](const std::int64_t *fs, const Vec3 *xs) {
                            const Vec3 d = normalize(xs[0] - c);
                            double e[3] = {0, 0, 0};
                            if (!path_irradiance(ctx, chain, em, fs, xs, c, d, nullptr, w.st, e)) return;
                            const double cz = dot(d, frame.forward);
                            // where the direction crosses the film (CameraFrame::direction, inverted)
                            Glint g;
                            if (cz > 0.0) {
                                g.px = 0.5 * (dot(d, frame.right) / (cz * frame.tx) + 1.0) * cam.width;
                                g.py = 0.5 * (1.0 - dot(d, frame.up) / (cz * frame.ty)) * cam.height;
                            }
                            if (!(cz > 0.0 && g.px >= 0.0 && g.px < cam.width && g.py >= 0.0 && g.py < cam.height)) {
                                ++w.outside;
                                return;
                            }
                            const double importance = 1.0 / (pixel_area * cz * cz * cz);
                            for (int k = 0; k < 3; ++k) g.value[k] = e[k] * importance;
                            g.light = static_cast<int>(li);
                            g.chain = static_cast<int>(ci);
                            for (int k = 0; k < chain.vertices; ++k) {
                                g.faces[k] = fs[k];
                                g.x[k] = xs[k];
                            }
                            w.found.push_back({i, g});
                        });
                }
            });
            if (cancel && cancel->load(std::memory_order_relaxed)) {  // cancelled: nothing kept
                out.complete = false;
                out.glints.clear();
                return out;
            }
            // the candidates' order (each worker's glints are in order already): the same table
            // whatever the thread count
            std::vector<std::pair<std::size_t, Glint>> all;
            for (GlintWorker &w : workers) {
                all.insert(all.end(), w.found.begin(), w.found.end());
                w.found.clear();
            }
            std::stable_sort(all.begin(), all.end(), [](const auto &a, const auto &b) { return a.first < b.first; });
            for (const auto &pg : all) out.glints.push_back(pg.second);
        }
    }
    for (const GlintWorker &w : workers) {
        out.stats.candidates += w.st.candidates;
        out.stats.behind_one_sided += w.st.behind_one_sided;
        out.stats.shadow_rays += w.st.shadow_rays;
        out.stats.solve_seconds += w.st.solve_seconds;
        out.stats.ray_seconds += w.st.ray_seconds;
        out.stats.solver += w.st.solver;
        out.stats.outside += w.outside;
    }
    out.stats.paths = out.glints.size() + out.stats.outside;
    out.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    // the parts' ticks to seconds, by the ratio over the whole search (the counter is the same on
    // every core)
    const double per_tick = out.stats.seconds / std::max(1.0, static_cast<double>(ticks() - tick0));
    out.stats.prune_seconds *= per_tick;
    out.stats.solve_seconds *= per_tick;
    out.stats.ray_seconds *= per_tick;
    return out;
}

}  // namespace specpoly
