// The specular hierarchy's build, its pair preparation and its node and triangle tests (the
// method: hierarchy.hpp).
#include "specpoly/render/hierarchy.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "specpoly/math/cone.hpp"
#include "specpoly/math/constants.hpp"

namespace specpoly {

namespace {

using Tri = std::array<Vec3, 3>;
using Node = SpecularHierarchy::Node;

// A position as a sortable key (exact coordinates: shared vertices are bitwise equal).
struct Vec3Key {
    Vec3 v;
    bool operator<(const Vec3Key &o) const {
        return v.x < o.v.x || (v.x == o.v.x && (v.y < o.v.y || (v.y == o.v.y && v.z < o.v.z)));
    }
    bool operator==(const Vec3Key &o) const { return v.x == o.v.x && v.y == o.v.y && v.z == o.v.z; }
};

// The side of x of the plane through t with unit normal g: +1, -1, 0 (within rounding).
int point_side(const Tri &t, const Vec3 &g, const Vec3 &x) {
    const Vec3 r = x - t[0];
    const double h = dot(r, g), tol = 1e-9 * (norm(r) + norm(t[1] - t[0]) + norm(t[2] - t[0]));
    return h > tol ? 1 : (h < -tol ? -1 : 0);
}

// Slack on every angle compared below: acos near 1 amplifies a rounding of the cosine (1e-16)
// to 1e-8 in the angle, so the tests keep a margin well above it.

// bounding_cone (math/cone.hpp), for n vectors and for a box's eight corners.
bool cone_of(const Vec3 *v, int n, Vec3 &axis, double &cos_half) { return bounding_cone(v, n, axis, cos_half); }
bool cone_of(const Vec3 (&v)[8], Vec3 &axis, double &cos_half) { return cone_of(v, 8, axis, cos_half); }

// The range of sin(angle) between a direction of the cone (c, half-angle half_c) and a normal
// of (n, half_n).
void sine_range(const Vec3 &c, double half_c, const Vec3 &n, double half_n, double &lo, double &hi) {
    const double phi = std::acos(std::clamp(dot(c, n), -1.0, 1.0));
    const double spread = half_c + half_n + kAngleSlack;
    const double a = std::max(0.0, phi - spread), b = std::min(kPi, phi + spread);
    lo = std::max(0.0, std::min(std::sin(a), std::sin(b)) - kAngleSlack);
    hi = (a <= kHalfPi && b >= kHalfPi) ? 1.0 : std::max(std::sin(a), std::sin(b)) + kAngleSlack;
}

// The tangential components of eta_a w_a and eta_b w_b cancel under the law (METHOD.md
// section 2), so eta_a sin(w_a, n) = eta_b sin(w_b, n). True proves that impossible for the
// direction cones (ca, cos_a), (cb, cos_b) and the normal cone (n, cos_n). For a refraction
// this is the test that bites: |H| is only about |eta_a - eta_b| there, so the half-vector cap
// is wide.
bool sines_exclude(const Vec3 &ca, double half_a, const Vec3 &cb, double half_b, double eta_a, double eta_b,
                   const Vec3 &n, double half_n) {
    double alo, ahi, blo, bhi;
    sine_range(ca, half_a, n, half_n, alo, ahi);
    sine_range(cb, half_b, n, half_n, blo, bhi);
    return eta_a * ahi < eta_b * blo || eta_b * bhi < eta_a * alo;
}

// The eight corners of box b, each minus x (directions from x to the box: `to_x` false) or x
// minus each (directions from the box to x: `to_x` true).
void corners(const Box &b, const Vec3 &x, bool to_x, Vec3 (&v)[8]) {
    for (int c = 0; c < 8; ++c) {
        const Vec3 k{(c & 1) ? b.hi.x : b.lo.x, (c & 2) ? b.hi.y : b.lo.y, (c & 4) ? b.hi.z : b.lo.z};
        v[c] = to_x ? x - k : k - x;
    }
}

bool inside(const Box &b, const Vec3 &x) {
    return x.x >= b.lo.x && x.x <= b.hi.x && x.y >= b.lo.y && x.y <= b.hi.y && x.z >= b.lo.z && x.z <= b.hi.z;
}

// The half-vector test for one vertex: directions towards its neighbours in the cones
// (ca, cos_a) and (cb, cos_b), normals in the cone (n, half-angle half_n). True proves the law
// impossible.
bool cap_excludes(const Vec3 &ca, double cos_a, const Vec3 &cb, double cos_b, double eta_a, double eta_b,
                  const Vec3 &n, double half_n) {
    if (!(half_n < kHalfPi)) return false;
    const Vec3 H = eta_a * ca + eta_b * cb;
    const double radius =
        eta_a * std::sqrt(std::max(0.0, 2.0 - 2.0 * cos_a)) + eta_b * std::sqrt(std::max(0.0, 2.0 - 2.0 * cos_b));
    const double hl = norm(H);
    if (!(hl > radius)) return false;
    const double total = std::asin(std::min(1.0, radius / hl)) + half_n + kAngleSlack;
    if (total >= 1.5707963267948966) return false;
    return std::fabs(dot((1.0 / hl) * H, n)) < std::cos(total);
}

// Either test: cones (axis, cosine and half-angle of each) towards the two neighbours, and of
// the normals. For a reflection the sines add little to the cap (single vertices: nothing
// measurable, at a seventh of the node-test time; pairs: 4% fewer candidates), so
// `reflection_sines` chooses.
bool law_excludes(const Vec3 &ca, double cos_a, double half_a, const Vec3 &cb, double cos_b, double half_b,
                  double eta_a, double eta_b, const Vec3 &n, double half_n, bool reflection_sines = true) {
    return cap_excludes(ca, cos_a, cb, cos_b, eta_a, eta_b, n, half_n) ||
           ((reflection_sines || eta_a != eta_b) && sines_exclude(ca, half_a, cb, half_b, eta_a, eta_b, n, half_n));
}

// The side of every triangle plane of nd on which the directions of the cone (c, cos_c)
// point from the triangles: +1 outside (along the geometric normals), -1 inside, 0 unknown.
int side_of(const Node &nd, const Vec3 &c, double half_c) {
    if (!(nd.ghalf < kHalfPi) || !(half_c < kHalfPi)) return 0;
    const double spread = half_c + nd.ghalf + kAngleSlack;
    const double theta = std::acos(std::clamp(dot(c, nd.gaxis), -1.0, 1.0));
    if (theta + spread < 1.5707963267948966) return 1;
    if (theta - spread > 1.5707963267948966) return -1;
    return 0;
}

// The index pairs (at the previous, at the next neighbour) the law allows at a vertex whose
// neighbours lie on sides sp and sn (0: unknown). Returns their number; 0: the side
// condition fails, so the node holds no path.
int index_pairs(const VertexLaw &law, int sp, int sn, double (&e)[2][2]) {
    if (law.reflect) {
        if (sp != 0 && sn != 0 && sp != sn) return 0;
        e[0][0] = e[0][1] = 1.0;
        return 1;
    }
    if (sp != 0 && sn != 0 && sp == sn) return 0;
    const int s = sp != 0 ? sp : -sn;  // the previous neighbour's side
    if (s != 0) {
        e[0][0] = s > 0 ? 1.0 : law.eta;
        e[0][1] = s > 0 ? law.eta : 1.0;
        return 1;
    }
    e[0][0] = 1.0;
    e[0][1] = law.eta;
    e[1][0] = law.eta;
    e[1][1] = 1.0;
    return 2;
}

// A cone holding the directions from points of A's box to points of B's: that of the
// difference box B - A. False when the box holds the origin or the cone reaches 90 degrees.
bool difference_cone(const Node &A, const Node &B, Vec3 &axis, double &cos_half) {
    Box diff;
    diff.lo = B.box.lo - A.box.hi;
    diff.hi = B.box.hi - A.box.lo;
    if (inside(diff, Vec3{})) return false;
    Vec3 v[8];
    corners(diff, Vec3{}, false, v);
    return cone_of(v, axis, cos_half);
}

// The largest |cosine| between a direction of the positive hull of v[0..n) (nonzero vectors)
// and the line through the unit vector a; 1 when the hull may hold +-a.
double hull_cos_to_line(const Vec3 *v, int n, const Vec3 &a) {
    return std::max(0.0, std::max(positive_hull_max_cos(v, n, a), positive_hull_max_cos(v, n, -a)));
}

// The nine difference vectors q[l] - p[k] (index 3 k + l): their positive hull holds every
// chord from triangle p to triangle q.
void chords(const Tri &p, const Tri &q, Vec3 (&d)[9]) {
    for (int k = 0; k < 3; ++k)
        for (int l = 0; l < 3; ++l) d[3 * k + l] = q[l] - p[k];
}

// Those that are not zero (a shared vertex gives zero).
int difference_hull(const Tri &p, const Tri &q, Vec3 (&hull)[9]) {
    Vec3 d[9];
    chords(p, q, d);
    int nh = 0;
    for (const Vec3 &v : d)
        if (norm(v) > 0.0) hull[nh++] = v;
    return nh;
}

// True when the node test has no direction cone for the pair: their difference box holds
// the origin, or its cone reaches 90 degrees. Monotone: children of a close pair may be
// close, children of a pair that is not are not.
bool close_nodes(const Node &A, const Node &B) {
    Vec3 axis;
    double c;
    return !difference_cone(A, B, axis, c);
}

}  // namespace

void SpecularHierarchy::init(std::vector<Tri> points, const std::vector<Tri> &normals) {
    if (faces_.empty()) return;
    const std::size_t n = faces_.size();
    pts_ = std::move(points);
    nrm_.resize(n);
    for (std::size_t i = 0; i < n; ++i)
        for (int k = 0; k < 3; ++k) nrm_[i][k] = normalize(normals[i][k]);
    // unit geometric normals, oriented to agree with the vertex normals (METHOD.md section 2)
    geo_.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        Vec3 g = cross(pts_[i][1] - pts_[i][0], pts_[i][2] - pts_[i][0]);
        if (dot(g, normals[i][0] + normals[i][1] + normals[i][2]) < 0.0) g = -g;
        const double l = norm(g);
        geo_[i] = l > 0.0 ? (1.0 / l) * g : Vec3{};  // a degenerate face: no side bound (gcos <= 0)
    }
    order_.resize(n);
    for (std::size_t i = 0; i < n; ++i) order_[i] = static_cast<std::int64_t>(i);
    nodes_.reserve(2 * n);
    nodes_.push_back({});
    build(0, 0, static_cast<std::int64_t>(n), 0);
    // store faces and their triangles in leaf order
    std::vector<std::int64_t> f(n);
    std::vector<Tri> pt(n), nr(n);
    std::vector<Vec3> ge(n);
    for (std::size_t i = 0; i < n; ++i) {
        const std::size_t o = static_cast<std::size_t>(order_[i]);
        f[i] = faces_[o];
        pt[i] = pts_[o];
        nr[i] = nrm_[o];
        ge[i] = geo_[o];
    }
    faces_ = std::move(f);
    pts_ = std::move(pt);
    nrm_ = std::move(nr);
    geo_ = std::move(ge);
    ncone_.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        NormalCone &c = ncone_[i];
        c.ok = cone_of(nrm_[i].data(), 3, c.axis, c.cos_half);
        c.half = c.ok ? std::acos(std::min(1.0, c.cos_half)) : 0.0;
    }
}

