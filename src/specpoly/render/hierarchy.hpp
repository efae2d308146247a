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

    // The certified node test (see the file comment). True proves that no point of the node's
    // box with a normal of its cone satisfies the law between a and b.
    static bool excludes(const Node &nd, const Vec3 &a, const Vec3 &b, double eta_a, double eta_b) {
        if (!(nd.cos_half > 1e-6)) return false;
        auto cone_to = [&](const Vec3 &x, Vec3 &axis, double &cos_half) {
            Vec3 w[8];
            Vec3 sum;
            for (int c = 0; c < 8; ++c) {
                const Vec3 corner{(c & 1) ? nd.box.hi.x : nd.box.lo.x, (c & 2) ? nd.box.hi.y : nd.box.lo.y,
                                  (c & 4) ? nd.box.hi.z : nd.box.lo.z};
                const Vec3 d = x - corner;
                const double l = norm(d);
                if (!(l > 0.0)) return false;
                w[c] = (1.0 / l) * d;
                sum += w[c];
            }
            const double sl = norm(sum);
            if (!(sl > 0.0)) return false;
            axis = (1.0 / sl) * sum;
            cos_half = 1.0;
            for (const Vec3 &v : w) cos_half = std::min(cos_half, dot(axis, v));
            return cos_half > 1e-6;
        };
        // a point inside the box sees every direction
        auto inside = [&](const Vec3 &x) {
            return x.x >= nd.box.lo.x && x.x <= nd.box.hi.x && x.y >= nd.box.lo.y && x.y <= nd.box.hi.y &&
                   x.z >= nd.box.lo.z && x.z <= nd.box.hi.z;
        };
        if (inside(a) || inside(b)) return false;
        Vec3 ca, cb;
        double cos_a, cos_b;
        if (!cone_to(a, ca, cos_a) || !cone_to(b, cb, cos_b)) return false;
        const Vec3 H = eta_a * ca + eta_b * cb;
        const double radius =
            eta_a * std::sqrt(std::max(0.0, 2.0 - 2.0 * cos_a)) + eta_b * std::sqrt(std::max(0.0, 2.0 - 2.0 * cos_b));
        const double hl = norm(H);
        if (!(hl > radius)) return false;
        const double theta_h = std::asin(std::min(1.0, radius / hl));
        const double phi = std::acos(std::min(1.0, nd.cos_half));
        const double total = theta_h + phi + 1e-9;  // rounding of the normalizations
        if (total >= 1.5707963267948966) return false;
        return std::fabs(dot((1.0 / hl) * H, nd.axis)) < std::cos(total);
    }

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
