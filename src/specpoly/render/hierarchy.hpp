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
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "specpoly/geometry/bvh.hpp"
#include "specpoly/math/vec3.hpp"

namespace specpoly {

class SpecularHierarchy {
  public:
    struct Node {
        Box box;
        Vec3 axis;          // normal cone: unit axis ...
        double cos_half;    // ... and cosine of its half-angle (<= 0: no bound)
        std::int64_t first = 0, count = 0;  // leaf: range in faces(); inner: first = left child, count = 0
    };

    SpecularHierarchy() = default;
    // faces: indices into the caller's face list; tri_points(f, k) and tri_normal(f, k) give vertex
    // k of face f and its unit normal.
    template <class Points, class Normals>
    SpecularHierarchy(std::vector<std::int64_t> faces, Points &&tri_points, Normals &&tri_normals)
        : faces_(std::move(faces)) {
        if (faces_.empty()) return;
        const std::size_t n = faces_.size();
        pts_.resize(n);
        nrm_.resize(n);
        for (std::size_t i = 0; i < n; ++i)
            for (int k = 0; k < 3; ++k) {
                pts_[i][k] = tri_points(faces_[i], k);
                nrm_[i][k] = normalize(tri_normals(faces_[i], k));
            }
        order_.resize(n);
        for (std::size_t i = 0; i < n; ++i) order_[i] = static_cast<std::int64_t>(i);
        nodes_.reserve(2 * n);
        nodes_.push_back({});
        build(0, 0, static_cast<std::int64_t>(n), 0);
        // store faces in leaf order
        std::vector<std::int64_t> f(n);
        for (std::size_t i = 0; i < n; ++i) f[i] = faces_[static_cast<std::size_t>(order_[i])];
        faces_ = std::move(f);
    }

    [[nodiscard]] bool empty() const { return nodes_.empty(); }
    [[nodiscard]] std::size_t node_count() const { return nodes_.size(); }