void SpecularHierarchy::build(std::size_t node, std::int64_t first, std::int64_t count, int depth) {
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
    Vec3 gsum;
    for (std::int64_t i = first; i < first + count; ++i) gsum += geo_[static_cast<std::size_t>(order_[static_cast<std::size_t>(i)])];
    const double gl = norm(gsum);
    nd.gaxis = gl > 0.0 ? (1.0 / gl) * gsum : Vec3{0, 0, 1};
    nd.gcos = gl > 0.0 ? 1.0 : -1.0;
    for (std::int64_t i = first; i < first + count; ++i)
        nd.gcos = std::min(nd.gcos, dot(nd.gaxis, geo_[static_cast<std::size_t>(order_[static_cast<std::size_t>(i)])]));
    nd.half = nd.cos_half > kMinConeCos ? std::acos(std::min(1.0, nd.cos_half)) : kPi;
    nd.ghalf = nd.gcos > kMinConeCos ? std::acos(std::min(1.0, nd.gcos)) : kPi;
    if (count <= 4 || depth >= 60) {
        nd.first = first;
        nd.count = count;
        return;
    }
    auto mid = order_.begin() + first + count / 2;
    if (nd.cos_half < 0.5) {
        // Normals spread beyond 60 degrees (both faces of a slab, a closed mesh): split by the
        // geometric normal's component of widest spread first, since a node test says nothing
        // once its normal cone reaches 90 degrees, whatever its size.
        Box gbox;
        for (std::int64_t i = first; i < first + count; ++i) gbox.grow(geo_[static_cast<std::size_t>(order_[static_cast<std::size_t>(i)])]);
        const Vec3 ge = gbox.hi - gbox.lo;
        const int axis = ge.x >= ge.y && ge.x >= ge.z ? 0 : (ge.y >= ge.z ? 1 : 2);
        std::nth_element(order_.begin() + first, mid, order_.begin() + first + count, [&](std::int64_t x, std::int64_t y) {
            return geo_[static_cast<std::size_t>(x)][axis] < geo_[static_cast<std::size_t>(y)][axis];
        });
    } else {
        const Vec3 ext = cbox.hi - cbox.lo;
        const int axis = ext.x >= ext.y && ext.x >= ext.z ? 0 : (ext.y >= ext.z ? 1 : 2);
        std::nth_element(order_.begin() + first, mid, order_.begin() + first + count, [&](std::int64_t x, std::int64_t y) {
            const Tri &tx = pts_[static_cast<std::size_t>(x)], &ty = pts_[static_cast<std::size_t>(y)];
            return tx[0][axis] + tx[1][axis] + tx[2][axis] < ty[0][axis] + ty[1][axis] + ty[2][axis];
        });
    }
    const std::int64_t left = static_cast<std::int64_t>(nodes_.size());
    nodes_.push_back({});
    nodes_.push_back({});
    nodes_[node].first = left;
    nodes_[node].count = 0;
    build(static_cast<std::size_t>(left), first, count / 2, depth + 1);
    build(static_cast<std::size_t>(left + 1), first + count / 2, count - count / 2, depth + 1);
}

