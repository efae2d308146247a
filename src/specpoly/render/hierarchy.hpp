// The specular hierarchy (METHOD.md section 4): a tree over a specular mesh whose nodes bound
// positions (boxes) and normals (cones), pruning whole subtrees before any triangle is solved.
//
// A node can hold a single-vertex path between a and b only if the half vector
// h = eta_a w_a + eta_b w_b (w towards a and b from a point of the node's box) can be parallel to
// a normal of the node's cone (the Path Cuts test, Wang, Hasan, Yan 2020). The directions from a
// box to a point lie in the positive hull of those from its eight corners, bounded here by a
// circular cone; h then lies within the cap of half-angle theta_h around H = eta_a c_a + eta_b c_b;
// interpolated normals lie in the convex cone of the vertex normals, inside the node's normal
// cone. No claim is made when a cone reaches 90 degrees or a point lies in the box, so the pruned
// search returns exactly the paths of exhaustive enumeration (tested).
//
// Sides (METHOD.md section 2: decided by each triangle's geometric plane) are bounded too: a node
// also keeps a cone of its triangles' geometric normals, so that a point, or a box, far enough
// from the node lies on one side of every triangle's plane. Known sides apply the side condition
// (R: both neighbours on one side, T: on opposite sides) and fix which neighbour sees the inside
// index, so that one index pair is tested instead of both. Under the law the tangential parts of
// eta_a w_a and eta_b w_b cancel, so eta_a sin(w_a, n) = eta_b sin(w_b, n): Snell's sine test,
// which bites where the cap does not (for refraction |H| is only about |eta_a - eta_b|).
//
// Pairs of nodes (two-vertex chains) take the same tests at both vertices, with the directions
// between the nodes in the cone of their difference box, and at leaf pairs the triangles' own
// vertices, planes and normal cones. Triangles that touch (share a vertex) have no such cone: the
// positive hull of their difference vectors bounds the angle of their chords to the normals
// instead, and leaves too close for a box cone get a precomputed chord-sine bound (both from the
// geometry alone, by prepare_pairs()).
//
// This header holds the declarations and the templates (the constructor's front end, visit,
// visit_pairs and its shared form, visit_pairs_parallel, over one walk); the build,
// prepare_pairs and the node and triangle tests are in hierarchy.cpp.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "specpoly/geometry/bvh.hpp"
#include "specpoly/math/constants.hpp"
#include "specpoly/math/parallel.hpp"
#include "specpoly/math/vec3.hpp"

namespace specpoly {

// What a node test knows of a vertex: reflection or refraction and, for a refraction, the index
// of the inside (1 outside). eta <= 0: the index is not known (several dielectrics): no test.
struct VertexLaw {
    bool reflect = true;
    double eta = 1.0;
    [[nodiscard]] bool testable() const { return reflect || eta > 0.0; }
};

class SpecularHierarchy {
  public:
    struct Node {
        Box box;
        Vec3 axis;          // normal cone: unit axis ...
        double cos_half;    // ... and cosine of its half-angle (<= 0: no bound)
        Vec3 gaxis;         // geometric normals (oriented like the vertex normals): unit axis ...
        double gcos = -1.0; // ... and cosine of the half-angle (<= 0: no bound)
        double half = kPi, ghalf = kPi;  // the two half-angles (pi: no bound)
        std::int64_t first = 0, count = 0;  // leaf: range in faces(); inner: first = left child, count = 0
    };

    SpecularHierarchy() = default;
    // faces: indices into the caller's face list; tri_points(f, k) and tri_normal(f, k) give vertex
    // k of face f and its unit normal. Gathers them into arrays (by face) for init().
    template <class Points, class Normals>
    SpecularHierarchy(std::vector<std::int64_t> faces, Points &&tri_points, Normals &&tri_normals)
        : faces_(std::move(faces)) {
        const std::size_t n = faces_.size();
        std::vector<Tri> points(n), normals(n);
        for (std::size_t i = 0; i < n; ++i)
            for (int k = 0; k < 3; ++k) {
                points[i][k] = tri_points(faces_[i], k);
                normals[i][k] = tri_normals(faces_[i], k);
            }
        init(std::move(points), normals);
    }

    [[nodiscard]] bool empty() const { return nodes_.empty(); }
    [[nodiscard]] std::size_t node_count() const { return nodes_.size(); }

