// A bounding volume hierarchy over triangles for visibility and camera rays.
//
// Build: binned surface area heuristic (Wald, "On fast construction of SAH-based bounding volume
// hierarchies", 2007), 12 bins per axis, leaves of at most 4 triangles. Traversal: nearest hit
// (closest t in (t_min, t_max)) or any hit (shadow rays), ordered by the near child's entry
// distance. Ray / triangle: Moller-Trumbore, double precision throughout.
//
// The build allocates (once per scene); queries do not allocate and never throw.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "specpoly/math/constants.hpp"
#include "specpoly/math/vec3.hpp"

namespace specpoly {

struct Box {
    Vec3 lo{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
            std::numeric_limits<double>::infinity()};
    Vec3 hi{-std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
            -std::numeric_limits<double>::infinity()};
    void grow(const Vec3 &p) {
        lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
        hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
    }
    void grow(const Box &b) {
        grow(b.lo);
        grow(b.hi);
    }
    [[nodiscard]] double area() const {
        const Vec3 d = hi - lo;
        if (!(d.x >= 0.0)) return 0.0;
        return 2.0 * (d.x * d.y + d.y * d.z + d.z * d.x);
    }
};

struct Hit {
    double t = std::numeric_limits<double>::infinity();
    std::int64_t face = -1;  // -1: no hit
    double u = 0.0, v = 0.0; // barycentrics of vertices 1 and 2
};

class Bvh {
  public:
    // positions: V x 3, faces: F x 3 vertex indices (validated by the caller).
    Bvh(const double *positions, std::int64_t vertex_count, const std::int64_t *faces, std::int64_t face_count) {
        tris_.resize(static_cast<std::size_t>(face_count));
        for (std::int64_t f = 0; f < face_count; ++f) {
            auto vert = [&](int k) {
                const double *p = positions + 3 * faces[3 * f + k];
                return Vec3{p[0], p[1], p[2]};
            };
            tris_[f] = {vert(0), vert(1), vert(2)};
        }
        (void)vertex_count;
        order_.resize(tris_.size());
        for (std::size_t i = 0; i < order_.size(); ++i) order_[i] = static_cast<std::int64_t>(i);
        if (!tris_.empty()) {
            nodes_.reserve(2 * tris_.size());
            nodes_.push_back({});
            build(0, 0, static_cast<std::int64_t>(tris_.size()), 0);
        }
    }

    [[nodiscard]] std::size_t node_count() const { return nodes_.size(); }

    // Nearest hit with t in (t_min, t_max), or any hit there when `any` (shadow rays).
    [[nodiscard]] Hit intersect(const Vec3 &o, const Vec3 &d, double t_min, double t_max, bool any = false) const {
        Hit hit;
        if (nodes_.empty()) return hit;
        const Vec3 inv{1.0 / d.x, 1.0 / d.y, 1.0 / d.z};
        // Depth-first, one node popped for at most two pushed: the stack holds at most depth + 1
        // nodes. build() splits by SAH to depth 48 at most, then at medians (each child at most
        // half the triangles), so depth <= 48 + log2(triangles) <= 48 + 63 < 128: the guards
        // below never drop a node.
        std::int64_t stack[128];
        int top = 0;
        stack[top++] = 0;
        double best = t_max;
        while (top > 0) {
            const Node &n = nodes_[static_cast<std::size_t>(stack[--top])];
            if (!(slab(n.box, o, inv, t_min, best) < best)) continue;
            if (n.count > 0) {
                for (std::int64_t i = n.first; i < n.first + n.count; ++i) {
                    const std::int64_t f = order_[static_cast<std::size_t>(i)];
                    double t, u, v;
                    if (triangle(tris_[static_cast<std::size_t>(f)], o, d, t, u, v) && t > t_min && t < best) {
                        best = t;
                        hit = {t, f, u, v};
                        if (any) return hit;
                    }
                }
                continue;
            }
            const Node &a = nodes_[static_cast<std::size_t>(n.first)], &b = nodes_[static_cast<std::size_t>(n.first + 1)];
            const double ta = slab(a.box, o, inv, t_min, best), tb = slab(b.box, o, inv, t_min, best);
            // push the farther child first so the nearer is visited first
            if (ta <= tb) {
                if (tb < best && top < 128) stack[top++] = n.first + 1;
                if (ta < best && top < 128) stack[top++] = n.first;
            } else {
                if (ta < best && top < 128) stack[top++] = n.first;
                if (tb < best && top < 128) stack[top++] = n.first + 1;
            }
        }
        return hit;
    }

  private:
    struct Node {
        Box box;
        std::int64_t first = 0;  // leaf: first index into order_; inner: index of the left child
        std::int64_t count = 0;  // leaf: number of triangles; inner: 0
    };
    using Tri = std::array<Vec3, 3>;

    // Entry distance of the ray into the box within (t_min, t_max), or +inf.
    static double slab(const Box &b, const Vec3 &o, const Vec3 &inv, double t_min, double t_max) {
        double t0 = t_min, t1 = t_max;
        for (int k = 0; k < 3; ++k) {
            const double lo = (b.lo[k] - o[k]) * inv[k], hi = (b.hi[k] - o[k]) * inv[k];
            const double a = std::min(lo, hi), c = std::max(lo, hi);
            if (!std::isnan(a)) t0 = std::max(t0, a);
            if (!std::isnan(c)) t1 = std::min(t1, c * (1.0 + 4.0 * kEps));
        }
        return t0 <= t1 ? t0 : std::numeric_limits<double>::infinity();
    }

