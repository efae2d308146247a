#include "specpoly/render/beams.hpp"

#include <algorithm>
#include <bit>
#include <atomic>
#include <chrono>
#include <deque>
#include <cmath>
#include <limits>

#include "specpoly/geometry/triangle.hpp"
#include "specpoly/math/cone.hpp"
#include "specpoly/math/parallel.hpp"
#include "specpoly/math/taylor.hpp"

namespace specpoly {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// A piece of a triangle: the barycentrics (u, v) of its corners (dyadic: exact) and its depth.
struct Piece {
    double c[3][2];
    int depth;
    // the beams' excess (Outgoing::excess) at the parent and the grandparent piece (refine)
    double parent_excess = kInf, grandparent_excess = kInf;
    // its path from the whole: 1, then two bits per split, the child's index in split (piece_of)
    std::uint64_t code = 1;
};

Piece whole() { return {{{0.0, 0.0}, {1.0, 0.0}, {0.0, 1.0}}, 0}; }

// A split that narrows a piece's beams by less than this factor made no progress (refine).
constexpr double kFutileSplit = 0.8;

// The four children of a piece (corners, edge midpoints).
void split(const Piece &p, Piece (&out)[4]) {
    double m[3][2];
    for (int e = 0; e < 3; ++e)
        for (int k = 0; k < 2; ++k) m[e][k] = 0.5 * (p.c[e][k] + p.c[(e + 1) % 3][k]);
    auto set = [&](Piece &q, const double *a, const double *b, const double *c) {
        for (int k = 0; k < 2; ++k) {
            q.c[0][k] = a[k];
            q.c[1][k] = b[k];
            q.c[2][k] = c[k];
        }
        q.depth = p.depth + 1;
    };
    set(out[0], p.c[0], m[0], m[2]);
    set(out[1], m[0], p.c[1], m[1]);
    set(out[2], m[2], m[1], p.c[2]);
    set(out[3], m[0], m[1], m[2]);
    for (std::uint64_t i = 0; i < 4; ++i) out[i].code = 4 * p.code + i;
}

// The piece with path `code` (Piece::code; depth <= 31).
Piece piece_of(std::uint64_t code) {
    Piece p = whole();
    const int depth = (std::bit_width(code) - 1) / 2;
    for (int d = depth - 1; d >= 0; --d) {
        Piece ch[4];
        split(p, ch);
        p = ch[(code >> (2 * d)) & 3];
    }
    return p;
}

Vec3 position(const BeamTriangle &t, double u, double v) { return (1.0 - u - v) * t.p[0] + u * t.p[1] + v * t.p[2]; }
// The interpolated normal as the solver interpolates it (the scene's vertex normals as given).
Vec3 normal(const BeamTriangle &t, double u, double v) { return (1.0 - u - v) * t.n[0] + u * t.n[1] + v * t.n[2]; }

// A piece's corners and the cone of its normals (interpolated normals are convex combinations
// of the corners', so their cone holds them all).
struct PieceGeometry {
    Vec3 w[3];
    DirCone normals;
};
PieceGeometry geometry(const BeamTriangle &t, const Piece &p) {
    PieceGeometry g;
    Vec3 n[3];
    for (int j = 0; j < 3; ++j) {
        g.w[j] = position(t, p.c[j][0], p.c[j][1]);
        n[j] = normal(t, p.c[j][0], p.c[j][1]);
    }
    g.normals = cone_of_vectors(n, 3);
    return g;
}

// The side of the points v[0..n) of t's plane: +1 (along g), -1, or 0 when they are not all
// clearly on one side. Points within rounding of the plane are skipped, so a piece touching the
// plane along an edge (a neighbour's shared edge) takes the side of its other corners.
int side_of(const BeamTriangle &t, const Vec3 *v, int n) {
    const double size = norm(t.p[1] - t.p[0]) + norm(t.p[2] - t.p[0]);
    int s = 0;
    for (int j = 0; j < n; ++j) {
        const Vec3 r = v[j] - t.p[0];
        const double h = dot(r, t.g), tol = 1e-9 * (norm(r) + size);
        const int sj = h > tol ? 1 : (h < -tol ? -1 : 0);
        if (sj == 0) continue;
        if (s != 0 && sj != s) return 0;
        s = sj;
    }
    return s;
}
// True when every point of v[0..n) lies clearly on the side -s of t's plane.
bool all_against(const BeamTriangle &t, const Vec3 *v, int n, int s) {
    const double size = norm(t.p[1] - t.p[0]) + norm(t.p[2] - t.p[0]);
    for (int j = 0; j < n; ++j) {
        const Vec3 r = v[j] - t.p[0];
        if (!(s * dot(r, t.g) < -1e-9 * (norm(r) + size))) return false;
    }
    return true;
}

// Outgoing cones at a vertex, each with the side of the vertex's plane it must reach (0: any).
// The law a cone was scattered by: reflection, or refraction with index ratio r = eta_i / eta_t
// and the branch sigma (+1: outgoing along the shading normal, -1: against it; 0: both).
struct Law {
    bool reflect = true;
    double r = 1.0;
    int sigma = 0;
};

// A beam's rays as Taylor models over its light-side piece: origin and direction.
struct RayModel {
    Tm o[3], d[3];
};

struct Outgoing {
    // scatter_at adds at most 4 cones (R: 1; T: two index assignments x two branches), and a
    // pair's second vertex continues each of the first's at most 4: 4 x 4 = 16, never more.
    static constexpr int kCapacity = 16;
    DirCone cone[kCapacity];
    int side[kCapacity];
    Law law[kCapacity];
    int from[kCapacity];  // pairs: the light-side cone it continues
    // What the cone was scattered from: the incoming directions and the shading normals at the
    // vertex (the receiver's half-vector test, LightBeams::law_allows).
    DirCone in[kCapacity], normals[kCapacity];
    bool has_ray[kCapacity];
    RayModel ray[kCapacity];
    int n = 0;
    [[nodiscard]] double widest() const {
        double h = 0.0;
        for (int i = 0; i < n; ++i) h = std::max(h, cone[i].half);
        return h;
    }
    // How much wider than its rays a beam is: where its rays have Taylor models, their
    // remainders (the direction's, and the origin's seen from `reach` away: a receiver point
    // is tested against the models, which are exact but for these); elsewhere its cone.
    [[nodiscard]] double excess(double reach) const {
        double h = 0.0;
        for (int i = 0; i < n; ++i) {
            if (!has_ray[i]) {
                h = std::max(h, cone[i].half);
                continue;
            }
            double rd = 0.0, ro = 0.0;
            for (int k = 0; k < 3; ++k) {
                rd = std::max(rd, ray[i].d[k].rad);
                ro = std::max(ro, ray[i].o[k].rad);
            }
            h = std::max(h, std::min(cone[i].half, rd + ro / reach));
        }
        return h;
    }
};

// True when every direction of `in` (propagating towards the vertex) meets every shading normal
// of `normals` from behind, d . n > 0 with a margin: a one-sided conductor reflects none of that
// light (the renderer drops such a path, chain_gather.cpp), so its beams are not built. On a
// closed gold mesh this is half of its light-side triangles, each of which could otherwise pair
// with the body behind it.
bool arrives_behind(const DirCone &in, const DirCone &normals) {
    if (!(in.half < kHalfPi) || !(normals.half < kHalfPi)) return false;
    return angle_between(in.axis, normals.axis) + in.half + normals.half + kResidualAngle + kAngleSlack < kHalfPi;
}

// The law at a vertex of triangle t for incoming directions `in` from its previous neighbour on
// side s_prev of t's plane (0: unknown) and normals `normals`: the cones the outgoing light can
// take, kept where they reach the side the law sends it to (R: the previous neighbour's; T: the
// other; both index assignments when s_prev is unknown).
void scatter_at(const BeamTriangle &t, bool reflect, int s_prev, const DirCone &in, const DirCone &normals, Outgoing &out) {
    auto add = [&](const DirCone &c, int side, const Law &law) {
        if (side != 0 && !cone_reaches_side(c, t.g, side)) return;
        out.cone[out.n] = c;
        out.side[out.n] = side;
        out.law[out.n] = law;
        out.from[out.n] = -1;
        out.in[out.n] = in;
        out.normals[out.n] = normals;
        out.has_ray[out.n] = false;
        ++out.n;
    };
    DirCone sc[2];
    if (reflect) {
        int side = s_prev;
        if (t.one_sided) {
            if (arrives_behind(in, normals)) return;
            // Where every shading normal leans to the front of t's plane, a reflection in front
            // of them keeps both neighbours in front of the plane (behind_one_sided,
            // chain_gather.hpp): no light from behind it, and none sent behind it.
            if (t.front_leaning) {
                if (s_prev < 0) return;
                side = 1;
            }
        }
        if (scatter_cones(in, normals, true, 1.0, 1.0, sc) == 1) add(sc[0], side, Law{});
        return;
    }
    for (int s : {1, -1}) {
        if (s_prev != 0 && s != s_prev) continue;
        const double eta_i = s > 0 ? 1.0 : t.eta, eta_t = s > 0 ? t.eta : 1.0;
        const int n = scatter_cones(in, normals, false, eta_i, eta_t, sc);
        for (int i = 0; i < n; ++i) add(sc[i], -s, Law{false, eta_i / eta_t, n == 2 ? (i == 0 ? 1 : -1) : 0});
    }
}

// The directions from the light box to the points w[0..3).
DirCone from_light(const Vec3 (&corners)[8], int nc, const Vec3 (&w)[3]) {
    Vec3 v[24];
    int n = 0;
    for (int j = 0; j < 3; ++j)
        for (int c = 0; c < nc; ++c) v[n++] = w[j] - corners[c];
    return cone_of_vectors(v, n);
}

// --- the light path through a piece, as Taylor models ---------------------------------------
//
// Over a piece P of triangle a (parameters (s, t) of its own triangle), the path from the light
// is traced in first-order Taylor models (math/taylor.hpp): the point, the scattered direction,
// and for pairs the point on b's plane, b's barycentrics there and the direction leaving b. Their
// ranges overestimate by second order in P's size only: for a lens or a curved mirror the
// directions leaving a small piece are correlated with its positions, which cones of positions
// and normals (scatter_cone.hpp) cannot see. Where the models are undefined (a ray that may run
// parallel to b's plane, a refraction that may be total) the cone bounds stand alone.

template <class T>
struct V3 {
    T x, y, z;
};
template <class T>
V3<T> operator+(const V3<T> &a, const V3<T> &b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
template <class T>
V3<T> operator-(const V3<T> &a, const V3<T> &b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
template <class T>
V3<T> operator*(const T &s, const V3<T> &a) { return {s * a.x, s * a.y, s * a.z}; }
template <class T>
T vdot(const V3<T> &a, const V3<T> &b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
using TV = V3<Tm>;
TV constant(const Vec3 &c) { return {Tm(c.x), Tm(c.y), Tm(c.z)}; }
// A point of the box: its centre, with the half extent as remainder.
TV constant(const Box &b) {
    auto one = [](double lo, double hi) {
        const double m = 0.5 * (lo + hi), h = 0.5 * (hi - lo);
        return Tm(m, 0.0, 0.0, h + 1e-15 * std::fabs(m));
    };
    return {one(b.lo.x, b.hi.x), one(b.lo.y, b.hi.y), one(b.lo.z, b.hi.z)};
}
bool tv_ok(const TV &a) { return a.x.ok() && a.y.ok() && a.z.ok(); }

// The law at a vertex with incoming propagation direction d (unit) and shading normal n.
TV scatter(const TV &d, const TV &n, const Law &law) {
    const TV nh = reciprocal(sqrt(vdot(n, n))) * n;
    const Tm dn = vdot(d, nh);
    if (law.reflect) return d - (2.0 * dn) * nh;
    const TV dt = d - dn * nh;
    const Tm k = Tm(1.0) - (law.r * law.r) * vdot(dt, dt);
    Tm root = sqrt(k);
    if (!root.ok()) {
        // The piece straddles the critical angle: where k < 0 there is no refracted ray (and no
        // path), so only k >= 0 matters, where sqrt(k) lies in [0, sqrt(max k)].
        const Interval kr = range(k);
        if (!kr.ok) return {Tm::undefined(), Tm(), Tm()};
        const double h = 0.5 * std::sqrt(std::max(0.0, kr.hi)) * (1.0 + 1e-15);
        root = Tm(h, 0.0, 0.0, h);
    }
    return Tm(law.r) * dt + (static_cast<double>(law.sigma) * root) * nh;
}

// A light-side piece: position and normal affine in its own (s, t).
struct PieceFrame {
    Vec3 a0, e1, e2, n0, f1, f2;  // a0 + s e1 + t e2, n0 + s f1 + t f2
};
PieceFrame frame_of(const BeamTriangle &a, const Piece &p) {
    PieceFrame f;
    f.a0 = position(a, p.c[0][0], p.c[0][1]);
    f.e1 = position(a, p.c[1][0], p.c[1][1]) - f.a0;
    f.e2 = position(a, p.c[2][0], p.c[2][1]) - f.a0;
    f.n0 = normal(a, p.c[0][0], p.c[0][1]);
    f.f1 = normal(a, p.c[1][0], p.c[1][1]) - f.n0;
    f.f2 = normal(a, p.c[2][0], p.c[2][1]) - f.n0;
    return f;
}

// The path's quantities over the piece.
struct PathEval {
    TV a, w1;   // the point on the piece and the scattered direction there
    TV xb, w2;  // pairs: the point on b and the direction leaving it
    Tm u, v;    // b's barycentrics at xb
};

// An affine function of the piece's (s, t), exactly: value at the centroid, gradient.
TV affine(const Vec3 &o, const Vec3 &e1, const Vec3 &e2) {
    const Vec3 c = o + (1.0 / 3.0) * (e1 + e2);
    const double mag = 1e-15 * (norm(o) + norm(e1) + norm(e2));
    return {Tm(c.x, e1.x, e2.x, mag), Tm(c.y, e1.y, e2.y, mag), Tm(c.z, e1.z, e2.z, mag)};
}

// Traces from the light box through the piece: the point and the scattered direction.
void trace_light(const PieceFrame &f, const Box &light, const Law &law, PathEval &e) {
    e.a = affine(f.a0, f.e1, f.e2);
    const TV n = affine(f.n0, f.f1, f.f2);
    const TV d = e.a - constant(light);
    e.w1 = scatter(reciprocal(sqrt(vdot(d, d))) * d, n, law);
}

// From the scattered ray to triangle b's plane: the point, b's barycentrics there.
void trace_plane(const BeamTriangle &b, const Vec3 &au, const Vec3 &av, PathEval &e) {
    const TV g = constant(b.g), p0 = constant(b.p[0]);
    const Tm t = vdot(p0 - e.a, g) / vdot(e.w1, g);
    e.xb = e.a + t * e.w1;
    const TV r = e.xb - p0;
    e.u = vdot(constant(au), r);
    e.v = vdot(constant(av), r);
}

// The direction leaving b.
void trace_out(const BeamTriangle &b, const Law &law, PathEval &e) {
    const TV nb = constant(b.n[0]) + e.u * constant(b.n[1] - b.n[0]) + e.v * constant(b.n[2] - b.n[0]);
    e.w2 = scatter(e.w1, nb, law);
}

// The cone holding every unit direction of the box of w's ranges (false: the box holds 0, a
// range is undefined, or the cone reaches 90 degrees).
bool cone_of(const TV &w, DirCone &c) {
    const Interval x = range(w.x), y = range(w.y), z = range(w.z);
    if (!x.ok || !y.ok || !z.ok || (x.contains_zero() && y.contains_zero() && z.contains_zero())) return false;
    Vec3 v[8];
    for (int k = 0; k < 8; ++k) v[k] = {(k & 1) ? x.hi : x.lo, (k & 2) ? y.hi : y.lo, (k & 4) ? z.hi : z.lo};
    c = cone_of_vectors(v, 8);
    return c.bounded();
}

RayModel ray_model(const TV &o, const TV &d) {
    return {{o.x, o.y, o.z}, {d.x, d.y, d.z}};
}

// The box of beam origins moved along the cone's directions, clipped to the receiver box R
// (false: the beam misses R). The direction components range over the cone exactly; the ray
// parameter is bounded by the axes along which every direction moves towards R's far side.
bool clip_beam(const Box &q, const DirCone &c, const Box &R, Box &out) {
    if (!(c.half < kHalfPi)) {
        out = R;
        return true;
    }
    double dlo[3], dhi[3], t0 = 0.0, t1 = kInf;
    const double h = c.half + kAngleSlack;
    for (int k = 0; k < 3; ++k) {
        const double phi = std::acos(std::clamp(c.axis[k], -1.0, 1.0));
        dlo[k] = std::cos(std::min(kPi, phi + h)) - 1e-12;
        dhi[k] = std::cos(std::max(0.0, phi - h)) + 1e-12;
        const double qlo = q.lo[k], qhi = q.hi[k], rlo = R.lo[k], rhi = R.hi[k];
        if (dlo[k] > 0.0) {
            if (rhi < qlo) return false;
            t1 = std::min(t1, (rhi - qlo) / dlo[k]);
            if (rlo - qhi > 0.0) t0 = std::max(t0, (rlo - qhi) / dhi[k]);
        } else if (dhi[k] < 0.0) {
            if (rlo > qhi) return false;
            t1 = std::min(t1, (qhi - rlo) / -dhi[k]);
            if (qlo - rhi > 0.0) t0 = std::max(t0, (qlo - rhi) / -dlo[k]);
        }
    }
    if (!(t0 <= t1)) return false;
    auto prod = [](double t, double d) { return d == 0.0 ? 0.0 : t * d; };  // inf * 0 = 0 here
    Vec3 lo, hi;
    for (int k = 0; k < 3; ++k) {
        const double a = std::max(q.lo[k] + std::min(prod(t0, dlo[k]), prod(t1, dlo[k])), R.lo[k]);
        const double b = std::min(q.hi[k] + std::max(prod(t0, dhi[k]), prod(t1, dhi[k])), R.hi[k]);
        if (!(a <= b)) return false;
        (k == 0 ? lo.x : (k == 1 ? lo.y : lo.z)) = a;
        (k == 0 ? hi.x : (k == 1 ? hi.y : hi.z)) = b;
    }
    out.lo = lo;
    out.hi = hi;
    return true;
}

// A BVH over triangle boxes, for the receiver-side triangles a light-side piece can reach.
class TriangleTree {
  public:
    explicit TriangleTree(const std::vector<BeamTriangle> &tris) : tris_(tris) {
        if (tris.empty()) return;
        order_.resize(tris.size());
        for (std::size_t i = 0; i < order_.size(); ++i) order_[i] = static_cast<std::uint32_t>(i);
        nodes_.reserve(2 * tris.size());
        nodes_.push_back({});
        build(0, 0, static_cast<std::uint32_t>(tris.size()), 0);
    }
    // Calls leaf(index) for the triangles of every node `keep(box)` does not exclude.
    template <class Keep, class Leaf>
    void visit(Keep &&keep, Leaf &&leaf) const {
        if (nodes_.empty()) return;
        std::uint32_t stack[64];
        int top = 0;
        stack[top++] = 0;
        while (top > 0) {
            const Node &nd = nodes_[stack[--top]];
            if (!keep(nd.box)) continue;
            if (nd.count > 0) {
                for (std::uint32_t i = nd.first; i < nd.first + nd.count; ++i) leaf(order_[i]);
                continue;
            }
            stack[top++] = nd.first;
            stack[top++] = nd.first + 1;
        }
    }

  private:
    struct Node {
        Box box;
        std::uint32_t first = 0, count = 0;
    };
    void build(std::size_t node, std::uint32_t first, std::uint32_t count, int depth) {
        Box box, cbox;
        for (std::uint32_t i = first; i < first + count; ++i) {
            const BeamTriangle &t = tris_[order_[i]];
            for (const Vec3 &p : t.p) box.grow(p);
            cbox.grow((1.0 / 3.0) * (t.p[0] + t.p[1] + t.p[2]));
        }
        nodes_[node].box = box;
        if (count <= 4 || depth >= 48) {
            nodes_[node].first = first;
            nodes_[node].count = count;
            return;
        }
        const Vec3 e = cbox.hi - cbox.lo;
        const int axis = e.x >= e.y && e.x >= e.z ? 0 : (e.y >= e.z ? 1 : 2);
        const auto mid = order_.begin() + first + count / 2;
        std::nth_element(order_.begin() + first, mid, order_.begin() + first + count, [&](std::uint32_t a, std::uint32_t b) {
            const BeamTriangle &ta = tris_[a], &tb = tris_[b];
            return ta.p[0][axis] + ta.p[1][axis] + ta.p[2][axis] < tb.p[0][axis] + tb.p[1][axis] + tb.p[2][axis];
        });
        const std::uint32_t left = static_cast<std::uint32_t>(nodes_.size());
        nodes_.push_back({});
        nodes_.push_back({});
        nodes_[node].first = left;
        nodes_[node].count = 0;
        build(left, first, count / 2, depth + 1);
        build(left + 1, first + count / 2, count - count / 2, depth + 1);
    }
    const std::vector<BeamTriangle> &tris_;
    std::vector<std::uint32_t> order_;
    std::vector<Node> nodes_;
};

bool boxes_overlap(const Box &a, const Box &b) {
    return a.lo.x <= b.hi.x && b.lo.x <= a.hi.x && a.lo.y <= b.hi.y && b.lo.y <= a.hi.y && a.lo.z <= b.hi.z && b.lo.z <= a.hi.z;
}

void box_corners(const Box &b, Vec3 (&v)[8]) {
    for (int c = 0; c < 8; ++c) v[c] = {(c & 1) ? b.hi.x : b.lo.x, (c & 2) ? b.hi.y : b.lo.y, (c & 4) ? b.hi.z : b.lo.z};
}


// B's barycentrics as affine functions of space that agree with them on B's plane:
// u(x) = au . (x - p0), v(x) = av . (x - p0).
void barycentric_gradients(const BeamTriangle &b, Vec3 &au, Vec3 &av) {
    const Vec3 e1 = b.p[1] - b.p[0], e2 = b.p[2] - b.p[0], n = cross(e1, e2);
    const double n2 = dot(n, n);
    au = (1.0 / n2) * cross(e2, n);
    av = (1.0 / n2) * cross(n, e1);
}

// The range of a . d for unit d in the cone c.
void dot_range(const Vec3 &a, const DirCone &c, double &lo, double &hi) {
    const double la = norm(a);
    if (!(la > 0.0)) {
        lo = hi = 0.0;
        return;
    }
    const double phi = angle_between((1.0 / la) * a, c.axis), h = c.half + kAngleSlack;
    lo = la * std::cos(std::min(kPi, phi + h)) - 1e-12 * la;
    hi = la * std::cos(std::max(0.0, phi - h)) + 1e-12 * la;
}

// [t0, t1] x [lo, hi] for t0, t1 >= 0 (t1 may be infinite).
void scale_range(double t0, double t1, double lo, double hi, double &out_lo, double &out_hi) {
    auto prod = [](double t, double d) { return d == 0.0 ? 0.0 : t * d; };
    out_lo = std::min(prod(t0, lo), prod(t1, lo));
    out_hi = std::max(prod(t0, hi), prod(t1, hi));
}

// The interpolated normal of b at the point x of its plane.
Vec3 normal_at(const BeamTriangle &b, const Vec3 &x) {
    Vec3 au, av;
    barycentric_gradients(b, au, av);
    const double u = dot(au, x - b.p[0]), v = dot(av, x - b.p[0]);
    return normal(b, u, v);
}

// The polygon {(u, v) in [ulo, uhi] x [vlo, vhi] : u + v <= s} (the box clipped by the
// triangle's third edge), as points of b; returns the vertex count (0: empty).
int clip_box_to_triangle(const BeamTriangle &b, double ulo, double uhi, double vlo, double vhi, double sum, Vec3 (&w)[5]) {
    if (!(ulo <= uhi && vlo <= vhi) || ulo + vlo > sum) return 0;
    const double box[4][2] = {{ulo, vlo}, {uhi, vlo}, {uhi, vhi}, {ulo, vhi}};
    double poly[5][2];
    int n = 0;
    for (int i = 0; i < 4; ++i) {
        const double *p = box[i], *q = box[(i + 1) % 4];
        const double fp = p[0] + p[1] - sum, fq = q[0] + q[1] - sum;
        if (fp <= 0.0) {
            poly[n][0] = p[0];
            poly[n][1] = p[1];
            ++n;
        }
        if ((fp < 0.0 && fq > 0.0) || (fp > 0.0 && fq < 0.0)) {
            const double t = fp / (fp - fq);
            poly[n][0] = p[0] + t * (q[0] - p[0]);
            poly[n][1] = p[1] + t * (q[1] - p[1]);
            ++n;
        }
    }
    for (int i = 0; i < n; ++i) w[i] = position(b, poly[i][0], poly[i][1]);
    return n;
}

// Where the rays leaving the points p[0..3) in the directions of cone c can meet triangle b:
// the box of b's barycentrics over those rays (interval arithmetic on the ray parameter
// t = g . (p0 - x) / (g . d) and on u, v = u(x) + t (grad u . d)), intersected with the
// enclosures (mu, mv) of the traced path's barycentrics when they hold, clipped to b grown by a
// rounding margin. Returns the polygon's vertex count (0: the rays miss b).
int footprint(const Vec3 (&p)[3], const DirCone &c, const BeamTriangle &b, Vec3 (&w)[5], const Interval &mu,
              const Interval &mv) {
    constexpr double m = 1e-9;  // beyond the solver's inside tolerance (1e-12)
    double ulo = -m, uhi = 1.0 + m, vlo = -m, vhi = 1.0 + m;
    if (mu.ok && mv.ok) {  // the mean value form of the path's barycentrics on b
        ulo = std::max(ulo, mu.lo - m);
        uhi = std::min(uhi, mu.hi + m);
        vlo = std::max(vlo, mv.lo - m);
        vhi = std::min(vhi, mv.hi + m);
    }
    if (c.half < kHalfPi) {
        double dlo, dhi;
        dot_range(b.g, c, dlo, dhi);
        if (dlo > 0.0 || dhi < 0.0) {
            // the ray parameter to b's plane, forwards only
            const double sgn = dlo > 0.0 ? 1.0 : -1.0;
            const double glo = sgn > 0.0 ? dlo : -dhi, ghi = sgn > 0.0 ? dhi : -dlo;  // sgn g . d in [glo, ghi], > 0
            double nlo = kInf, nhi = -kInf;
            for (const Vec3 &x : p) {
                const double num = sgn * dot(b.g, b.p[0] - x);
                nlo = std::min(nlo, num);
                nhi = std::max(nhi, num);
            }
            if (nhi < 0.0) return 0;  // b's plane is behind every ray
            const double t0 = std::max(0.0, nlo >= 0.0 ? nlo / ghi : nlo / glo), t1 = nhi / glo;
            Vec3 au, av;
            barycentric_gradients(b, au, av);
            double pulo = kInf, puhi = -kInf, pvlo = kInf, pvhi = -kInf;
            for (const Vec3 &x : p) {
                const double u = dot(au, x - b.p[0]), v = dot(av, x - b.p[0]);
                pulo = std::min(pulo, u);
                puhi = std::max(puhi, u);
                pvlo = std::min(pvlo, v);
                pvhi = std::max(pvhi, v);
            }
            double slo, shi, ulo2, uhi2, vlo2, vhi2;
            dot_range(au, c, slo, shi);
            scale_range(t0, t1, slo, shi, ulo2, uhi2);
            dot_range(av, c, slo, shi);
            scale_range(t0, t1, slo, shi, vlo2, vhi2);
            const double tol = 1e-12 * (1.0 + std::fabs(pulo) + std::fabs(puhi) + std::fabs(pvlo) + std::fabs(pvhi));
            ulo = std::max(ulo, pulo + ulo2 - tol);
            uhi = std::min(uhi, puhi + uhi2 + tol);
            vlo = std::max(vlo, pvlo + vlo2 - tol);
            vhi = std::min(vhi, pvhi + vhi2 + tol);
        }
    }
    return clip_box_to_triangle(b, ulo, uhi, vlo, vhi, 1.0 + m, w);
}

}  // namespace

// What the build of one light-side candidate produces before the tree: a beam and its box.
struct BeamRecord {
    Vec3 q[5];
    int nq;
    bool has_ray;
    RayModel ray;
    DirCone cone;
    DirCone in, normals;
    double ratio;
    int side;
    std::int64_t f0, f1;
    const BeamTriangle *b;
    UvBox origin_uv;     // the box of B's barycentrics over its origin (for one vertex: its piece's)
    std::uint64_t piece;  // its light-side piece (Piece::code)
    Box reach;  // where it meets the receivers' boxes (padded)
};

namespace {

// Where the beam of record r meets the receivers' boxes, padded for rounding; false when it
// meets none (the record is then dropped).
bool reach_receivers(BeamRecord &r, const std::vector<Box> &receivers) {
    Box qb;
    for (int j = 0; j < r.nq; ++j) qb.grow(r.q[j]);
    Box reach;
    bool hit = false;
    for (const Box &R : receivers) {
        Box cl;
        if (clip_beam(qb, r.cone, R, cl)) {
            reach.grow(cl);
            hit = true;
        }
    }
    if (!hit) return false;
    const Vec3 e = reach.hi - reach.lo;
    const double pad = 1e-9 * (std::fabs(e.x) + std::fabs(e.y) + std::fabs(e.z)) + 1e-12 * (norm(reach.lo) + norm(reach.hi));
    reach.lo -= Vec3{pad, pad, pad};
    reach.hi += Vec3{pad, pad, pad};
    r.reach = reach;
    return true;
}

// The light-side work for one chain: shared read-only state of the build.
struct Builder {
    const char *chain;
    int k;
    const std::vector<BeamTriangle> &near, &far;
    Vec3 light_corners[8];
    int light_count;
    Box light;
    const std::vector<Box> &receivers;
    const BeamConfig &cfg;
    const TriangleTree *near_tree;
    const Medium *light_media;

    // The light's side of t's plane (0: the light box straddles it).
    int light_side(const BeamTriangle &t) const { return side_of(t, light_corners, light_count); }

    // Whether light from the light box may reach triangle t from side s_light of its plane
    // without crossing t's body elsewhere (closed_bodies.hpp): from the side of its own medium.
    bool light_reaches(const BeamTriangle &t, int s_light) const {
        if (t.body < 0 || !light_media || s_light == 0) return true;
        const Medium m = light_media[t.body];
        return m == Medium::unknown || (s_light < 0) == (m == Medium::inside);
    }

    // The angle the light box subtends from triangle t (0 for a point light), roughly: its
    // diagonal over its distance.
    double light_extent(const BeamTriangle &t) const {
        const Vec3 c = (1.0 / 3.0) * (t.p[0] + t.p[1] + t.p[2]);
        const double d = norm(0.5 * (light.lo + light.hi) - c), e = norm(light.hi - light.lo);
        return d > e ? e / (d - 0.5 * e) : kPi;
    }

    // The farthest a receiver can be from triangle t (its centroid to the receiver boxes'
    // corners): how far a beam's origin error spreads, relative to its direction error.
    double reach(const BeamTriangle &t) const {
        const Vec3 c = (1.0 / 3.0) * (t.p[0] + t.p[1] + t.p[2]);
        double r = 0.0;
        for (const Box &b : receivers) {
            Vec3 v[8];
            box_corners(b, v);
            for (const Vec3 &q : v) r = std::max(r, norm(q - c));
        }
        return std::max(r, 1e-300);
    }

    // The outgoing cones at a light-side piece p of triangle a (whose light side is s_light).
    void at_light(const BeamTriangle &a, bool reflect, int s_light, const PieceGeometry &g, Outgoing &out) const {
        out.n = 0;
        scatter_at(a, reflect, s_light, from_light(light_corners, light_count, g.w), g.normals, out);
    }

    // Narrows the light-side cones of piece p of a by the mean value form of the scattered
    // direction, and drops those that then miss their side.
    void tighten_at_light(const BeamTriangle &a, const Piece &p, Outgoing &o) const {
        const PieceFrame f = frame_of(a, p);
        int kept = 0;
        for (int i = 0; i < o.n; ++i) {
            if (o.law[i].reflect || o.law[i].sigma != 0) {
                PathEval e;
                trace_light(f, light, o.law[i], e);
                DirCone c;
                if (tv_ok(e.w1) && cone_of(e.w1, c) && c.half < o.cone[i].half) {
                    if (o.side[i] != 0 && !cone_reaches_side(c, a.g, o.side[i])) continue;
                    o.cone[i] = c;
                }
                if (tv_ok(e.a) && tv_ok(e.w1)) {
                    o.has_ray[i] = true;
                    o.ray[i] = ray_model(e.a, e.w1);
                }
            }
            o.cone[kept] = o.cone[i];
            o.side[kept] = o.side[i];
            o.law[kept] = o.law[i];
            o.from[kept] = o.from[i];
            o.in[kept] = o.in[i];
            o.normals[kept] = o.normals[i];
            o.has_ray[kept] = o.has_ray[i];
            o.ray[kept] = o.ray[i];
            ++kept;
        }
        o.n = kept;
    }

    // Emits one beam per outgoing cone of the receiver-side region with corners w[0..nw).
    // p: the light-side piece.
    void emit(const Piece &p, const Vec3 *w, int nw, const Outgoing &o, const BeamTriangle &b, std::int64_t f1,
              std::vector<BeamRecord> &out, std::uint64_t &unbounded) const {
        // The box of b's barycentrics over the origin (for the solver: UvBox), from its corners,
        // padded by 1e-9 for their rounding and because an admissible vertex may lie the inside
        // tolerance (1e-12) beyond its triangle.
        constexpr double pad = 1e-9;
        Vec3 au, av;
        barycentric_gradients(b, au, av);
        UvBox origin{kInf, -kInf, kInf, -kInf};
        for (int j = 0; j < nw; ++j) {
            const double u = dot(au, w[j] - b.p[0]), v = dot(av, w[j] - b.p[0]);
            origin.grow(UvBox{u, u, v, v});
        }
        origin = UvBox{origin.u_lo - pad, origin.u_hi + pad, origin.v_lo - pad, origin.v_hi + pad};
        for (int i = 0; i < o.n; ++i) {
            BeamRecord r;
            for (int j = 0; j < nw; ++j) r.q[j] = w[j];
            r.nq = nw;
            r.cone = o.cone[i];
            r.in = o.in[i];
            r.normals = o.normals[i];
            r.ratio = o.law[i].reflect ? 1.0 : o.law[i].r;
            r.side = o.side[i];
            r.has_ray = o.has_ray[i];
            r.ray = o.ray[i];
            r.f0 = b.face;
            r.f1 = f1;
            r.b = &b;
            r.origin_uv = origin;
            r.piece = p.code;
            if (!(r.cone.half < kHalfPi)) ++unbounded;
            out.push_back(r);
        }
    }

    // The refinement of a light-side triangle's pieces, breadth first (when the budget binds, the
    // pieces emitted are of nearly one depth). examine(p, o, origin) fills the outgoing cones of
    // piece p and the corners of the beams' origin, returning their count (0: nothing leaves p
    // towards the receiver side); the beams are emitted once their excess (seen from `reach`) is
    // within the target, or at the depth limit, or past the budget.
    template <class Examine>
    void refine(double reach, const BeamTriangle &lit, const BeamTriangle &b, std::int64_t f1, Examine &&examine,
                std::vector<BeamRecord> &out, BeamStats &st) const {
        // No beam is narrower than the light's own angular size: refining below it only splits
        // the light's spread into more beams.
        const double target = std::max(cfg.target_half, light_extent(lit));
        std::deque<Piece> queue{whole()};
        std::uint64_t pieces = 0;
        bool any = false, hit_budget = false;
        while (!queue.empty()) {
            const Piece p = queue.front();
            queue.pop_front();
            ++pieces;
            Outgoing o;
            Vec3 origin[5];
            const int n = examine(p, o, origin);
            if (n == 0 || o.n == 0) continue;
            const bool budget = pieces + queue.size() < static_cast<std::uint64_t>(cfg.max_pieces);
            const double ex = o.excess(reach);
            const bool wide = ex > target && p.depth < cfg.max_depth;
            // An area light's spread, magnified by the chain (a concave mirror, two curved
            // facets), is a floor refinement cannot go below: where two splits in a row each
            // narrowed the beams by less than kFutileSplit, the piece is emitted as it stands.
            // Spot as gold under a sphere light of radius 0.03 (RR, 4x4 film): 5,436 of 26,207
            // pairs ran to max_pieces without this, 4.2M beams built in 56 s; with it 643k beams
            // in 8 s, 794 candidates per point instead of 208 but the same solving time (0.58 s
            // against 0.48: the extra candidates end at the solver's exclusion tests). Factors
            // 0.9 and 0.95: 1.3M and 2.0M beams, 17 and 20 s.
            const bool futile = light_count > 1 && ex > kFutileSplit * p.parent_excess &&
                                p.parent_excess > kFutileSplit * p.grandparent_excess;
            if (wide && budget && !futile) {
                Piece ch[4];
                split(p, ch);
                for (Piece &c : ch) {
                    c.parent_excess = ex;
                    c.grandparent_excess = p.parent_excess;
                    queue.push_back(c);
                }
                continue;
            }
            hit_budget = hit_budget || (wide && !futile);
            emit(p, origin, n, o, b, f1, out, st.unbounded);
            any = true;
        }
        st.pieces += pieces;
        st.candidates += any ? 1 : 0;
        st.budget_hits += hit_budget ? 1 : 0;
    }

    // One vertex: the pieces of triangle a and their beams.
    void single(const BeamTriangle &a, std::vector<BeamRecord> &out, BeamStats &st) const {
        const bool reflect = chain[0] == 'R';
        const int s_light = light_side(a);
        if (!light_reaches(a, s_light)) return;
        refine(
            reach(a), a, a, -1,
            [&](const Piece &p, Outgoing &o, Vec3 (&origin)[5]) {
                const PieceGeometry g = geometry(a, p);
                at_light(a, reflect, s_light, g, o);
                tighten_at_light(a, p, o);
                for (int j = 0; j < 3; ++j) origin[j] = g.w[j];
                return 3;
            },
            out, st);
    }

    // Two vertices: the pair (a next to the light, b next to the receiver), refined by pieces of
    // a; each piece's beam leaves its footprint on b.
    void pair(const BeamTriangle &a, const BeamTriangle &b, std::vector<BeamRecord> &out, BeamStats &st) const {
        const bool ra = chain[1] == 'R', rb = chain[0] == 'R';
        const int s_light = light_side(a);
        const double reach_b = reach(b);
        Vec3 au, av;
        barycentric_gradients(b, au, av);
        auto examine = [&](const Piece &p, Outgoing &ob, Vec3 (&region)[5]) {
            const PieceGeometry gp = geometry(a, p);
            const PieceFrame fr = frame_of(a, p);
            Outgoing oa;
            at_light(a, ra, s_light, gp, oa);
            double ulo = kInf, uhi = -kInf, vlo = kInf, vhi = -kInf;  // the union of the footprints
            for (int i = 0; i < oa.n; ++i) {
                // the mean value form of the path through p, where the law is one branch
                const bool traced = oa.law[i].reflect || oa.law[i].sigma != 0;
                PathEval e;
                bool tm = false;
                if (traced) {
                    trace_light(fr, light, oa.law[i], e);
                    DirCone c;
                    if (tv_ok(e.w1) && cone_of(e.w1, c) && c.half < oa.cone[i].half) {
                        if (oa.side[i] != 0 && !cone_reaches_side(c, a.g, oa.side[i])) continue;
                        oa.cone[i] = c;
                    }
                    if (tv_ok(e.w1)) {
                        trace_plane(b, au, av, e);
                        tm = e.u.ok() && e.v.ok();
                    }
                }
                Vec3 w[5];
                int nw = 0;
                if (tm) {
                    nw = footprint(gp.w, oa.cone[i], b, w, range(e.u), range(e.v));
                } else {
                    nw = footprint(gp.w, oa.cone[i], b, w, Interval::whole(), Interval::whole());
                }
                if (nw == 0) continue;
                // the footprint must reach the side of a's plane this cone sends light to
                if (oa.side[i] != 0 && all_against(a, w, nw, oa.side[i])) continue;
                // the chords from p to the footprint: their cone, or for touching pieces their
                // positive hull, must meet the scattered directions
                Vec3 d[15];
                int nd = 0;
                bool touch = false;
                for (int j = 0; j < 3; ++j)
                    for (int l = 0; l < nw; ++l) {
                        const Vec3 dv = w[l] - gp.w[j];
                        if (dv.x == 0.0 && dv.y == 0.0 && dv.z == 0.0) {
                            touch = true;
                            continue;
                        }
                        d[nd++] = dv;
                    }
                const DirCone chords = touch ? DirCone{} : cone_of_vectors(d, nd);
                const DirCone &c = oa.cone[i];
                DirCone in = c;
                if (chords.bounded()) {
                    if (!cones_meet(c, chords)) continue;
                    if (chords.half < in.half) in = chords;
                } else if (c.half < kHalfPi && nd > 0) {
                    if (positive_hull_max_cos(d, nd, c.axis) < std::cos(c.half + kAngleSlack)) continue;
                }
                Vec3 nw3[5];
                for (int l = 0; l < nw; ++l) nw3[l] = normal_at(b, w[l]);
                const DirCone normals = cone_of_vectors(nw3, nw);
                const int sb = side_of(b, gp.w, 3);
                // between two triangles of one body the light stays in one medium (closed_bodies.hpp)
                if (light_media && a.body >= 0 && a.body == b.body && oa.side[i] != 0 && sb != 0 && (oa.side[i] < 0) != (sb < 0))
                    continue;
                Outgoing o;
                scatter_at(b, rb, sb, in, normals, o);
                int kept = 0;
                for (int j = 0; j < o.n; ++j) {
                    bool has_ray = false;
                    RayModel ray{};
                    if (tm && (o.law[j].reflect || o.law[j].sigma != 0)) {
                        PathEval e2 = e;
                        trace_out(b, o.law[j], e2);
                        DirCone cc;
                        if (tv_ok(e2.w2) && cone_of(e2.w2, cc) && cc.half < o.cone[j].half) {
                            if (o.side[j] != 0 && !cone_reaches_side(cc, b.g, o.side[j])) continue;
                            o.cone[j] = cc;
                        }
                        if (tv_ok(e2.xb) && tv_ok(e2.w2)) {
                            has_ray = true;
                            ray = ray_model(e2.xb, e2.w2);
                        }
                    }
                    ob.cone[ob.n] = o.cone[j];  // at most 4 here (4 at a times 4 at b: the capacity)
                    ob.side[ob.n] = o.side[j];
                    ob.law[ob.n] = o.law[j];
                    ob.from[ob.n] = i;
                    ob.in[ob.n] = o.in[j];
                    ob.normals[ob.n] = o.normals[j];
                    ob.has_ray[ob.n] = has_ray;
                    ob.ray[ob.n] = ray;
                    ++ob.n;
                    ++kept;
                }
                if (kept == 0) continue;
                for (int l = 0; l < nw; ++l) {
                    const double u = dot(au, w[l] - b.p[0]), v = dot(av, w[l] - b.p[0]);
                    ulo = std::min(ulo, u);
                    uhi = std::max(uhi, u);
                    vlo = std::min(vlo, v);
                    vhi = std::max(vhi, v);
                }
            }
            if (ob.n == 0) return 0;
            // the beams' origin: the box of the footprints' barycentrics, clipped to b
            const double tol = 1e-12 * (1.0 + std::fabs(ulo) + std::fabs(uhi) + std::fabs(vlo) + std::fabs(vhi));
            return clip_box_to_triangle(b, ulo - tol, uhi + tol, vlo - tol, vhi + tol, 1.0 + 1e-9 + tol, region);
        };
        refine(reach_b, a, b, a.face, examine, out, st);
    }

    // Two vertices: every receiver-side triangle the light leaving a (whole) can reach.
    void pairs_of(const BeamTriangle &a, std::vector<BeamRecord> &out, BeamStats &st) const {
        const int s_light = light_side(a);
        if (!light_reaches(a, s_light)) return;
        const PieceGeometry g = geometry(a, whole());
        Outgoing o;
        at_light(a, chain[1] == 'R', s_light, g, o);
        if (o.n == 0) return;
        Box abox;
        for (const Vec3 &p : a.p) abox.grow(p);
        auto keep = [&](const Box &nb) {
            if (boxes_overlap(abox, nb)) return true;
            Vec3 c[8];
            box_corners(nb, c);
            Box diff;
            diff.lo = nb.lo - abox.hi;
            diff.hi = nb.hi - abox.lo;
            Vec3 v[8];
            box_corners(diff, v);
            const DirCone dc = cone_of_vectors(v, 8);
            for (int i = 0; i < o.n; ++i) {
                if (o.side[i] != 0 && all_against(a, c, 8, o.side[i])) continue;
                if (!dc.bounded() || cones_meet(o.cone[i], dc)) return true;
            }
            return false;
        };
        near_tree->visit(keep, [&](std::uint32_t j) {
            const BeamTriangle &b = near[j];
            if (b.face != a.face && !one_plane(a.p, b.p)) pair(a, b, out, st);  // see RenderContext::one_plane
        });
    }
};

}  // namespace

LightBeams::LightBeams(const char *chain, int k, const std::vector<BeamTriangle> &near, const std::vector<BeamTriangle> &far,
                       const Box &light, const std::vector<Box> &receivers, const BeamConfig &cfg, int threads,
                       const std::atomic<bool> *cancel, std::size_t max_bytes, const Medium *light_media) {
    const auto t0 = std::chrono::steady_clock::now();
    const TriangleTree tree(near);
    planes_.reserve(near.size());
    for (const BeamTriangle &t : near) {
        Plane pl{t.p[0], t.g, 1e-9 * (norm(t.p[1] - t.p[0]) + norm(t.p[2] - t.p[0])), {}, {}};
        barycentric_gradients(t, pl.au, pl.av);
        planes_.push_back(pl);
    }
    Builder bd{chain, k, near, far, {}, 0, light, receivers, cfg, &tree, light_media};
    const bool point = light.lo.x == light.hi.x && light.lo.y == light.hi.y && light.lo.z == light.hi.z;
    if (point) {
        bd.light_corners[0] = light.lo;
        bd.light_count = 1;
    } else {
        box_corners(light, bd.light_corners);
        bd.light_count = 8;
    }
    const std::vector<BeamTriangle> &lit = k == 1 ? near : far;  // the triangles next to the light
    // Fixed chunks of light-side triangles, taken by the threads in any order and concatenated
    // in chunk order: the beams do not depend on the thread count.
    constexpr std::size_t kChunk = 32;
    const std::size_t chunks = (lit.size() + kChunk - 1) / kChunk;
    std::vector<std::vector<BeamRecord>> parts(chunks);
    std::vector<BeamStats> per(chunks);
    // Memory: each record at the build's peak is itself, then its beam and box, the beam's copy
    // in tree order, and its share of the tree (a bound: records that reach no receiver are
    // dropped). The count does not depend on the order the chunks run in, so whether a build
    // passes max_bytes does not depend on the thread count.
    constexpr std::size_t kPeakBytes =
        sizeof(BeamRecord) + 2 * sizeof(Beam) + sizeof(Cone) + sizeof(Law) + sizeof(Box) + sizeof(std::uint32_t) + sizeof(Node);
    const std::size_t fixed = near.size() * sizeof(Plane);
    std::atomic<std::size_t> held{fixed};
    std::atomic<bool> stop{false};
    const std::size_t limit = max_bytes;
    parallel_for(
        static_cast<std::int64_t>(chunks), threads,
        [&](std::int64_t ci) {
            const auto c = static_cast<std::size_t>(ci);
            for (std::size_t i = c * kChunk; i < std::min(lit.size(), (c + 1) * kChunk); ++i) {
                if ((cancel && cancel->load(std::memory_order_relaxed)) || stop.load(std::memory_order_relaxed)) return;
                const std::size_t before = parts[c].size();
                if (k == 1)
                    bd.single(lit[i], parts[c], per[c]);
                else
                    bd.pairs_of(lit[i], parts[c], per[c]);
                // the records that reach no receiver go at once
                std::vector<BeamRecord> &out = parts[c];
                std::size_t kept = before;
                for (std::size_t j = before; j < out.size(); ++j)
                    if (reach_receivers(out[j], receivers)) out[kept++] = out[j];
                out.resize(kept);
                const std::size_t added = (kept - before) * kPeakBytes;
                if (held.fetch_add(added, std::memory_order_relaxed) + added > limit) {
                    stop.store(true, std::memory_order_relaxed);
                    return;
                }
            }
        },
        cancel);
    if ((cancel && cancel->load(std::memory_order_relaxed)) || stop.load()) {
        complete_ = false;
        exceeded_ = stop.load();
        return;
    }
    // the beams that reach a receiver, with their boxes
    std::vector<Beam> beams;
    std::vector<Box> boxes;
    for (std::size_t c = 0; c < chunks; ++c) {
        stats_.candidates += per[c].candidates;
        stats_.pieces += per[c].pieces;
        stats_.budget_hits += per[c].budget_hits;
        stats_.unbounded += per[c].unbounded;
        for (const BeamRecord &r : parts[c]) {
            Box qb;
            for (int j = 0; j < r.nq; ++j) qb.grow(r.q[j]);
            Beam b;
            b.centre = 0.5 * (qb.lo + qb.hi);
            b.radius = 0.0;
            for (int j = 0; j < r.nq; ++j) b.radius = std::max(b.radius, norm(r.q[j] - b.centre));
            b.radius = b.radius * (1.0 + 1e-12) + 1e-15 * norm(b.centre);
            b.axis = r.cone.axis;
            b.half = r.cone.half + kAngleSlack;
            b.cos_half = std::cos(std::min(b.half, kPi));
            b.sin_half = std::sin(std::min(b.half, kPi));
            b.plane = static_cast<std::uint32_t>(r.b - near.data());
            b.f0 = r.f0;
            b.f1 = r.f1;
            b.side = r.side;
            const double normal_half = r.normals.half + kResidualAngle + kAngleSlack;
            b.law_ok = r.in.half < kHalfPi && normal_half < kHalfPi;
            b.in_axis = r.in.axis;
            b.in_chord = 2.0 * std::sin(0.5 * std::min(r.in.half, kPi)) * (1.0 + 1e-12);
            b.normal_axis = r.normals.axis;
            b.normal_cos = std::cos(std::min(normal_half, kHalfPi));
            b.normal_sin = std::sin(std::min(normal_half, kHalfPi));
            b.ratio = r.ratio;
            b.has_ray = r.has_ray;
            b.origin_uv = uv_record(r.origin_uv);
            b.piece = r.piece;
            for (int k = 0; k < 3; ++k) {
                b.o[k] = r.ray.o[k];
                b.d[k] = r.ray.d[k];
            }
            beams.push_back(b);
            boxes.push_back(r.reach);
        }
        parts[c].clear();
        parts[c].shrink_to_fit();
    }
    stats_.beams = beams.size();
    build_tree(beams, boxes);
    stats_.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void LightBeams::build_tree(std::vector<Beam> &beams, std::vector<Box> &boxes) {
    beams_.clear();
    cones_.clear();
    nodes_.clear();
    if (beams.empty()) return;
    std::vector<std::uint32_t> order(beams.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<std::uint32_t>(i);
    nodes_.reserve(2 * beams.size() / 3 + 1);
    nodes_.push_back({});
    struct Task {
        std::uint32_t node, first, count;
        int depth;
    };
    std::vector<Task> tasks{{0, 0, static_cast<std::uint32_t>(beams.size()), 0}};
    auto centre = [&](std::uint32_t i, int axis) { return boxes[i].lo[axis] + boxes[i].hi[axis]; };
    while (!tasks.empty()) {
        const Task t = tasks.back();
        tasks.pop_back();
        Box box, cbox;
        for (std::uint32_t i = t.first; i < t.first + t.count; ++i) {
            box.grow(boxes[order[i]]);
            cbox.grow(0.5 * (boxes[order[i]].lo + boxes[order[i]].hi));
        }
        nodes_[t.node].set_box(box);
        if (t.count <= 4 || t.depth >= 48) {
            nodes_[t.node].first = t.first;
            nodes_[t.node].count = t.count;
            continue;
        }
        const Vec3 e = cbox.hi - cbox.lo;
        const int axis = e.x >= e.y && e.x >= e.z ? 0 : (e.y >= e.z ? 1 : 2);
        const auto mid = order.begin() + t.first + t.count / 2;
        std::nth_element(order.begin() + t.first, mid, order.begin() + t.first + t.count,
                         [&](std::uint32_t a, std::uint32_t b) { return centre(a, axis) < centre(b, axis) || (centre(a, axis) == centre(b, axis) && a < b); });
        const std::uint32_t left = static_cast<std::uint32_t>(nodes_.size());
        nodes_.push_back({});
        nodes_.push_back({});
        nodes_[t.node].first = left;
        nodes_[t.node].count = 0;
        tasks.push_back({left, t.first, t.count / 2, t.depth + 1});
        tasks.push_back({left + 1, t.first + t.count / 2, t.count - t.count / 2, t.depth + 1});
    }
    beams_.reserve(beams.size());
    for (std::uint32_t i : order) beams_.push_back(beams[i]);
    cones_.reserve(beams_.size());
    laws_.clear();
    laws_.reserve(beams_.size());
    for (const Beam &b : beams_) {
        cones_.push_back(cone_record(b, planes_[b.plane]));
        laws_.push_back(law_record(b));
    }
}

namespace {
// x in single precision, rounded down (float_up: up).
float float_down(double x) {
    const float f = static_cast<float>(x);
    return static_cast<double>(f) > x ? std::nextafter(f, -std::numeric_limits<float>::infinity()) : f;
}
float float_up(double x) {
    const float f = static_cast<float>(x);
    return static_cast<double>(f) < x ? std::nextafter(f, std::numeric_limits<float>::infinity()) : f;
}
}  // namespace

LightBeams::UvRecord LightBeams::uv_record(const UvBox &b) {
    return {float_down(b.u_lo), float_up(b.u_hi), float_down(b.v_lo), float_up(b.v_hi)};
}

void LightBeams::Node::set_box(const Box &b) {
    for (int k = 0; k < 3; ++k) {
        lo[k] = float_down(b.lo[k]);
        hi[k] = float_up(b.hi[k]);
    }
}

LightBeams::Law LightBeams::law_record(const Beam &b) {
    Law l{};
    // The test holds for any incoming chord bound about any axis point and any normal cone that
    // holds the normals: with the axis rounded (by up to 2^-24 sqrt(3) = 1.1e-7) the chord
    // grows by that, and with the ratio rounded up (r' >= r) h = r d - w lies within
    // r' |d - c'| + (r' - r) + |w - e| of r' c' - e, the (r' - r) < 1.2e-7 r' within the 1e-6
    // added to the chord; the normals' axis rounded is within 1.1e-7 of its own, inside the
    // 1e-6 added to their half-angle (law_allows normalises it).
    const double normal_half = std::acos(std::clamp(b.normal_cos, -1.0, 1.0)) + 1e-6;
    if (!b.law_ok || !(normal_half < kHalfPi)) {
        l.in_chord = -1.0f;
        return l;
    }
    for (int k = 0; k < 3; ++k) {
        l.in_axis[k] = static_cast<float>(b.in_axis[k]);
        l.normal_axis[k] = static_cast<float>(b.normal_axis[k]);
    }
    l.ratio = float_up(b.ratio);
    l.in_chord = float_up((b.in_chord + 1.2e-6) * (1.0 + 1e-6));
    l.normal_cos = float_down(std::cos(normal_half));
    l.normal_sin = float_up(std::sin(normal_half));
    if (!std::isfinite(l.in_chord) || !std::isfinite(l.ratio)) l.in_chord = -1.0f;
    return l;
}

LightBeams::Cone LightBeams::cone_record(const Beam &b, const Plane &plane) {
    Cone c{};
    double moved = 0.0, gp = 0.0;  // how far rounding moves the centre (squared); |p . g|
    for (int k = 0; k < 3; ++k) {
        c.centre[k] = static_cast<float>(b.centre[k]);
        const double e = static_cast<double>(c.centre[k]) - b.centre[k];
        moved += e * e;
        c.axis[k] = static_cast<float>(b.axis[k]);
        c.g[k] = static_cast<float>(plane.g[k]);
        gp += std::fabs(plane.p[k] * plane.g[k]);
    }
    // the rounded axis, normalised, lies within 2^-24 sqrt(3) (3e-8) of the axis: 1e-6 covers it
    const double wide = b.half + 1e-6;
    c.radius = float_up((b.radius + std::sqrt(moved)) * (1.0 + 1e-12));
    c.cos_half = b.half < kHalfPi && wide < kPi ? float_down(std::cos(wide)) : -2.0f;
    if (!std::isfinite(c.radius) || !std::isfinite(c.centre[0]) || !std::isfinite(c.centre[1]) || !std::isfinite(c.centre[2]))
        c.cos_half = -2.0f;  // beyond single precision: no test
    // contains' side test is dot(x - p, g) against 1e-9 |x - p| + tol. With g rounded to g'
    // (|g_k' - g_k| <= 2^-24) and o = float(p . g), x . g' - o differs from dot(x - p, g) by at
    // most 2^-24 |x|_1 + |o - p . g| + roundings, and 1e-9 |x - p| <= 1e-9 (|x|_1 + |p|_1). So
    // the record's test, against side_tol + 2e-7 |x|_1 (cone_allows), rejects only what
    // contains rejects.
    const double o = dot(plane.p, plane.g);
    c.offset = static_cast<float>(o);
    const double off_err = std::fabs(static_cast<double>(c.offset) - o) + 1e-15 * gp;
    c.side_tol = float_up((plane.tol + 2e-7 * (std::fabs(plane.p.x) + std::fabs(plane.p.y) + std::fabs(plane.p.z)) + off_err) *
                          (1.0 + 1e-6));
    c.side = std::isfinite(c.side_tol) && std::isfinite(c.offset) ? static_cast<float>(b.side) : 0.0f;
    return c;
}

// The law at the beam's receiver-side vertex in half-vector form. A path through the beam arrives
// along a unit direction d within the incoming cone (axis c_in), leaves towards x along a unit
// w within the angle of cosine cos_x of e (the directions from the origin's ball to x), and h = r d - w
// (r = eta_i / eta_t, 1 for a reflection) is parallel to a shading normal of the cone (axis m).
// h lies within rho = r |d - c_in| + |w - e| of H = r c_in - e, so where |H| > rho its line is
// within asin(rho / |H|) of H's, and the path is impossible when H's line is farther than that
// plus the normals' half-angle from m's. The outgoing cone bounds the same law through the map
// d, n -> w, whose stretch grows without bound near the critical angle (cones wider than 90
// degrees, which bound nothing); in h the law is linear in w, so this test stays tight there.
bool LightBeams::law_allows(const Beam &b, const Vec3 &e, double cos_x) {
    if (!b.law_ok) return true;
    return law_test(b.ratio, b.in_chord, b.in_axis, b.normal_axis, 1.0, b.normal_cos, b.normal_sin, e, cos_x);
}

bool LightBeams::law_test(double ratio, double in_chord, const Vec3 &in_axis, const Vec3 &normal_axis, double n_len,
                          double normal_cos, double normal_sin, const Vec3 &e, double cos_x) {
    const double w_chord = std::sqrt(std::max(0.0, 2.0 * (1.0 - cos_x))) + 1e-15;
    const double rho = ratio * in_chord + w_chord;
    const Vec3 H = ratio * in_axis - e;
    const double lh = norm(H);
    if (!(lh > rho * (1.0 + 1e-12) + 1e-15)) return true;
    // line <= asin(q) + a (a: the normals' half-angle with its slacks) in cosines, without
    // trigonometry per test: cos(asin(q) + a) = sqrt(1 - q^2) cos a - q sin a, and where that is
    // at most 0 every line is allowed
    const double q = std::min(1.0, rho / lh);
    const double bound = std::sqrt(std::max(0.0, 1.0 - q * q)) * normal_cos - q * normal_sin;
    if (!(bound > 0.0)) return true;
    return std::fabs(dot(H, normal_axis)) >= (bound - 1e-12) * lh * n_len;
}

// Whether some ray of the beam's models passes through x: (x - o) x d can vanish and
// (x - o) . d be positive over the piece (true when the beam has no models).
bool LightBeams::ray_reaches(const Beam &b, const Vec3 &x) {
    if (!b.has_ray) return true;
    const Tm dx = Tm(x.x) - b.o[0], dy = Tm(x.y) - b.o[1], dz = Tm(x.z) - b.o[2];
    const Tm &wx = b.d[0], &wy = b.d[1], &wz = b.d[2];
    const Interval c0 = range(dy * wz - dz * wy);
    if (!c0.contains_zero() && c0.ok) return false;
    const Interval c1 = range(dz * wx - dx * wz);
    if (!c1.contains_zero() && c1.ok) return false;
    const Interval c2 = range(dx * wy - dy * wx);
    if (!c2.contains_zero() && c2.ok) return false;
    const Interval along = range(dx * wx + dy * wy + dz * wz);
    return !(along.ok && along.hi < 0.0);
}

namespace {

// A convex polygon in a piece's coordinates (s, t): the triangle's 3 corners and at most one more
// per half-plane it is clipped by (path_region clips by 7).
struct StPolygon {
    double p[12][2];
    int n = 0;
};

// Keeps the part of poly where c + gs (s - 1/3) + gt (t - 1/3) <= r (Sutherland and Hodgman).
void clip_linear(StPolygon &poly, double c, double gs, double gt, double r) {
    constexpr double third = 1.0 / 3.0;
    StPolygon out;
    auto f = [&](const double *q) { return c + gs * (q[0] - third) + gt * (q[1] - third) - r; };
    for (int i = 0; i < poly.n; ++i) {
        const double *a = poly.p[i], *b = poly.p[(i + 1) % poly.n];
        const double fa = f(a), fb = f(b);
        if (fa <= 0.0) {
            out.p[out.n][0] = a[0];
            out.p[out.n][1] = a[1];
            ++out.n;
        }
        if ((fa < 0.0 && fb > 0.0) || (fa > 0.0 && fb < 0.0)) {
            const double t = fa / (fa - fb);
            out.p[out.n][0] = a[0] + t * (b[0] - a[0]);
            out.p[out.n][1] = a[1] + t * (b[1] - a[1]);
            ++out.n;
        }
    }
    poly = out;
}

// The slack of a model's linear part, evaluated in double at points of a polygon computed in
// double: far beyond their rounding (2^-52 of the magnitudes), so the clipped polygon holds every
// point where the model may vanish.
double model_slack(const Tm &m) { return m.rad + 1e-9 * (std::fabs(m.c) + std::fabs(m.gs) + std::fabs(m.gt)); }

// Keeps the part of poly where model m may vanish (|linear part| <= remainder); nothing where m
// does not hold.
void clip_to_zero(StPolygon &poly, const Tm &m) {
    if (!m.ok()) return;
    const double r = model_slack(m);
    clip_linear(poly, m.c, m.gs, m.gt, r);
    clip_linear(poly, -m.c, -m.gs, -m.gt, r);
}

// The range of model m over the polygon.
void model_range(const StPolygon &poly, const Tm &m, double &lo, double &hi) {
    constexpr double third = 1.0 / 3.0;
    lo = kInf;
    hi = -kInf;
    for (int i = 0; i < poly.n; ++i) {
        const double v = m.c + m.gs * (poly.p[i][0] - third) + m.gt * (poly.p[i][1] - third);
        lo = std::min(lo, v);
        hi = std::max(hi, v);
    }
    const double r = model_slack(m);
    lo -= r;
    hi += r;
}

}  // namespace

bool LightBeams::path_region(const Beam &b, const Vec3 &x, UvBox &near, UvBox &far) const {
    near = b.origin_uv.box();
    far = UvBox{};
    const bool pair = b.f1 >= 0;
    if (!b.has_ray && !pair) return true;
    // The piece's points whose ray may pass through x: where each component of (x - o) x d may
    // vanish and (x - o) . d may be positive (ray_reaches' conditions, jointly), in the piece
    // grown by the rounding of its corners. Every path of the beam through x leaves from a point
    // in it.
    constexpr double e = 1e-9;
    StPolygon poly;
    poly.n = 3;
    const double tri[3][2] = {{-e, -e}, {1.0 + 2.0 * e, -e}, {-e, 1.0 + 2.0 * e}};
    std::copy(&tri[0][0], &tri[0][0] + 6, &poly.p[0][0]);
    if (b.has_ray) {
        const Tm dx = Tm(x.x) - b.o[0], dy = Tm(x.y) - b.o[1], dz = Tm(x.z) - b.o[2];
        const Tm &wx = b.d[0], &wy = b.d[1], &wz = b.d[2];
        clip_to_zero(poly, dy * wz - dz * wy);
        clip_to_zero(poly, dz * wx - dx * wz);
        clip_to_zero(poly, dx * wy - dy * wx);
        const Tm along = dx * wx + dy * wy + dz * wz;
        if (along.ok()) clip_linear(poly, -along.c, -along.gs, -along.gt, model_slack(along));
        if (poly.n == 0) return false;
    }
    if (pair) {
        // B's barycentrics at the origins of those rays
        if (b.has_ray) {
            const Plane &pl = planes_[b.plane];
            const Tm ox = b.o[0] - Tm(pl.p.x), oy = b.o[1] - Tm(pl.p.y), oz = b.o[2] - Tm(pl.p.z);
            double ulo, uhi, vlo, vhi;
            model_range(poly, pl.au.x * ox + pl.au.y * oy + pl.au.z * oz, ulo, uhi);
            model_range(poly, pl.av.x * ox + pl.av.y * oy + pl.av.z * oz, vlo, vhi);
            const UvBox t{std::max(near.u_lo, ulo), std::min(near.u_hi, uhi), std::max(near.v_lo, vlo), std::min(near.v_hi, vhi)};
            if (t.u_lo <= t.u_hi && t.v_lo <= t.v_hi) near = t;
        }
    }
    // the light-side piece's part, in its triangle's barycentrics (for one vertex: the near one)
    const Piece p = piece_of(b.piece);
    UvBox part{kInf, -kInf, kInf, -kInf};
    for (int i = 0; i < poly.n; ++i) {
        const double s = poly.p[i][0], t = poly.p[i][1];
        const double u = p.c[0][0] + s * (p.c[1][0] - p.c[0][0]) + t * (p.c[2][0] - p.c[0][0]);
        const double v = p.c[0][1] + s * (p.c[1][1] - p.c[0][1]) + t * (p.c[2][1] - p.c[0][1]);
        part.grow(UvBox{u, u, v, v});
    }
    part = UvBox{part.u_lo - e, part.u_hi + e, part.v_lo - e, part.v_hi + e};
    if (pair) {
        far = part;
    } else {
        const UvBox t{std::max(near.u_lo, part.u_lo), std::min(near.u_hi, part.u_hi), std::max(near.v_lo, part.v_lo),
                      std::min(near.v_hi, part.v_hi)};
        if (t.u_lo <= t.u_hi && t.v_lo <= t.v_hi) near = t;
    }
    return true;
}

bool LightBeams::contains(const Beam &b, const Vec3 &x) const {
    if (b.side != 0) {
        const Plane &pl = planes_[b.plane];
        const Vec3 r = x - pl.p;
        const double h = dot(r, pl.g), tol = 1e-9 * norm(r) + pl.tol;
        if ((b.side > 0 && h < -tol) || (b.side < 0 && h > tol)) return false;
    }
    // the directions from the ball around the origin to x: a cone of half-angle asin(r / d)
    const Vec3 to = x - b.centre;
    const double d = norm(to);
    if (!(d > b.radius)) return ray_reaches(b, x);
    const Vec3 c = (1.0 / d) * to;
    const double sin_x = b.radius / d, cos_x = std::sqrt(std::max(0.0, 1.0 - sin_x * sin_x));
    if (b.half < kHalfPi) {
        // angle(axis, c) <= half + half_x, in cosines (both half-angles below 90 degrees): the
        // cheapest test first, then the law, then the rays
        if (dot(b.axis, c) < b.cos_half * cos_x - b.sin_half * sin_x - 1e-15) return false;
        if (!law_allows(b, c, cos_x)) return false;
        return ray_reaches(b, x);
    }
    if (!law_allows(b, c, cos_x)) return false;
    if (!(b.half < kPi)) return ray_reaches(b, x);
    if (angle_between(b.axis, c) > b.half + std::asin(std::min(1.0, sin_x)) + kAngleSlack) return false;
    return ray_reaches(b, x);
}

}  // namespace specpoly