    // Calls leaf(face) for every face of every node that the test cannot exclude, for a vertex
    // with law `law` between endpoints a and b. Returns the number of nodes visited (0 and every
    // face when the law is not testable).
    template <class Leaf>
    std::uint64_t visit(const Vec3 &a, const Vec3 &b, const VertexLaw &law, Leaf &&leaf) const {
        if (nodes_.empty()) return 0;
        if (!law.testable()) {
            for (std::int64_t f : faces_) leaf(f);
            return 0;
        }
        std::int64_t stack[128];
        int top = 0;
        stack[top++] = 0;
        std::uint64_t visited = 0;
        while (top > 0) {
            const Node &nd = nodes_[static_cast<std::size_t>(stack[--top])];
            ++visited;
            if (excludes(nd, a, b, law)) continue;
            if (nd.count > 0) {
                for (std::int64_t i = nd.first; i < nd.first + nd.count; ++i) leaf(faces_[static_cast<std::size_t>(i)]);
                continue;
            }
            if (top + 2 <= 128) {
                stack[top++] = nd.first;
                stack[top++] = nd.first + 1;
            } else {  // never with the depth limit of build(); kept for safety: visit everything below
                for (std::int64_t i = 0; i < static_cast<std::int64_t>(faces_.size()); ++i) leaf(faces_[static_cast<std::size_t>(i)]);
                return visited;
            }
        }
        return visited;
    }

    // Precomputes what the pair test of nearby triangles of this tree needs at every shading
    // point, from the geometry alone: for triangles that share a vertex, the bound
    // hull_cos_to_line of their difference vectors against each one's normal-cone axis; for
    // leaves too close for a node test (their difference box holds 0 or no narrow cone), a
    // lower bound on the sine between their chords and each leaf's normals (close_leaves_).
    // Not thread-safe: call once before concurrent visit_pairs (the renderer does, under a lock).
    // A set `cancel` (optional) stops it within 1024 triangles or 4096 node pairs and returns
    // false, keeping nothing of the bounds (a later call builds them whole): 8.9 s at 200k
    // triangles on one thread.
    [[nodiscard]] bool prepare_pairs(const std::atomic<bool> *cancel = nullptr);

    // Calls leaf(fa, fb) for every pair of faces (fa from ta, fb from tb, fa != fb) whose node pair
    // the pair test cannot exclude: vertex 1 on ta next to a, vertex 2 on tb next to b. Returns
    // the number of node pairs visited. A set `cancel` (optional) stops the visit within 4096
    // node pairs, its leaves then incomplete (the glint search's prune runs seconds on one thread).
    template <class Leaf>
    static std::uint64_t visit_pairs(const SpecularHierarchy &ta, const SpecularHierarchy &tb, const Vec3 &a, const Vec3 &b,
                                     const VertexLaw &la, const VertexLaw &lb, Leaf &&leaf,
                                     const std::atomic<bool> *cancel = nullptr) {
        if (ta.nodes_.empty() || tb.nodes_.empty()) return 0;
        if (!la.testable() || !lb.testable()) {
            every_pair(ta, tb, leaf);
            return 0;
        }
        bool first = true;
        return walk_pairs(ta, tb, a, b, la, lb, [&](NodePair &r) {
            if (!first) return false;
            first = false;
            r = {0, 0};
            return true;
        }, leaf, cancel);
    }

    // visit_pairs on `threads` workers: the same leaves, calling leaf(t, fa, fb) from worker t
    // (0 <= t < threads) in no set order, and the same count of node pairs visited. The top of
    // the search is expanded breadth-first on the calling thread into kSharedPairs node pairs
    // per worker, which the workers then take one at a time: a node pair's subtree costs from
    // nothing to seconds (crushed foil), so the shares must be many and small.
    template <class Leaf>
    static std::uint64_t visit_pairs_parallel(const SpecularHierarchy &ta, const SpecularHierarchy &tb, const Vec3 &a,
                                              const Vec3 &b, const VertexLaw &la, const VertexLaw &lb, int threads, Leaf &&leaf,
                                              const std::atomic<bool> *cancel = nullptr) {
        if (threads <= 1 || ta.nodes_.empty() || tb.nodes_.empty() || !la.testable() || !lb.testable())
            return visit_pairs(ta, tb, a, b, la, lb, [&](std::int64_t fa, std::int64_t fb) { leaf(0, fa, fb); }, cancel);
        std::uint64_t visited = 0;
        const std::vector<NodePair> shares =
            top_pairs(ta, tb, a, b, la, lb, kSharedPairs * static_cast<std::size_t>(threads), visited);
        std::atomic<std::size_t> next{0};
        std::vector<std::uint64_t> counts(static_cast<std::size_t>(threads), 0);
        run_workers(threads, [&](int t) {
            counts[static_cast<std::size_t>(t)] = walk_pairs(ta, tb, a, b, la, lb, [&](NodePair &r) {
                if (cancel && cancel->load(std::memory_order_relaxed)) return false;
                const std::size_t i = next.fetch_add(1);
                if (i >= shares.size()) return false;
                r = shares[i];
                return true;
            }, [&](std::int64_t fa, std::int64_t fb) { leaf(t, fa, fb); }, cancel);
        });
        for (std::uint64_t c : counts) visited += c;
        return visited;
    }