void SpecularHierarchy::EndCache::begin(const SpecularHierarchy &t, const Vec3 &e) {
    tree = &t;
    end = e;
    ++stamp;
    if (node.size() < t.nodes_.size()) node.resize(t.nodes_.size());  // grows once per tree size
    if (tri.size() < t.faces_.size()) tri.resize(t.faces_.size());
}

void SpecularHierarchy::EndCache::fill_node(std::size_t i, EndCone &c) const {
    c.stamp = stamp;
    const Node &nd = tree->nodes_[i];
    c.ok = false;
    if (!inside(nd.box, end)) {
        Vec3 ve[8];
        corners(nd.box, end, true, ve);
        c.ok = cone_of(ve, c.c, c.cos);
        c.half = c.ok ? std::acos(std::min(1.0, c.cos)) : kPi;
        c.side = c.ok ? side_of(nd, c.c, c.half) : 0;
    }
}

void SpecularHierarchy::EndCache::fill_triangle(std::size_t i, EndCone &c) const {
    c.stamp = stamp;
    const Tri &t = tree->pts_[i];
    const Vec3 ve[3] = {end - t[0], end - t[1], end - t[2]};
    c.ok = cone_of(ve, 3, c.c, c.cos);
    c.half = c.ok ? std::acos(std::min(1.0, c.cos)) : kPi;
    c.side = point_side(t, tree->geo_[i], end);
}

