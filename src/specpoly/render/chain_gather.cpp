#include "specpoly/render/chain_gather.hpp"

#include <algorithm>
#include <array>
#include <limits>
#include <vector>

#include "specpoly/render/contribution.hpp"
#include "specpoly/render/ray_offsets.hpp"
#include "specpoly/render/timer.hpp"
#include "specpoly/solver/pair.hpp"
#include "specpoly/solver/single.hpp"

namespace specpoly {

bool path_irradiance(const RenderContext &ctx, const ChainSpec &chain, const Emitter &em, const std::int64_t *fs,
                     const Vec3 *xs, const Vec3 &x, const Vec3 &ng, const ReceiverBsdf *glossy, RenderStats &st, double e[3]) {
    const int kv = chain.vertices;
    const Vec3 &L = em.y;
    if (!(dot(xs[0] - x, ng) > 0.0)) return false;  // the path must arrive from the lit side
    Vec3 prev = x;
    for (int i = 0; i < kv; ++i) {
        if (!ctx.visible(prev, xs[i], st)) return false;
        prev = xs[i];
    }
    if (!ctx.visible(prev, L, st)) return false;
    TraceVertex tv[kMaxRenderVertices];
    for (int i = 0; i < kv; ++i) {  // trace order: from the light
        const Triangle t = ctx.triangle(fs[kv - 1 - i]);
        tv[i] = {t.p[0], t.p[1] - t.p[0], t.p[2] - t.p[0], t.n[0], t.n[1] - t.n[0], t.n[2] - t.n[0], t.eta, chain.reflect(kv - 1 - i)};
        // the path's neighbours of this vertex, in trace order
        const Vec3 &from = i == 0 ? L : xs[kv - i], &to = i == kv - 1 ? x : xs[kv - 2 - i];
        tv[i].mirrored = !tv[i].reflect && refraction_mirrored(tv[i], from, xs[kv - 1 - i], to);
    }
    const Vec3 w0 = normalize(xs[kv - 1] - L);  // the path's direction leaving the light
    const double cy = em.oriented ? dot(em.n, w0) : em.falloff(w0);
    if (!(cy > 0.0)) return false;
    const LightJacobian J = light_jacobian(L, w0, tv, kv, x, ng);
    if (!J.valid || !(J.area > 0.0) || norm(J.landing - x) > kLandingTolerance * ctx.scale) return false;
    double T[3] = {1, 1, 1};
    for (int i = 0; i < kv; ++i) {
        const RenderMaterial &mm = ctx.material(fs[kv - 1 - i]);
        // a one-sided conductor reflects only light arriving in front of its shading normal
        if (mm.type == MaterialType::conductor && !mm.twosided && !J.front[i]) return false;
        if (tv[i].reflect && mm.type == MaterialType::dielectric) {
            // a dielectric's reflection: Fresnel from the side the path lies on (its geometric
            // side, METHOD.md section 2), into the other
            const Vec3 from = i == 0 ? L : xs[kv - i];
            const bool outside = dot(from - tv[i].p0, oriented_normal(tv[i])) > 0.0;
            const double F = outside ? fresnel_dielectric(J.cos_in[i], 1.0, mm.eta) : fresnel_dielectric(J.cos_in[i], mm.eta, 1.0);
            for (double &t : T) t *= F;
            continue;
        }
        for (int k = 0; k < 3; ++k) {
            if (tv[i].reflect)
                T[k] *= fresnel_conductor(J.cos_in[i], mm.eta3[k], mm.k3[k]) * mm.specular[k];
            else  // a refraction, on either root of its law (TraceVertex::mirrored): the
                  // transmittance by |cos| against the shading normal and the indices of the
                  // geometric sides, in [0, 1] (a path exists, so no total internal reflection:
                  // never NaN, never negative)
                T[k] *= 1.0 - fresnel_dielectric(J.cos_in[i], J.eta_i[i], J.eta_t[i]);
        }
    }
    if (glossy) {
        double w[3];
        glossy->weight(normalize(xs[0] - x), w);
        for (int k = 0; k < 3; ++k) T[k] *= w[k];
    }
    for (int k = 0; k < 3; ++k) e[k] += em.I[k] * cy * T[k] / J.area;
    return true;
}

namespace {

// Whether y lies behind the interpolated shading normal n(p) at every point p of t, with
// (y - p) . n(p) < -1e-6 |y - p| |n(p)|. That product is a quadratic in the barycentrics b:
// sum_ij b_i b_j (y - p_i) . n_j, whose Bernstein coefficients (y - p_i) . n_i and the means of
// (y - p_i) . n_j and (y - p_j) . n_i bound it above; |y - p| and |n(p)| are at most their
// largest corner values (both are convex combinations), so a largest coefficient below -1e-6
// times those proves it.
bool behind_every_normal(const Triangle &t, const Vec3 &y) {
    Vec3 d[3];
    double dmax = 0.0, nmax = 0.0;
    for (int j = 0; j < 3; ++j) {
        d[j] = y - t.p[j];
        dmax = std::max(dmax, norm(d[j]));
        nmax = std::max(nmax, norm(t.n[j]));
    }
    double c = -std::numeric_limits<double>::infinity();
    for (int i = 0; i < 3; ++i)
        for (int j = i; j < 3; ++j) c = std::max(c, i == j ? dot(d[i], t.n[i]) : 0.5 * (dot(d[i], t.n[j]) + dot(d[j], t.n[i])));
    return c < -1e-6 * dmax * nmax;
}

// Whether a reflection off t can be in front of its shading normal n only with y in front of
// its geometric plane, and y lies behind it. A path reflecting at p with both neighbours behind
// the plane (the rule of sides: a reflection keeps them on one side) arrives with d . g >= 0
// and leaves with r . g < 0; in front of n means d . n < 0, so by the law r = d - 2 (d . n) n,
// r . g = d . g + 2 |d . n| (n . g), which is >= d . g >= 0 wherever n . g >= 0: at every point of
// t when every corner normal has n_j . g >= 0 (the interpolated normals are their convex
// combinations). y must lie behind by an angle of at least 1e-6 seen from every point of t,
// beyond what the solver's residual (1e-9) and side tolerance (1e-10) could turn.
bool behind_front_plane(const Triangle &t, const Vec3 &y) {
    Vec3 g = cross(t.p[1] - t.p[0], t.p[2] - t.p[0]);
    if (dot(g, t.n[0] + t.n[1] + t.n[2]) < 0.0) g = -1.0 * g;
    const double lg = norm(g);
    if (!(lg > 0.0)) return false;
    g = (1.0 / lg) * g;
    double dmax = 0.0;
    for (int j = 0; j < 3; ++j) {
        if (!(dot(t.n[j], g) >= 0.0)) return false;
        dmax = std::max(dmax, norm(y - t.p[j]));
    }
    return dot(y - t.p[0], g) < -1e-6 * dmax;
}

}  // namespace

bool behind_one_sided(const RenderContext &ctx, const ChainSpec &chain, const std::int64_t *fs, const Vec3 &x, const Vec3 &L) {
    const int kv = chain.vertices;
    for (int i = 0; i < kv; ++i) {
        if (!chain.reflect(i)) continue;
        const RenderMaterial &mm = ctx.material(fs[i]);
        if (mm.type != MaterialType::conductor || mm.twosided) continue;
        // (a reflection keeps the side of the shading normal: either neighbour decides)
        const Triangle t = ctx.triangle(fs[i]);
        auto behind = [&](const Vec3 &y) { return behind_every_normal(t, y) || behind_front_plane(t, y); };
        if ((i == 0 && behind(x)) || (i == kv - 1 && behind(L))) return true;
    }
    return false;
}

namespace {

// Adds candidate f with boxes (ua, ub) to out, or grows the boxes of the one already there:
// open addressing on out.slots (a power of two, at least twice the list; kEmpty: free).
constexpr std::uint32_t kEmpty = 0xffffffffu;
// The first slot of faces (a, b) in a table of mask + 1 slots.
std::size_t first_slot(std::int64_t a, std::int64_t b, std::size_t mask) {
    return (static_cast<std::uint64_t>(a) * 0x9e3779b97f4a7c15ull ^ static_cast<std::uint64_t>(b + 1)) & mask;
}
void rehash(ChainCandidates &out, std::size_t size) {
    out.slots.assign(size, kEmpty);
    const std::size_t mask = size - 1;
    for (std::size_t i = 0; i < out.list.size(); ++i) {
        std::size_t h = first_slot(out.list[i].f[0], out.list[i].f[1], mask);
        while (out.slots[h] != kEmpty) h = (h + 1) & mask;
        out.slots[h] = static_cast<std::uint32_t>(i);
    }
}
// (A candidate not yet listed is added only where keep_new(a, b) holds.)
template <class KeepNew>
void merge(ChainCandidates &out, std::int64_t a, std::int64_t b, const UvBox &ua, const UvBox &ub, KeepNew &&keep_new) {
    if (2 * (out.list.size() + 1) > out.slots.size()) rehash(out, std::max<std::size_t>(64, 2 * out.slots.size()));
    const std::size_t mask = out.slots.size() - 1;
    std::size_t h = first_slot(a, b, mask);
    for (; out.slots[h] != kEmpty; h = (h + 1) & mask) {
        ChainCandidate &c = out.list[out.slots[h]];
        if (c.f[0] == a && c.f[1] == b) {
            auto &bx = out.boxes[static_cast<std::size_t>(c.boxes)];
            bx[0].grow(ua);
            bx[1].grow(ub);
            return;
        }
    }
    if (!keep_new(a, b)) return;
    out.slots[h] = static_cast<std::uint32_t>(out.list.size());
    out.list.push_back({{a, b}, static_cast<std::int32_t>(out.boxes.size())});
    out.boxes.push_back({ua, ub});
}

}  // namespace

void chain_candidates(const RenderContext &ctx, const ChainSpec &chain, const LightBeams *lb, const Vec3 &x, const Vec3 &L,
                      RenderStats &st, ChainCandidates &out, const std::atomic<bool> *cancel, int threads) {
    out.list.clear();
    out.boxes.clear();
    const RenderConfig &cfg = ctx.cfg;
    auto &list = out.list;
    if (lb) {
        // a table of at most twice the list's size, cleared where the last point used it
        if (out.slots.size() > 64) out.slots.assign(64, kEmpty);
        else std::fill(out.slots.begin(), out.slots.end(), kEmpty);
    }
    if (chain.vertices == 1) {
        if (cfg.pruning == Pruning::exhaustive) {
            for (std::int64_t f : ctx.faces(chain.type(0))) list.push_back({{f, -1}});
            return;
        }
        const ScopedTimer timer(st.prune_seconds);
        auto keep = [&](std::int64_t f) { list.push_back({{f, -1}}); };
        if (lb)
            st.nodes += lb->query(x, [&](std::int64_t f, std::int64_t, const UvBox &uv, const UvBox &) {
                merge(out, f, -1, uv, UvBox{}, [](std::int64_t, std::int64_t) { return true; });
            });
        else
            st.nodes += ctx.tree(chain.type(0)).visit(x, L, ctx.law(chain.type(0)), keep);
    } else {
        if (cfg.pruning == Pruning::exhaustive) {
            for (std::int64_t f0 : ctx.faces(chain.type(0)))
                for (std::int64_t f1 : ctx.faces(chain.type(1)))
                    if (f0 != f1 && !ctx.one_plane(f0, f1)) list.push_back({{f0, f1}});
            return;
        }
        const ScopedTimer timer(st.prune_seconds);
        auto keep = [&](std::int64_t a, std::int64_t b) {
            if (!ctx.one_plane(a, b)) list.push_back({{a, b}});
        };
        if (lb)
            st.nodes += lb->query(x, [&](std::int64_t a, std::int64_t b, const UvBox &ua, const UvBox &ub) {
                merge(out, a, b, ua, ub, [&](std::int64_t f0, std::int64_t f1) { return !ctx.one_plane(f0, f1); });
            });
        else if (threads <= 1)
            st.nodes += SpecularHierarchy::visit_pairs(ctx.tree(chain.type(0)), ctx.tree(chain.type(1)), x, L,
                                                       ctx.law(chain.type(0)), ctx.law(chain.type(1)), keep, cancel);
        else {
            std::vector<std::vector<ChainCandidate>> part(static_cast<std::size_t>(threads) - 1);
            st.nodes += SpecularHierarchy::visit_pairs_parallel(
                ctx.tree(chain.type(0)), ctx.tree(chain.type(1)), x, L, ctx.law(chain.type(0)), ctx.law(chain.type(1)), threads,
                [&](int t, std::int64_t a, std::int64_t b) {
                    if (ctx.one_plane(a, b)) return;
                    (t == 0 ? list : part[static_cast<std::size_t>(t) - 1]).push_back({{a, b}});
                },
                cancel);
            for (const auto &p : part) list.insert(list.end(), p.begin(), p.end());
        }
    }
    // the exhaustive order: the paths' contributions sum as in exhaustive enumeration
    std::sort(list.begin(), list.end(), [](const ChainCandidate &a, const ChainCandidate &b) { return a.f < b.f; });
    if (!lb) list.erase(std::unique(list.begin(), list.end(), [](const ChainCandidate &a, const ChainCandidate &b) { return a.f == b.f; }), list.end());
}

void drop_body_occluded(const RenderContext &ctx, const ChainSpec &chain, const Vec3 &x, const Vec3 &L, RenderStats &st,
                        ChainCandidates &candidates) {
    std::vector<ChainCandidate> &cands = candidates.list;
    const int n = ctx.bodies.count();
    if (n == 0 || cands.empty() || !ctx.cfg.closed_bodies) return;
    thread_local std::vector<Medium> mx, ml;  // sized once per thread
    if (mx.size() < static_cast<std::size_t>(n)) {
        mx.resize(static_cast<std::size_t>(n));
        ml.resize(static_cast<std::size_t>(n));
    }
    {
        const ScopedTimer timer(st.ray_seconds);
        body_media(ctx.bodies, ctx.scene, ctx.bvh, ctx.scale, x, mx.data());
        body_media(ctx.bodies, ctx.scene, ctx.bvh, ctx.scale, L, ml.data());
    }
    std::size_t kept = 0;
    for (const auto &c : cands) {
        if (bodies_allow(ctx.scene, ctx.bodies, chain, c.f.data(), x, mx.data(), L, ml.data()))
            cands[kept++] = c;
        else
            ++st.body_occluded;
    }
    cands.resize(kept);
}

void gather_chain(const RenderContext &ctx, std::size_t ci, const Emitter &em, const Vec3 &x, const Vec3 &ng,
                  const ReceiverBsdf *glossy, RenderStats &st, double e[3]) {
    const ChainSpec &chain = ctx.chains[ci];
    thread_local ChainCandidates found;  // reused: no allocation per call
    const LightBeams *lb = ctx.cfg.pruning == Pruning::exhaustive ? nullptr : ctx.beams.at(ci, em.light, em.cell);
    chain_candidates(ctx, chain, lb, x, em.y, st, found);
    drop_body_occluded(ctx, chain, x, em.y, st, found);
    for (const auto &c : found.list)
        solve_candidate(ctx, chain, c, found.boxes_of(c), x, em.y, st, [&](const std::int64_t *fs, const Vec3 *xs) {
            if (path_irradiance(ctx, chain, em, fs, xs, x, ng, glossy, st, e)) {
                ++st.paths;
                ++st.chain_paths[ci];
            }
        });
}

}  // namespace specpoly