  private:
    using Tri = std::array<Vec3, 3>;
    using NodePair = std::array<std::int64_t, 2>;
    // Node pairs per worker that visit_pairs_parallel shares out. Crushed foil RR glints (17k
    // triangles, 17M node pairs): the prune took 12.9 s on one thread, 6.9 s on two.
    static constexpr std::size_t kSharedPairs = 64;

    // A triangle's cone of unit vertex normals (ok false when it reaches 90 degrees).
    struct NormalCone {
        Vec3 axis;
        double cos_half = -1.0, half = 0.0;
        bool ok = false;
    };
    // A precomputed neighbour j of a triangle (sharing a vertex) and their hull_cos_to_line bound.
    struct Touch {
        std::uint32_t j;
        double cos;
    };
    // A leaf pair of one tree too close for the node test, with lower bounds on the sine between
    // any chord x_b - x_a (x_a in a triangle of leaf a, x_b of leaf b) and the normals of x_a's
    // triangle (s_ab), and of x_b's (s_ba).
    struct CloseLeaves {
        std::uint32_t a, b;
        double s_ab, s_ba;
        bool operator<(const CloseLeaves &o) const { return a < o.a || (a == o.a && b < o.b); }
    };
    // The directions from a node's box (or a triangle) to an endpoint: a cone and the endpoint's
    // side of every triangle plane there; ok false when unbounded (the endpoint in the box).
    // Cached per node and per triangle for one visit_pairs call (keyed by a stamp), since a
    // node meets many partners.
    struct EndCone {
        std::uint64_t stamp = 0;
        Vec3 c;
        double cos = -1.0, half = kPi;
        int side = 0;
        bool ok = false;
    };
    struct EndCache {
        std::vector<EndCone> node, tri;
        std::uint64_t stamp = 0;
        const SpecularHierarchy *tree = nullptr;
        Vec3 end;
        // Starts a visit_pairs call on tree t with endpoint e (invalidates every cached cone).
        void begin(const SpecularHierarchy &t, const Vec3 &e);
        // The cone of node i / triangle i (leaf position): cached, else computed by fill_*.
        const EndCone &of_node(std::size_t i) {
            EndCone &c = node[i];
            if (c.stamp != stamp) fill_node(i, c);
            return c;
        }
        const EndCone &of_triangle(std::size_t i) {
            EndCone &c = tri[i];
            if (c.stamp != stamp) fill_triangle(i, c);
            return c;
        }
        // Computes c for node i / triangle i and stamps it.
        void fill_node(std::size_t i, EndCone &c) const;
        void fill_triangle(std::size_t i, EndCone &c) const;
    };
    // This thread's caches of endpoint cones (which: 0 for vertex 1's tree, 1 for vertex 2's):
    // reused, so that allocation happens only for a larger tree.
    static EndCache &end_cache(int which) {
        thread_local EndCache cache[2];
        return cache[which];
    }

    // leaf(fa, fb) for every pair of distinct faces: the search without a test.
    template <class Leaf>
    static void every_pair(const SpecularHierarchy &ta, const SpecularHierarchy &tb, Leaf &&leaf) {
        for (std::int64_t fa : ta.faces_)
            for (std::int64_t fb : tb.faces_)
                if (fa != fb) leaf(fa, fb);
    }