// The certified node test (see the file comment). True proves that no point of the node's
// box with a normal of its cone satisfies the law between a and b.
bool SpecularHierarchy::excludes(const Node &nd, const Vec3 &a, const Vec3 &b, const VertexLaw &law) {
    if (!(nd.cos_half > kMinConeCos) || inside(nd.box, a) || inside(nd.box, b)) return false;
    Vec3 va[8], vb[8], ca, cb;
    double cos_a, cos_b;
    corners(nd.box, a, true, va);
    corners(nd.box, b, true, vb);
    if (!cone_of(va, ca, cos_a) || !cone_of(vb, cb, cos_b)) return false;
    const double half_a = std::acos(std::min(1.0, cos_a)), half_b = std::acos(std::min(1.0, cos_b));
    double e[2][2];
    const int n = index_pairs(law, side_of(nd, ca, half_a), side_of(nd, cb, half_b), e);
    for (int k = 0; k < n; ++k)
        if (!law_excludes(ca, cos_a, half_a, cb, cos_b, half_b, e[k][0], e[k][1], nd.axis, nd.half, false)) return false;
    return true;
}

// The pair test: vertex 1 in A (previous neighbour a), vertex 2 in B (next neighbour b).
// Directions between the nodes lie in the cone of the difference box B - A.
bool SpecularHierarchy::pair_excludes(const Node &A, const Node &B, const EndCone &ea, const EndCone &eb, const VertexLaw &la,
                                      const VertexLaw &lb) {
    Vec3 fwd;
    double cos_f;
    if (!difference_cone(A, B, fwd, cos_f)) return false;
    const double half_f = std::acos(std::min(1.0, cos_f));
    const Vec3 back = -fwd;
    // vertex i in nd, its endpoint's cone ec, the other vertex along the cone (other, cos_f)
    auto vertex_excluded = [&](const Node &nd, const EndCone &ec, const Vec3 &other, bool end_first,
                               const VertexLaw &law) {
        if (!ec.ok) return false;
        const int so = side_of(nd, other, half_f);
        double e[2][2];
        const int n = end_first ? index_pairs(law, ec.side, so, e) : index_pairs(law, so, ec.side, e);
        if (n == 0) return true;  // the side condition fails
        if (!(nd.cos_half > kMinConeCos)) return false;
        for (int k = 0; k < n; ++k) {
            const bool ex = end_first
                                ? law_excludes(ec.c, ec.cos, ec.half, other, cos_f, half_f, e[k][0], e[k][1], nd.axis, nd.half)
                                : law_excludes(other, cos_f, half_f, ec.c, ec.cos, ec.half, e[k][0], e[k][1], nd.axis, nd.half);
            if (!ex) return false;
        }
        return true;
    };
    return vertex_excluded(A, ea, fwd, true, la) || vertex_excluded(B, eb, back, false, lb);
}