    static bool triangle(const Tri &tr, const Vec3 &o, const Vec3 &d, double &t, double &u, double &v) {
        const Vec3 e1 = tr[1] - tr[0], e2 = tr[2] - tr[0];
        const Vec3 p = cross(d, e2);
        const double det = dot(e1, p);
        if (det == 0.0 || !std::isfinite(det)) return false;
        const double inv = 1.0 / det;
        const Vec3 s = o - tr[0];
        u = dot(s, p) * inv;
        if (u < 0.0 || u > 1.0) return false;
        const Vec3 q = cross(s, e1);
        v = dot(d, q) * inv;
        if (v < 0.0 || u + v > 1.0) return false;
        t = dot(e2, q) * inv;
        return std::isfinite(t);
    }

    Box tri_box(std::int64_t f) const {
        Box b;
        for (const Vec3 &p : tris_[static_cast<std::size_t>(f)]) b.grow(p);
        return b;
    }
    Vec3 centroid(std::int64_t f) const {
        const Tri &t = tris_[static_cast<std::size_t>(f)];
        return (1.0 / 3.0) * (t[0] + t[1] + t[2]);
    }

    void build(std::size_t node, std::int64_t first, std::int64_t count, int depth) {
        Box box, cbox;
        for (std::int64_t i = first; i < first + count; ++i) {
            box.grow(tri_box(order_[static_cast<std::size_t>(i)]));
            cbox.grow(centroid(order_[static_cast<std::size_t>(i)]));
        }
        nodes_[node].box = box;
        constexpr int kLeaf = 4, kBins = 12;
        int axis = -1;
        double split = 0.0, best_cost = static_cast<double>(count) * box.area();
        // past depth 48 only balanced median splits: the tree stays shallower than the traversal stack
        if (count > kLeaf && depth < 48) {
            for (int k = 0; k < 3; ++k) {
                const double lo = cbox.lo[k], hi = cbox.hi[k];
                if (!(hi > lo)) continue;
                Box bins[kBins];
                std::int64_t n[kBins] = {};
                for (std::int64_t i = first; i < first + count; ++i) {
                    const std::int64_t f = order_[static_cast<std::size_t>(i)];
                    int b = static_cast<int>((centroid(f)[k] - lo) / (hi - lo) * kBins);
                    b = std::clamp(b, 0, kBins - 1);
                    ++n[b];
                    bins[b].grow(tri_box(f));
                }
                for (int s = 1; s < kBins; ++s) {
                    Box l, r;
                    std::int64_t nl = 0, nr = 0;
                    for (int b = 0; b < s; ++b) l.grow(bins[b]), nl += n[b];
                    for (int b = s; b < kBins; ++b) r.grow(bins[b]), nr += n[b];
                    if (nl == 0 || nr == 0) continue;
                    const double cost = 0.125 * box.area() + nl * l.area() + nr * r.area();
                    if (cost < best_cost) {
                        best_cost = cost;
                        axis = k;
                        split = lo + (hi - lo) * s / kBins;
                    }
                }
            }
        }
        if (axis < 0) {
            if (count <= (depth < 48 ? 16 : kLeaf) || !(cbox.hi.x > cbox.lo.x || cbox.hi.y > cbox.lo.y || cbox.hi.z > cbox.lo.z)) {
                nodes_[node].first = first;
                nodes_[node].count = count;
                return;
            }
            // no useful SAH split but too many triangles: split at the median of the widest axis
            const Vec3 ext = cbox.hi - cbox.lo;
            axis = ext.x >= ext.y && ext.x >= ext.z ? 0 : (ext.y >= ext.z ? 1 : 2);
            auto mid = order_.begin() + first + count / 2;
            std::nth_element(order_.begin() + first, mid, order_.begin() + first + count,
                             [&](std::int64_t a, std::int64_t b) { return centroid(a)[axis] < centroid(b)[axis]; });
            split = std::numeric_limits<double>::quiet_NaN();
        }
        std::int64_t m;
        if (std::isnan(split)) {
            m = first + count / 2;
        } else {
            auto it = std::partition(order_.begin() + first, order_.begin() + first + count,
                                     [&](std::int64_t f) { return centroid(f)[axis] < split; });
            m = it - order_.begin();
            if (m == first || m == first + count) m = first + count / 2;
        }
        const std::int64_t left = static_cast<std::int64_t>(nodes_.size());
        nodes_.push_back({});
        nodes_.push_back({});
        nodes_[node].first = left;
        nodes_[node].count = 0;
        build(static_cast<std::size_t>(left), first, m - first, depth + 1);
        build(static_cast<std::size_t>(left + 1), m, first + count - m, depth + 1);
    }

    std::vector<Tri> tris_;
    std::vector<std::int64_t> order_;
    std::vector<Node> nodes_;
};

}  // namespace specpoly