    // The depth-first pair search of visit_pairs below each node pair that next_root(r) yields
    // (until it returns false), on this thread's cones of the endpoints. Returns the node pairs
    // visited. Both laws testable, both trees not empty.
    template <class NextRoot, class Leaf>
    static std::uint64_t walk_pairs(const SpecularHierarchy &ta, const SpecularHierarchy &tb, const Vec3 &a, const Vec3 &b,
                                    const VertexLaw &la, const VertexLaw &lb, NextRoot &&next_root, Leaf &&leaf,
                                    const std::atomic<bool> *cancel) {
        EndCache &cache_a = end_cache(0), &cache_b = end_cache(1);
        cache_a.begin(ta, a);
        cache_b.begin(tb, b);
        std::int64_t stack[256][2];
        std::uint64_t visited = 0;
        NodePair root;
        while (next_root(root)) {
            int top = 0;
            stack[top][0] = root[0];
            stack[top++][1] = root[1];
            while (top > 0) {
                --top;
                const std::int64_t ia = stack[top][0], ib = stack[top][1];
                ++visited;
                if (cancel && (visited & 4095) == 0 && cancel->load(std::memory_order_relaxed)) return visited;
                const int kids = test_pair(ta, tb, ia, ib, cache_a, cache_b, la, lb, leaf);
                if (kids == 0) continue;
                if (top + 2 > 256) {  // never with trees of depth <= 60; safety: everything below
                    every_pair(ta, tb, leaf);
                    return visited;
                }
                push_children(ta, tb, ia, ib, kids, stack[top], stack[top + 1]);
                top += 2;
            }
        }
        return visited;
    }

    // Node pairs whose subtrees together hold every leaf pair that visit_pairs finds: the root
    // pair expanded breadth-first, each pair tested as walk_pairs tests it, until at least
    // `count` wait or none is left to split (leaf pairs wait as they are). Adds the pairs tested
    // (expanded or dropped) to visited; the waiting ones are not yet tested.
    static std::vector<NodePair> top_pairs(const SpecularHierarchy &ta, const SpecularHierarchy &tb, const Vec3 &a,
                                           const Vec3 &b, const VertexLaw &la, const VertexLaw &lb, std::size_t count,
                                           std::uint64_t &visited) {
        EndCache &cache_a = end_cache(0), &cache_b = end_cache(1);
        cache_a.begin(ta, a);
        cache_b.begin(tb, b);
        std::vector<NodePair> wait{{0, 0}}, next;
        for (bool split = true; split && wait.size() < count;) {
            split = false;
            next.clear();
            for (const NodePair &p : wait) {
                const Node &A = ta.nodes_[static_cast<std::size_t>(p[0])], &B = tb.nodes_[static_cast<std::size_t>(p[1])];
                if (A.count > 0 && B.count > 0) {
                    next.push_back(p);
                    continue;
                }
                ++visited;
                const int kids = test_pair(ta, tb, p[0], p[1], cache_a, cache_b, la, lb, [](std::int64_t, std::int64_t) {});
                if (kids == 0) continue;
                next.emplace_back();
                next.emplace_back();
                push_children(ta, tb, p[0], p[1], kids, next[next.size() - 2].data(), next.back().data());
                split = true;
            }
            wait.swap(next);
        }
        return wait;
    }

    // walk_pairs' step on node pair (ia, ib): 0 when the pair test excludes it or it is a leaf
    // pair (whose triangle pairs then go to leaf), else which node to split (1: A, 2: B).
    template <class Leaf>
    static int test_pair(const SpecularHierarchy &ta, const SpecularHierarchy &tb, std::int64_t ia, std::int64_t ib,
                         EndCache &cache_a, EndCache &cache_b, const VertexLaw &la, const VertexLaw &lb, Leaf &&leaf) {
        const Node &A = ta.nodes_[static_cast<std::size_t>(ia)];
        const Node &B = tb.nodes_[static_cast<std::size_t>(ib)];
        if (pair_excludes(A, B, cache_a.of_node(static_cast<std::size_t>(ia)), cache_b.of_node(static_cast<std::size_t>(ib)), la,
                          lb))
            return 0;
        if (A.count > 0 && B.count > 0) {
            if (&ta == &tb && ta.touch_ready_) {
                const CloseLeaves *c = ta.close_leaves(static_cast<std::size_t>(ia), static_cast<std::size_t>(ib));
                if (c && (close_excludes(A, cache_a.of_node(static_cast<std::size_t>(ia)), c->s_ab, la) ||
                          close_excludes(B, cache_b.of_node(static_cast<std::size_t>(ib)), c->s_ba, lb)))
                    return 0;
            }
            for (std::int64_t i = A.first; i < A.first + A.count; ++i)
                for (std::int64_t j = B.first; j < B.first + B.count; ++j) {
                    const std::size_t ui = static_cast<std::size_t>(i), uj = static_cast<std::size_t>(j);
                    const std::int64_t fa = ta.faces_[ui], fb = tb.faces_[uj];
                    if (fa != fb && !triangles_exclude(ta, ui, tb, uj, cache_a.of_triangle(ui), cache_b.of_triangle(uj), la, lb))
                        leaf(fa, fb);
                }
            return 0;
        }
        // split the larger node (a leaf is never split)
        const Vec3 da = A.box.hi - A.box.lo, db = B.box.hi - B.box.lo;
        return B.count > 0 || (A.count == 0 && dot(da, da) >= dot(db, db)) ? 1 : 2;
    }