bool SpecularHierarchy::prepare_pairs(const std::atomic<bool> *cancel) {
    if (touch_ready_) return true;
    auto cancelled = [&] { return cancel && cancel->load(std::memory_order_relaxed); };
    const std::size_t n = faces_.size();
    std::vector<std::pair<Vec3Key, std::uint32_t>> corners;
    corners.reserve(3 * n);
    for (std::size_t i = 0; i < n; ++i)
        for (int k = 0; k < 3; ++k) corners.push_back({Vec3Key{pts_[i][k]}, static_cast<std::uint32_t>(i)});
    std::sort(corners.begin(), corners.end());
    std::vector<std::vector<std::uint32_t>> nb(n);
    for (std::size_t s = 0; s < corners.size();) {
        std::size_t e = s;
        while (e < corners.size() && corners[e].first == corners[s].first) ++e;
        for (std::size_t x = s; x < e; ++x)
            for (std::size_t y = s; y < e; ++y)
                if (corners[x].second != corners[y].second) nb[corners[x].second].push_back(corners[y].second);
        s = e;
    }
    touch_first_.assign(n + 1, 0);
    touch_.clear();
    // what a cancelled build leaves: nothing
    auto abandon = [&] {
        touch_ready_ = false;
        touch_first_.clear();
        touch_.clear();
        close_leaves_.clear();
        return false;
    };
    for (std::size_t i = 0; i < n; ++i) {
        if (i % 1024 == 0 && cancelled()) return abandon();
        std::sort(nb[i].begin(), nb[i].end());
        nb[i].erase(std::unique(nb[i].begin(), nb[i].end()), nb[i].end());
        for (std::uint32_t j : nb[i]) {
            Vec3 hull[9];
            const int nh = difference_hull(pts_[i], pts_[j], hull);
            touch_.push_back({j, ncone_[i].ok ? hull_cos_to_line(hull, nh, ncone_[i].axis) : 1.0});
        }
        touch_first_[i + 1] = touch_.size();
    }
    touch_ready_ = true;  // the close leaves' bounds look the touching pairs up (touching_cos)
    if (!prepare_close_leaves(cancel)) return abandon();
    return true;
}