    // Calls leaf(face) for every face of every node that the test cannot exclude, for endpoint a,
    // endpoint b, and each of the n_etas index pairs (the law must be possible for one of them).
    // Returns the number of nodes visited.
    template <class Leaf>
    std::uint64_t visit(const Vec3 &a, const Vec3 &b, const double (*etas)[2], int n_etas, Leaf &&leaf) const {
        if (nodes_.empty()) return 0;
        std::int64_t stack[128];
        int top = 0;
        stack[top++] = 0;
        std::uint64_t visited = 0;
        while (top > 0) {
            const Node &nd = nodes_[static_cast<std::size_t>(stack[--top])];
            ++visited;
            bool possible = false;
            for (int e = 0; e < n_etas && !possible; ++e) possible = !excludes(nd, a, b, etas[e][0], etas[e][1]);
            if (!possible) continue;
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

  private:
    using Tri = std::array<Vec3, 3>;

    // A circular cone (unit axis, cosine of the half-angle) bounding the unit directions of
    // eight vectors; false when one is zero or the cone reaches 90 degrees.
    static bool cone_of(const Vec3 (&v)[8], Vec3 &axis, double &cos_half) {
        Vec3 w[8], sum;
        for (int c = 0; c < 8; ++c) {
            const double l = norm(v[c]);
            if (!(l > 0.0)) return false;
            w[c] = (1.0 / l) * v[c];
            sum += w[c];
        }
        const double sl = norm(sum);
        if (!(sl > 0.0)) return false;
        axis = (1.0 / sl) * sum;
        cos_half = 1.0;
        for (const Vec3 &x : w) cos_half = std::min(cos_half, dot(axis, x));
        return cos_half > 1e-6;
    }
    // The eight corners of box b, each minus x (directions from x to the box: `from` false) or x
    // minus each (directions from the box to x).
    static void corners(const Box &b, const Vec3 &x, bool to_x, Vec3 (&v)[8]) {
        for (int c = 0; c < 8; ++c) {
            const Vec3 k{(c & 1) ? b.hi.x : b.lo.x, (c & 2) ? b.hi.y : b.lo.y, (c & 4) ? b.hi.z : b.lo.z};
            v[c] = to_x ? x - k : k - x;
        }
    }
    static bool inside(const Box &b, const Vec3 &x) {
        return x.x >= b.lo.x && x.x <= b.hi.x && x.y >= b.lo.y && x.y <= b.hi.y && x.z >= b.lo.z && x.z <= b.hi.z;
    }
    // The half-vector test for one vertex: directions towards its neighbours in the cones
    // (ca, cos_a) and (cb, cos_b), normals in the cone (n, cos_n). True proves the law impossible.
    static bool cap_excludes(const Vec3 &ca, double cos_a, const Vec3 &cb, double cos_b, double eta_a, double eta_b,
                             const Vec3 &n, double cos_n) {
        if (!(cos_n > 1e-6)) return false;
        const Vec3 H = eta_a * ca + eta_b * cb;
        const double radius =
            eta_a * std::sqrt(std::max(0.0, 2.0 - 2.0 * cos_a)) + eta_b * std::sqrt(std::max(0.0, 2.0 - 2.0 * cos_b));
        const double hl = norm(H);
        if (!(hl > radius)) return false;
        const double total = std::asin(std::min(1.0, radius / hl)) + std::acos(std::min(1.0, cos_n)) + 1e-9;
        if (total >= 1.5707963267948966) return false;
        return std::fabs(dot((1.0 / hl) * H, n)) < std::cos(total);
    }

    // The certified node test (see the file comment). True proves that no point of the node's
    // box with a normal of its cone satisfies the law between a and b.
    static bool excludes(const Node &nd, const Vec3 &a, const Vec3 &b, double eta_a, double eta_b) {
        if (!(nd.cos_half > 1e-6) || inside(nd.box, a) || inside(nd.box, b)) return false;
        Vec3 va[8], vb[8], ca, cb;
        double cos_a, cos_b;
        corners(nd.box, a, true, va);
        corners(nd.box, b, true, vb);
        if (!cone_of(va, ca, cos_a) || !cone_of(vb, cb, cos_b)) return false;
        return cap_excludes(ca, cos_a, cb, cos_b, eta_a, eta_b, nd.axis, nd.cos_half);
    }

    // The pair test: vertex 1 in node A (previous neighbour a), vertex 2 in node B (next
    // neighbour b). Directions between the nodes lie in the cone of the difference box B - A.
    static bool pair_excludes(const Node &A, const Node &B, const Vec3 &a, const Vec3 &b, const double (*ea)[2], int na,
                              const double (*eb)[2], int nb) {
        Box diff;  // B - A
        diff.lo = B.box.lo - A.box.hi;
        diff.hi = B.box.hi - A.box.lo;
        if (inside(diff, Vec3{})) return false;
        Vec3 v[8], fwd, back;
        double cos_f, cos_b;
        corners(diff, Vec3{}, false, v);
        if (!cone_of(v, fwd, cos_f)) return false;
        back = -fwd;
        cos_b = cos_f;
        auto vertex_excluded = [&](const Node &nd, const Vec3 &end, const Vec3 &other, double cos_o, bool end_first,
                                   const double (*etas)[2], int n) {
            if (!(nd.cos_half > 1e-6) || inside(nd.box, end)) return false;
            Vec3 ve[8], ce;
            double cos_e;
            corners(nd.box, end, true, ve);
            if (!cone_of(ve, ce, cos_e)) return false;
            for (int e = 0; e < n; ++e) {
                const bool ex = end_first ? cap_excludes(ce, cos_e, other, cos_o, etas[e][0], etas[e][1], nd.axis, nd.cos_half)
                                          : cap_excludes(other, cos_o, ce, cos_e, etas[e][0], etas[e][1], nd.axis, nd.cos_half);
                if (!ex) return false;
            }
            return true;
        };
        return vertex_excluded(A, a, fwd, cos_f, true, ea, na) || vertex_excluded(B, b, back, cos_b, false, eb, nb);
    }

  public:
    // Calls leaf(fa, fb) for every pair of faces (fa from ta, fb from tb, fa != fb) whose node pair
    // the pair test cannot exclude: vertex 1 on ta next to a, vertex 2 on tb next to b. Returns
    // the number of node pairs visited.
    template <class Leaf>
    static std::uint64_t visit_pairs(const SpecularHierarchy &ta, const SpecularHierarchy &tb, const Vec3 &a, const Vec3 &b,
                                     const double (*ea)[2], int na, const double (*eb)[2], int nb, Leaf &&leaf) {
        if (ta.nodes_.empty() || tb.nodes_.empty()) return 0;
        std::int64_t stack[256][2];
        int top = 0;
        stack[top][0] = 0;
        stack[top++][1] = 0;
        std::uint64_t visited = 0;
        while (top > 0) {
            --top;
            const Node &A = ta.nodes_[static_cast<std::size_t>(stack[top][0])];
            const Node &B = tb.nodes_[static_cast<std::size_t>(stack[top][1])];
            const std::int64_t ia = stack[top][0], ib = stack[top][1];
            ++visited;
            if (pair_excludes(A, B, a, b, ea, na, eb, nb)) continue;
            if (A.count > 0 && B.count > 0) {
                for (std::int64_t i = A.first; i < A.first + A.count; ++i)
                    for (std::int64_t j = B.first; j < B.first + B.count; ++j) {
                        const std::int64_t fa = ta.faces_[static_cast<std::size_t>(i)], fb = tb.faces_[static_cast<std::size_t>(j)];
                        if (fa != fb) leaf(fa, fb);
                    }
                continue;
            }
            // split the larger node (a leaf is never split)
            const Vec3 da = A.box.hi - A.box.lo, db = B.box.hi - B.box.lo;
            const bool split_a = B.count > 0 || (A.count == 0 && dot(da, da) >= dot(db, db));
            if (top + 2 > 256) {  // never with trees of depth <= 60; safety: everything below
                for (std::int64_t fa : ta.faces_)
                    for (std::int64_t fb : tb.faces_)
                        if (fa != fb) leaf(fa, fb);
                return visited;
            }
            if (split_a) {
                stack[top][0] = A.first;
                stack[top++][1] = ib;
                stack[top][0] = A.first + 1;
                stack[top++][1] = ib;
            } else {
                stack[top][0] = ia;
                stack[top++][1] = B.first;
                stack[top][0] = ia;
                stack[top++][1] = B.first + 1;
            }
        }
        return visited;
    }

  private:
    void build(std::size_t node, std::int64_t first, std::int64_t count, int depth) {
        Box box, cbox;
        Vec3 nsum;
        for (std::int64_t i = first; i < first + count; ++i) {
            const std::size_t t = static_cast<std::size_t>(order_[static_cast<std::size_t>(i)]);
            for (int k = 0; k < 3; ++k) {
                box.grow(pts_[t][k]);
                nsum += nrm_[t][k];
            }
            cbox.grow((1.0 / 3.0) * (pts_[t][0] + pts_[t][1] + pts_[t][2]));
        }
        Node &nd = nodes_[node];
        nd.box = box;
        const double nl = norm(nsum);
        nd.axis = nl > 0.0 ? (1.0 / nl) * nsum : Vec3{0, 0, 1};
        nd.cos_half = nl > 0.0 ? 1.0 : -1.0;
        for (std::int64_t i = first; i < first + count; ++i)
            for (int k = 0; k < 3; ++k)
                nd.cos_half = std::min(nd.cos_half, dot(nd.axis, nrm_[static_cast<std::size_t>(order_[static_cast<std::size_t>(i)])][k]));
        if (count <= 4 || depth >= 60) {
            nd.first = first;
            nd.count = count;
            return;
        }
        const Vec3 ext = cbox.hi - cbox.lo;
        const int axis = ext.x >= ext.y && ext.x >= ext.z ? 0 : (ext.y >= ext.z ? 1 : 2);
        auto mid = order_.begin() + first + count / 2;
        std::nth_element(order_.begin() + first, mid, order_.begin() + first + count, [&](std::int64_t x, std::int64_t y) {
            const Tri &tx = pts_[static_cast<std::size_t>(x)], &ty = pts_[static_cast<std::size_t>(y)];
            return tx[0][axis] + tx[1][axis] + tx[2][axis] < ty[0][axis] + ty[1][axis] + ty[2][axis];
        });
        const std::int64_t left = static_cast<std::int64_t>(nodes_.size());
        nodes_.push_back({});
        nodes_.push_back({});
        nodes_[node].first = left;
        nodes_[node].count = 0;
        build(static_cast<std::size_t>(left), first, count / 2, depth + 1);
        build(static_cast<std::size_t>(left + 1), first + count / 2, count - count / 2, depth + 1);
    }

    std::vector<std::int64_t> faces_, order_;
    std::vector<Tri> pts_, nrm_;
    std::vector<Node> nodes_;
};

}  // namespace specpoly