    // The two children of node pair (ia, ib) when node `kids` (1: A, 2: B) splits, into c0, c1.
    static void push_children(const SpecularHierarchy &ta, const SpecularHierarchy &tb, std::int64_t ia, std::int64_t ib,
                              int kids, std::int64_t *c0, std::int64_t *c1) {
        if (kids == 1) {
            const std::int64_t f = ta.nodes_[static_cast<std::size_t>(ia)].first;
            c0[0] = f, c0[1] = ib, c1[0] = f + 1, c1[1] = ib;
        } else {
            const std::int64_t f = tb.nodes_[static_cast<std::size_t>(ib)].first;
            c0[0] = ia, c0[1] = f, c1[0] = ia, c1[1] = f + 1;
        }
    }

    // The single-vertex node test: true proves no path through nd between a and b.
    static bool excludes(const Node &nd, const Vec3 &a, const Vec3 &b, const VertexLaw &law);
    // The node-pair test: true proves no two-vertex path with vertex 1 in A and vertex 2 in B.
    static bool pair_excludes(const Node &A, const Node &B, const EndCone &ea, const EndCone &eb, const VertexLaw &la,
                              const VertexLaw &lb);
    // A lower bound on the sine between chords from triangle i to j and i's normals.
    double chord_sine(std::size_t i, std::size_t j) const;
    // Fills close_leaves_ (sorted) for prepare_pairs; false when cancelled (close_leaves_ then
    // partial).
    bool prepare_close_leaves(const std::atomic<bool> *cancel);
    // The precomputed bounds of leaves (a, b), or nullptr.
    const CloseLeaves *close_leaves(std::size_t a, std::size_t b) const;
    // The sine test for a whole close leaf pair at one vertex: true proves the law impossible.
    static bool close_excludes(const Node &nd, const EndCone &ec, double s, const VertexLaw &law);
    // hull_cos_to_line of triangles p (leaf position i) and q against i's normal axis: computed.
    double touching_cos_far(std::size_t i, const Tri &p, const Tri &q) const;
    // The same for the pair (i, j) of one tree: precomputed for touching neighbours, else computed.
    double touching_cos(std::size_t i, std::size_t j, const Tri &p, const Tri &q) const;
    // The pair test on two triangles (leaf positions i of ta, j of tb) with their own vertices:
    // true proves no path through them.
    static bool triangles_exclude(const SpecularHierarchy &ta, std::size_t i, const SpecularHierarchy &tb, std::size_t j,
                                  const EndCone &ea, const EndCone &eb, const VertexLaw &la, const VertexLaw &lb);

    // The non-template part of construction: points and (not yet normalized) vertex normals of
    // faces_[i], by face; builds the tree and stores the triangles in leaf order.
    void init(std::vector<Tri> points, const std::vector<Tri> &normals);
    // Builds the subtree of node over order_[first, first + count).
    void build(std::size_t node, std::int64_t first, std::int64_t count, int depth);

    std::vector<std::int64_t> faces_, order_;
    std::vector<Tri> pts_, nrm_;
    std::vector<Vec3> geo_;
    std::vector<NormalCone> ncone_;  // per triangle (leaf order)
    bool touch_ready_ = false;       // prepare_pairs: neighbours sharing a vertex, CSR
    std::vector<std::size_t> touch_first_;
    std::vector<Touch> touch_;
    std::vector<CloseLeaves> close_leaves_;  // sorted by (a, b)
    std::vector<Node> nodes_;
};

}  // namespace specpoly