// A lower bound on sin(angle) between the chords from triangle i to triangle j (leaf
// positions) and the normals of i: from the cone of their nine difference vectors, or, for
// touching or wide pairs, from the positive hull.
double SpecularHierarchy::chord_sine(std::size_t i, std::size_t j) const {
    const NormalCone &nc = ncone_[i];
    if (!nc.ok) return 0.0;
    Vec3 d[9];
    chords(pts_[i], pts_[j], d);
    Vec3 fwd;
    double cf;
    double angle;  // the smallest angle between a chord and the line of the normal axis
    if (cone_of(d, 9, fwd, cf)) {
        angle = std::acos(std::min(1.0, std::fabs(dot(fwd, nc.axis)))) - std::acos(std::min(1.0, cf));
    } else {
        angle = std::acos(touching_cos(i, j, pts_[i], pts_[j]));  // precomputed for touching pairs
    }
    angle -= nc.half + kAngleSlack;
    return angle > 0.0 ? std::max(0.0, std::sin(angle) - kAngleSlack) : 0.0;
}

bool SpecularHierarchy::prepare_close_leaves(const std::atomic<bool> *cancel) {
    close_leaves_.clear();
    std::vector<std::array<std::uint32_t, 2>> stack{{0, 0}};
    for (std::uint64_t visited = 0; !stack.empty(); ++visited) {
        if (visited % 4096 == 0 && cancel && cancel->load(std::memory_order_relaxed)) return false;
        const auto [ia, ib] = stack.back();
        stack.pop_back();
        const Node &A = nodes_[ia], &B = nodes_[ib];
        if (!close_nodes(A, B)) continue;
        if (A.count > 0 && B.count > 0) {
            CloseLeaves c{ia, ib, 1.0, 1.0};
            for (std::int64_t i = A.first; i < A.first + A.count; ++i)
                for (std::int64_t j = B.first; j < B.first + B.count; ++j) {
                    if (i == j) continue;
                    const std::size_t ui = static_cast<std::size_t>(i), uj = static_cast<std::size_t>(j);
                    c.s_ab = std::min(c.s_ab, chord_sine(ui, uj));
                    c.s_ba = std::min(c.s_ba, chord_sine(uj, ui));
                }
            close_leaves_.push_back(c);
            continue;
        }
        const Vec3 da = A.box.hi - A.box.lo, db = B.box.hi - B.box.lo;
        const bool split_a = B.count > 0 || (A.count == 0 && dot(da, da) >= dot(db, db));
        const std::uint32_t fa = static_cast<std::uint32_t>(A.first), fb = static_cast<std::uint32_t>(B.first);
        if (split_a) {
            stack.push_back({fa, ib});
            stack.push_back({fa + 1, ib});
        } else {
            stack.push_back({ia, fb});
            stack.push_back({ia, fb + 1});
        }
    }
    std::sort(close_leaves_.begin(), close_leaves_.end());
    return true;
}

