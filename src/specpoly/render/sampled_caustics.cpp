#include "specpoly/render/sampled_caustics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "specpoly/math/constants.hpp"
#include "specpoly/render/chain_gather.hpp"
#include "specpoly/render/contribution.hpp"
#include "specpoly/render/manifold_walk.hpp"
#include "specpoly/render/ray_offsets.hpp"
#include "specpoly/render/sampling.hpp"
#include "specpoly/render/timer.hpp"

namespace specpoly {

namespace {

// Adds one found path's contribution, times `scale`, to e; counts it.
void add_walk_path(const RenderContext &ctx, std::size_t ci, const Emitter &em, const WalkPath &w, const Vec3 &x,
                   const Vec3 &ng, const ReceiverBsdf *glossy, double scale, RenderStats &st, double e[3]) {
    double c[3] = {0, 0, 0};
    if (!path_irradiance(ctx, ctx.chains[ci], em, w.faces, w.x, x, ng, glossy, st, c)) return;
    ++st.paths;
    ++st.chain_paths[ci];
    for (int k = 0; k < 3; ++k) e[k] += scale * c[k];
}

// A seed of specular manifold sampling (see the header) into vs; false when it has none.
bool sample_seed(const RenderContext &ctx, const ChainSpec &chain, const Vec3 &x, Rng &rng, WalkVertex *vs) {
    const std::vector<std::int64_t> &faces = ctx.faces(chain.type(0));
    const std::vector<double> &cdf = ctx.area_cdf(chain.type(0));
    if (faces.empty() || !(cdf.back() > 0.0)) return false;
    const double r = rng.next() * cdf.back();
    const std::size_t i = std::min<std::size_t>(faces.size() - 1, static_cast<std::size_t>(
                                                                      std::upper_bound(cdf.begin(), cdf.end(), r) - cdf.begin()));
    double a = rng.next(), b = rng.next();
    if (a + b > 1.0) {
        a = 1.0 - a;
        b = 1.0 - b;
    }
    vs[0] = {faces[i], a, b};
    if (chain.vertices == 1) return true;
    const Vec3 p = walk_position(ctx, vs[0]);
    Vec3 d;
    return scatter_direction(ctx, vs[0], normalize(p - x), chain.reflect(0), d) && project_vertex(ctx, chain.type(1), p, d, vs[1]);
}

// One SMS walk from a fresh seed; counts it.
bool sms_try(const RenderContext &ctx, const ChainSpec &chain, const Vec3 &x, const Vec3 &y, Rng &rng, RenderStats &st,
             WalkPath &out) {
    WalkVertex vs[kMaxRenderVertices];
    ++st.walks;
    if (!sample_seed(ctx, chain, x, rng, vs)) return false;
    const bool ok = manifold_walk(ctx, chain, x, y, ctx.cfg.manifold.sms, vs, out);
    st.walks_converged += ok;
    return ok;
}

bool same_path(const RenderContext &ctx, int k, const WalkPath &a, const WalkPath &b) {
    for (int i = 0; i < k; ++i)
        if (!(norm(a.x[i] - b.x[i]) < ctx.cfg.manifold.uniqueness * ctx.scale)) return false;
    return true;
}

}  // namespace

void mnee_chain(const RenderContext &ctx, std::size_t ci, const Emitter &em, const Vec3 &x, const Vec3 &ng,
                const ReceiverBsdf *glossy, RenderStats &st, double e[3]) {
    const ChainSpec &chain = ctx.chains[ci];
    const int k = chain.vertices;
    for (int i = 0; i < k; ++i)
        if (chain.reflect(i)) return;  // not seeded (see the header)
    const ScopedTimer timer(st.solve_seconds);
    // the seed: the segment's crossings, exactly k dielectric faces
    WalkVertex vs[kMaxRenderVertices];
    Vec3 o = x;
    int found = 0;
    for (;;) {
        const Vec3 d = em.y - o;
        const double off = segment_offset(ctx.scale, d);
        const Hit h = ctx.bvh.intersect(o, d, off, 1.0 - off);
        if (h.face < 0) break;
        if (found == k || ctx.material(h.face).type != MaterialType::dielectric) return;
        vs[found++] = {h.face, h.u, h.v};
        o = walk_position(ctx, vs[found - 1]);
    }
    if (found != k) return;
    ++st.walks;
    WalkPath w;
    if (!manifold_walk(ctx, chain, x, em.y, ctx.cfg.manifold.mnee, vs, w)) return;
    ++st.walks_converged;
    add_walk_path(ctx, ci, em, w, x, ng, glossy, 1.0, st, e);
}

void sms_chain(const RenderContext &ctx, std::size_t ci, const Emitter &em, const Vec3 &x, const Vec3 &ng,
               const ReceiverBsdf *glossy, bool biased, std::uint64_t key, RenderStats &st, double e[3]) {
    const ChainSpec &chain = ctx.chains[ci];
    const ManifoldConfig &mc = ctx.cfg.manifold;
    Rng rng{mix(key ^ 0x5d8a7c3be1f42a69ULL ^ mix(static_cast<std::uint64_t>(ci)))};
    if (biased) {
        WalkPath paths[kMaxBiasedSeeds];
        int n = 0;
        {
            const ScopedTimer timer(st.solve_seconds);
            for (int m = 0; m < mc.biased_seeds; ++m) {
                WalkPath w;
                if (!sms_try(ctx, chain, x, em.y, rng, st, w)) continue;
                bool seen = false;
                for (int j = 0; j < n && !seen; ++j) seen = same_path(ctx, chain.vertices, paths[j], w);
                if (!seen) paths[n++] = w;  // n <= biased_seeds <= kMaxBiasedSeeds (check_render_config)
            }
        }
        for (int j = 0; j < n; ++j) add_walk_path(ctx, ci, em, paths[j], x, ng, glossy, 1.0, st, e);
        return;
    }
    WalkPath s;
    std::uint64_t trials = 0;  // until a fresh seed walks to s again: geometric, mean 1 / p(s)
    {
        const ScopedTimer timer(st.solve_seconds);
        if (!sms_try(ctx, chain, x, em.y, rng, st, s)) return;
        for (;;) {
            if (trials >= static_cast<std::uint64_t>(mc.max_trials)) {
                ++st.sms_capped;
                break;
            }
            ++trials;
            WalkPath w;
            if (sms_try(ctx, chain, x, em.y, rng, st, w) && same_path(ctx, chain.vertices, s, w)) break;
        }
        st.sms_trials += trials;
    }
    add_walk_path(ctx, ci, em, s, x, ng, glossy, static_cast<double>(trials), st, e);
}

void pt_caustics(const RenderContext &ctx, const Vec3 &x, const Vec3 &ng, const ReceiverBsdf *glossy, std::uint64_t key,
                 RenderStats &st, double e[3]) {
    const RenderScene &s = ctx.scene;
    if (s.area_lights.empty()) return;  // a point light is never hit
    int longest = 0;
    for (const ChainSpec &c : ctx.chains) longest = std::max(longest, c.vertices);
    if (longest == 0) return;
    const int n = ctx.cfg.light_samples;
    Rng rng{mix(key ^ 0x2545f4914f6cdd1dULL)};
    const double r1 = rng.next(), r2 = rng.next();
    Vec3 t1, t2;
    orthonormal_basis(ng, t1, t2);
    for (int j = 0; j < n; ++j) {
        double s1, s2;
        light_lattice(j, n, r1, r2, s1, s2);
        Vec3 d = cosine_direction(ng, t1, t2, s1, s2);  // each estimates the irradiance by pi L / n
        double thr[3] = {1, 1, 1};
        if (glossy) glossy->weight(d, thr);
        for (double &t : thr) t *= kPi / n;
        Vec3 o = x;
        char letters[kMaxRenderVertices + 1] = {};
        for (int depth = 0;; ++depth) {
            Hit h;
            const RenderAreaLight *seen = ctx.trace(o, d, h, st);
            if (seen) {
                for (std::size_t ci = 0; ci < ctx.chains.size(); ++ci)
                    if (depth > 0 && ctx.chains[ci].vertices == depth && ctx.chains[ci].name() == letters) {
                        for (int k = 0; k < 3; ++k) e[k] += thr[k] * seen->radiance[static_cast<std::size_t>(k)];
                        ++st.paths;
                        ++st.chain_paths[ci];
                    }
                break;
            }
            if (h.face < 0 || depth == longest) break;
            const RenderMaterial &m = ctx.material(h.face);
            if (!is_specular(m.type)) break;
            const WalkVertex w{h.face, h.u, h.v};
            const Vec3 wd = normalize(d), ns = shading_normal(s, h.face, h.u, h.v);
            const double cos_i = -dot(wd, ns);
            bool reflect = true;
            if (m.type == MaterialType::conductor) {
                // a one-sided conductor reflects only light in front of its shading normal
                if (!m.twosided && !(cos_i > 0.0)) break;
                for (int k = 0; k < 3; ++k) thr[k] *= fresnel_conductor(std::fabs(cos_i), m.eta3[k], m.k3[k]) * m.specular[k];
            } else {
                const Triangle tri = ctx.triangle(h.face);
                Vec3 g = cross(tri.p[1] - tri.p[0], tri.p[2] - tri.p[0]);
                if (dot(g, tri.n[0] + tri.n[1] + tri.n[2]) < 0.0) g = -1.0 * g;
                const bool entering = dot(wd, g) < 0.0;
                const double eta_i = entering ? 1.0 : m.eta, eta_t = entering ? m.eta : 1.0;
                const double F = fresnel_dielectric(std::fabs(cos_i), eta_i, eta_t);
                // reflection with probability F (its weight F / F), else refraction ((1 - F) / (1 - F),
                // radiance scaled by (eta_i / eta_t)^2)
                reflect = rng.next() < F;
                if (!reflect) {
                    const double r = eta_i / eta_t;
                    for (double &t : thr) t *= r * r;
                }
            }
            Vec3 next;
            if (!scatter_direction(ctx, w, wd, reflect, next)) break;
            letters[depth] = reflect ? 'R' : 'T';
            o = walk_position(ctx, w);
            d = next;
        }
    }
}

}  // namespace specpoly
