// Chain gathering: every specular path of one chain from one emitter to a diffuse shading point,
// and its irradiance there (METHOD.md section 5: E = I T / |dA/domega|).
//
// Candidates are the faces (one vertex) or ordered face pairs (two) of matching materials that
// the render's pruning keeps: the light-side beams that hold the point (render/beams.hpp), the
// specular hierarchy's node tests (render/hierarchy.hpp), or every tuple (RenderConfig::pruning);
// all give the same paths, solved in face order so that their sum rounds alike. A path counts
// when it arrives from the point's lit side, every segment is unoccluded, it leaves an area
// light on its emitting side, and the chain traced forwards from the light lands at the point.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "specpoly/render/receiver_bsdf.hpp"
#include "specpoly/render/render_context.hpp"
#include "specpoly/render/timer.hpp"
#include "specpoly/solver/pair.hpp"
#include "specpoly/solver/single.hpp"

namespace specpoly {

// A candidate of a chain: its faces counted from the receiver (f[1] = -1 for one vertex), and
// where given (boxes >= 0, into ChainCandidates::boxes) a box of barycentrics on each that holds
// the vertex there of every admissible path through it (UvBox: the light-side beams'; the
// whole triangles otherwise).
struct ChainCandidate {
    std::array<std::int64_t, 2> f;
    std::int32_t boxes = -1;
};

// The candidates of one shading point, reused from point to point (no allocation once grown).
struct ChainCandidates {
    std::vector<ChainCandidate> list;
    std::vector<std::array<UvBox, 2>> boxes;
    std::vector<std::uint32_t> slots;  // chain_candidates' hash table of `list` (scratch)
    [[nodiscard]] const UvBox *boxes_of(const ChainCandidate &c) const {
        return c.boxes < 0 ? nullptr : boxes[static_cast<std::size_t>(c.boxes)].data();
    }
};

// The candidates of `chain` for paths between x and the light point L: faces {f, -1} (one
// vertex) or ordered pairs {f0, f1} (two; counted from x), sorted, as ctx.cfg.pruning finds
// them: every tuple (exhaustive), the light-side beams lb where given (each candidate once, its
// boxes the union of those of its beams that hold x: a point meets a candidate through tens of
// beams, so they are merged in a hash table as they come), else the specular hierarchy's node
// tests. Counts nodes and prune time in st. A set `cancel` may stop the pair hierarchy's visit
// early: the list is then incomplete. The pair hierarchy's visit runs on `threads` workers (the
// same list: the glint search, one visit per light and chain; a render's points run one each).
void chain_candidates(const RenderContext &ctx, const ChainSpec &chain, const LightBeams *lb, const Vec3 &x, const Vec3 &L,
                      RenderStats &st, ChainCandidates &out, const std::atomic<bool> *cancel = nullptr, int threads = 1);

// Removes from cands (of `chain`, between x and the light point L) those through which every path
// would cross a closed body's surface (closed_bodies.hpp), counted in st.body_occluded: such a
// path is occluded, so solving it is wasted (or, where the crossing lies within a ray offset of
// a vertex, would keep light that the scene blocks).
void drop_body_occluded(const RenderContext &ctx, const ChainSpec &chain, const Vec3 &x, const Vec3 &L, RenderStats &st,
                        ChainCandidates &cands);

// Whether a path of `chain` through faces fs (counted from x) between x and the light point L
// would reflect off a one-sided conductor from behind (path_irradiance then drops it): x or L,
// next to a vertex on one, lies behind its shading normals over the whole triangle, or behind
// its geometric plane where every shading normal leans to the plane's front (a reflection in
// front of such normals keeps its neighbours in front of the plane), by more than the solver's
// residual could turn (a margin of 1e-6 in cosine).
[[nodiscard]] bool behind_one_sided(const RenderContext &ctx, const ChainSpec &chain, const std::int64_t *fs, const Vec3 &x,
                                    const Vec3 &L);

// Solves candidate c of `chain` between x and L (counts it and the solve time in st) and calls
// on_path(fs, xs) for each solution: its faces and vertices, counted from x. A two-vertex search
// starts on the boxes uv (one per face; nullptr: the whole triangles). A candidate
// behind_one_sided is counted in st.behind_one_sided instead (unless ctx.cfg.cull_one_sided is
// false).
template <class OnPath>
void solve_candidate(const RenderContext &ctx, const ChainSpec &chain, const ChainCandidate &cand, const UvBox *uv,
                     const Vec3 &x, const Vec3 &L, RenderStats &st, OnPath &&on_path) {
    const std::array<std::int64_t, 2> &c = cand.f;
    if (ctx.cfg.cull_one_sided && behind_one_sided(ctx, chain, c.data(), x, L)) {
        ++st.behind_one_sided;
        return;
    }
    ++st.candidates;
    if (chain.vertices == 1) {
        VertexSolution sols[kMaxVertexSolutions];
        int n;
        {
            const ScopedTimer timer(st.solve_seconds, &st.solve_times);
            n = solve_vertex(chain.letters[0], ctx.triangle(c[0]), x, L, ctx.cfg.solver, sols, &st.solver);
        }
        for (int j = 0; j < n; ++j) on_path(c.data(), &sols[j].x);
        return;
    }
    ChainSolution sols[kMaxChainSolutions];
    const Triangle tris[2] = {ctx.triangle(c[0]), ctx.triangle(c[1])};
    int n;
    {
        const ScopedTimer timer(st.solve_seconds, &st.solve_times);
        n = solve_two_vertex(chain.c_str(), tris, x, L, ctx.cfg.solver, sols, &st.solver, nullptr, uv);
    }
    for (int j = 0; j < n; ++j) on_path(c.data(), sols[j].x);
}

// The irradiance at x (on the plane of unit normal ng, the path's side) of one path of `chain`
// from em through faces fs (counted from x) with vertices xs, each weighted by a glossy
// receiver's BSDF where `glossy` is given, added to e; false (nothing added) where the path
// does not count (it arrives from behind ng, a segment is occluded, it leaves an area light
// from behind or a one-sided conductor from behind, or the chain traced forwards misses x).
// Counts shadow rays in st.
[[nodiscard]] bool path_irradiance(const RenderContext &ctx, const ChainSpec &chain, const Emitter &em,
                                   const std::int64_t *fs, const Vec3 *xs, const Vec3 &x, const Vec3 &ng,
                                   const ReceiverBsdf *glossy, RenderStats &st, double e[3]);

// Adds the irradiance at x (geometric normal ng, facing the viewer) of every path of chain
// ctx.chains[ci] from em to e (per channel), each weighted by a glossy receiver's BSDF
// (ReceiverBsdf::weight, for the path's incident direction) where `glossy` is given; counts
// candidates, paths and rays in st.
void gather_chain(const RenderContext &ctx, std::size_t ci, const Emitter &em, const Vec3 &x, const Vec3 &ng,
                  const ReceiverBsdf *glossy, RenderStats &st, double e[3]);

}  // namespace specpoly