// The precomputed bounds of leaves (a, b), or nullptr.
const SpecularHierarchy::CloseLeaves *SpecularHierarchy::close_leaves(std::size_t a, std::size_t b) const {
    const CloseLeaves key{static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b), 0.0, 0.0};
    const auto it = std::lower_bound(close_leaves_.begin(), close_leaves_.end(), key);
    return it != close_leaves_.end() && it->a == key.a && it->b == key.b ? &*it : nullptr;
}

// The sine test for a whole close leaf pair at one vertex: the leaf nd (its endpoint's cone
// ec) and the chords' sine bound s. True proves the law impossible for every triangle pair.
bool SpecularHierarchy::close_excludes(const Node &nd, const EndCone &ec, double s, const VertexLaw &law) {
    if (!ec.ok || ec.side == 0 || !(nd.cos_half > kMinConeCos) || !(s > 0.0)) return false;
    double e[2][2];
    if (index_pairs(law, ec.side, 0, e) != 1) return false;  // e[0]: the indices of the end's side, the other's
    const double eta_end = e[0][0], eta_other = e[0][1];
    double lo, hi;
    sine_range(ec.c, ec.half, nd.axis, nd.half, lo, hi);
    return eta_end * hi < eta_other * s;
}

double SpecularHierarchy::touching_cos_far(std::size_t i, const Tri &p, const Tri &q) const {
    Vec3 hull[9];
    const int nh = difference_hull(p, q, hull);
    return ncone_[i].ok ? hull_cos_to_line(hull, nh, ncone_[i].axis) : 1.0;
}

// hull_cos_to_line for the pair (i, j) of one tree against i's normal axis: precomputed for
// touching neighbours, else computed here.
double SpecularHierarchy::touching_cos(std::size_t i, std::size_t j, const Tri &p, const Tri &q) const {
    if (touch_ready_) {
        const auto b = touch_.begin() + static_cast<std::ptrdiff_t>(touch_first_[i]),
                   e = touch_.begin() + static_cast<std::ptrdiff_t>(touch_first_[i + 1]);
        const auto it = std::lower_bound(b, e, static_cast<std::uint32_t>(j), [](const Touch &t, std::uint32_t x) { return t.j < x; });
        if (it != e && it->j == j) return it->cos;
    }
    return touching_cos_far(i, p, q);
}

// The pair test on two triangles (leaf positions i of ta, j of tb), with their own vertices
// instead of boxes: directions from three vertices, nine difference vectors, the cone of three
// vertex normals, and each side decided by the triangle's plane where every point concerned
// lies clearly off it.
bool SpecularHierarchy::triangles_exclude(const SpecularHierarchy &ta, std::size_t i, const SpecularHierarchy &tb, std::size_t j,
                                          const EndCone &ea, const EndCone &eb, const VertexLaw &la, const VertexLaw &lb) {
    const Tri &p = ta.pts_[i], &q = tb.pts_[j];
    // The side of the other triangle of t's plane: that of its vertices, skipping those shared
    // with t: a point of the other triangle lies off t's plane on the side of its other
    // vertices (except on the shared edge itself, where the path would graze t: the
    // measure-zero limit where the side is undefined). 0: unknown.
    auto same = [](const Vec3 &u, const Vec3 &w) { return u.x == w.x && u.y == w.y && u.z == w.z; };
    auto other_side = [&same](const Tri &t, const Vec3 &g, const Tri &x) {
        int s = 0;
        for (int k = 0; k < 3; ++k) {
            if (same(x[k], t[0]) || same(x[k], t[1]) || same(x[k], t[2])) continue;
            const int sk = point_side(t, g, x[k]);
            if (sk == 0 || (s != 0 && sk != s)) return 0;
            s = sk;
        }
        return s;
    };
    // The side condition first (dot products only): it alone excludes most pairs of one
    // surface, and a refraction whose neighbours cannot lie on opposite sides.
    double e1[2][2], e2[2][2];
    int n1 = -1, n2 = -1;  // index pairs at vertex 1 and 2 (0: the side condition fails; -1: no test)
    if (norm(ta.geo_[i]) > 0.0 && ea.ok) {
        n1 = index_pairs(la, ea.side, other_side(p, ta.geo_[i], q), e1);
        if (n1 == 0) return true;
    }
    if (norm(tb.geo_[j]) > 0.0 && eb.ok) {
        n2 = index_pairs(lb, other_side(q, tb.geo_[j], p), eb.side, e2);
        if (n2 == 0) return true;
    }
    Vec3 d[9];
    chords(p, q, d);
    Vec3 fwd;
    double cos_f;
    const bool narrow = cone_of(d, 9, fwd, cos_f);  // false: the triangles touch, or face every way
    const double half_f = narrow ? std::acos(std::min(1.0, cos_f)) : kPi;
    // the other vertex's directions: the cone (fwd, cos_f), or for touching triangles the
    // positive hull of the difference vectors, through hull_cos (against the normal axis)
    auto vertex_excluded = [&](const NormalCone &nc, const EndCone &ec, int n, const double (&e)[2][2],
                               const Vec3 &dir, bool end_first, auto &&hull_cos) {
        if (n < 0 || !nc.ok) return false;
        const Vec3 &cn = nc.axis;
        if (!narrow) {
            // Only the sines: the law needs sin(other direction, n) = eta_end sin(end, n) /
            // eta_other <= r, with r from the endpoint's cone. The other neighbour's
            // direction lies in the positive hull of the difference vectors; if it meets the
            // normal cone's axis at more than asin(r) + (the cone's half-angle), every sine
            // exceeds r.
            double elo, ehi;
            sine_range(ec.c, ec.half, cn, nc.half, elo, ehi);
            double r = 0.0;
            for (int k = 0; k < n; ++k) {
                const double eta_end = end_first ? e[k][0] : e[k][1], eta_other = end_first ? e[k][1] : e[k][0];
                r = std::max(r, eta_end * ehi / eta_other);
            }
            const double angle = std::asin(std::min(1.0, r)) + nc.half + kAngleSlack;
            if (!(r < 1.0) || angle >= kHalfPi) return false;
            return hull_cos() < std::cos(angle) - 1e-12;
        }
        for (int k = 0; k < n; ++k) {
            const bool ex = end_first ? law_excludes(ec.c, ec.cos, ec.half, dir, cos_f, half_f, e[k][0], e[k][1], cn, nc.half)
                                      : law_excludes(dir, cos_f, half_f, ec.c, ec.cos, ec.half, e[k][0], e[k][1], cn, nc.half);
            if (!ex) return false;
        }
        return true;
    };
    const bool one_tree = &ta == &tb;
    return vertex_excluded(ta.ncone_[i], ea, n1, e1, fwd, true,
                           [&] { return one_tree ? ta.touching_cos(i, j, p, q) : ta.touching_cos_far(i, p, q); }) ||
           vertex_excluded(tb.ncone_[j], eb, n2, e2, -fwd, false,
                           [&] { return one_tree ? tb.touching_cos(j, i, q, p) : tb.touching_cos_far(j, q, p); });
}

}  // namespace specpoly
