#include "specpoly/render/closed_bodies.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>

namespace specpoly {

namespace {

const Vec3 &corner(const RenderScene &s, std::int64_t f, int k) {
    return s.positions[static_cast<std::size_t>(s.faces[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)])];
}

// Face f's geometric normal (unnormalized), turned to agree with its vertex normals (METHOD.md
// section 2), and whether that agrees with its winding: +1, -1, or 0 where the vertex normals
// are perpendicular to its plane (no orientation).
Vec3 oriented_normal(const RenderScene &s, std::int64_t f, int &agrees) {
    const auto &fc = s.faces[static_cast<std::size_t>(f)];
    const Vec3 g = cross(corner(s, f, 1) - corner(s, f, 0), corner(s, f, 2) - corner(s, f, 0));
    const Vec3 n = s.normals[static_cast<std::size_t>(fc[0])] + s.normals[static_cast<std::size_t>(fc[1])] +
                   s.normals[static_cast<std::size_t>(fc[2])];
    const double d = dot(g, n);
    agrees = d > 0.0 ? 1 : (d < 0.0 ? -1 : 0);
    return d >= 0.0 ? g : -1.0 * g;
}

int find(std::vector<std::int64_t> &parent, std::int64_t i) {
    while (parent[static_cast<std::size_t>(i)] != i) {
        parent[static_cast<std::size_t>(i)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(i)])];
        i = parent[static_cast<std::size_t>(i)];
    }
    return static_cast<int>(i);
}

// Fixed ray directions for the crossing count (no axis, plane or diagonal of a modelled scene);
// a point's medium is the answer of the first two that agree.
constexpr double kDirections[3][3] = {
    {0.5377426, 0.8319218, 0.1370652}, {-0.6123724, 0.2571184, 0.7476659}, {0.3114478, -0.7702329, -0.5566944}};
// A crossing whose barycentrics lie this close to an edge, or whose ray meets the face's plane
// this close to parallel (|cos|), is ambiguous (it may be counted on two faces or none).
constexpr double kEdgeSlack = 1e-9;
constexpr double kGrazeSlack = 1e-9;
// Most crossings one ray counts before its point's media are left unknown.
constexpr int kMaxCrossings = 1 << 14;

}  // namespace

ClosedBodies find_closed_bodies(const RenderScene &s) {
    ClosedBodies out;
    const std::size_t nf = s.faces.size();
    out.body.assign(nf, -1);
    auto is_dielectric = [&](std::size_t f) {
        return s.materials[static_cast<std::size_t>(s.face_material[f])].type == MaterialType::dielectric;
    };
    // weld corners by position
    std::vector<std::int64_t> order(s.positions.size());
    std::iota(order.begin(), order.end(), 0);
    auto less = [&](std::int64_t a, std::int64_t b) {
        const Vec3 &p = s.positions[static_cast<std::size_t>(a)], &q = s.positions[static_cast<std::size_t>(b)];
        return p.x < q.x || (p.x == q.x && (p.y < q.y || (p.y == q.y && p.z < q.z)));
    };
    std::sort(order.begin(), order.end(), less);
    std::vector<std::int64_t> weld(s.positions.size());
    for (std::size_t i = 0; i < order.size(); ++i)
        weld[static_cast<std::size_t>(order[i])] = (i > 0 && !less(order[i - 1], order[i])) ? weld[static_cast<std::size_t>(order[i - 1])]
                                                                                             : static_cast<std::int64_t>(i);
    // directed edges of the dielectric faces: (low, high, winding along low -> high, face)
    struct Edge {
        std::int64_t lo, hi;
        bool forward;
        std::int64_t face;
    };
    std::vector<Edge> edges;
    std::vector<std::int64_t> parent(nf);
    std::iota(parent.begin(), parent.end(), 0);
    std::vector<char> bad(nf, 0);
    for (std::size_t f = 0; f < nf; ++f) {
        if (!is_dielectric(f)) continue;
        std::int64_t w[3];
        for (int k = 0; k < 3; ++k) w[k] = weld[static_cast<std::size_t>(s.faces[f][static_cast<std::size_t>(k)])];
        if (w[0] == w[1] || w[1] == w[2] || w[2] == w[0]) {
            bad[f] = 1;
            continue;
        }
        for (int k = 0; k < 3; ++k) {
            const std::int64_t a = w[k], b = w[(k + 1) % 3];
            edges.push_back({std::min(a, b), std::max(a, b), a < b, static_cast<std::int64_t>(f)});
        }
    }
    std::sort(edges.begin(), edges.end(), [](const Edge &a, const Edge &b) {
        return a.lo < b.lo || (a.lo == b.lo && (a.hi < b.hi || (a.hi == b.hi && a.face < b.face)));
    });
    for (std::size_t i = 0; i < edges.size();) {
        std::size_t j = i;
        while (j < edges.size() && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) ++j;
        // a closed, consistently wound surface: two faces, the edge run once each way
        const bool manifold = j - i == 2 && edges[i].forward != edges[i + 1].forward;
        for (std::size_t k = i; k < j; ++k) {
            if (!manifold) bad[static_cast<std::size_t>(edges[k].face)] = 1;
            const int ra = find(parent, edges[i].face), rb = find(parent, edges[k].face);
            if (ra != rb) parent[static_cast<std::size_t>(std::max(ra, rb))] = std::min(ra, rb);
        }
        i = j;
    }
    // per component (its root): bad, one material, one orientation, its volume
    struct Component {
        bool bad = false;
        int material = -1, agrees = 0;
        double volume = 0.0;
        Vec3 origin;
        bool has_origin = false;
        Box box;
    };
    std::vector<Component> comp(nf);
    for (std::size_t f = 0; f < nf; ++f) {
        if (!is_dielectric(f)) continue;
        Component &c = comp[static_cast<std::size_t>(find(parent, static_cast<std::int64_t>(f)))];
        const auto ff = static_cast<std::int64_t>(f);
        int agrees;
        (void)oriented_normal(s, ff, agrees);
        if (bad[f] || agrees == 0 || (c.agrees != 0 && agrees != c.agrees) ||
            (c.material >= 0 && c.material != s.face_material[f]))
            c.bad = true;
        c.agrees = agrees;
        c.material = s.face_material[f];
        if (!c.has_origin) {
            c.origin = corner(s, ff, 0);
            c.has_origin = true;
        }
        const Vec3 p0 = corner(s, ff, 0) - c.origin, p1 = corner(s, ff, 1) - c.origin, p2 = corner(s, ff, 2) - c.origin;
        c.volume += dot(p0, cross(p1, p2)) / 6.0;  // by the winding
        for (int k = 0; k < 3; ++k) c.box.grow(corner(s, ff, k));
    }
    std::vector<int> id(nf, -1);
    for (std::size_t f = 0; f < nf; ++f) {
        if (!is_dielectric(f)) continue;
        const auto r = static_cast<std::size_t>(find(parent, static_cast<std::int64_t>(f)));
        const Component &c = comp[r];
        // the oriented normals point out of the volume: the winding's volume, signed by their agreement
        if (c.bad || !(c.agrees * c.volume > 0.0)) continue;
        if (id[r] < 0) {
            id[r] = out.count();
            out.boxes.push_back(c.box);
        }
        out.body[f] = id[r];
    }
    return out;
}

int face_side(const RenderScene &s, std::int64_t f, const Vec3 &p) {
    int agrees;
    const Vec3 g = oriented_normal(s, f, agrees);
    const double lg = norm(g);
    if (!(lg > 0.0)) return 0;
    const Vec3 r = p - corner(s, f, 0);
    const double h = dot(r, g) / lg;
    const double tol = 1e-9 * (norm(r) + norm(corner(s, f, 1) - corner(s, f, 0)) + norm(corner(s, f, 2) - corner(s, f, 0)));
    return h > tol ? 1 : (h < -tol ? -1 : 0);
}

void body_media(const ClosedBodies &bodies, const RenderScene &s, const Bvh &bvh, double scale, const Vec3 &p, Medium *out) {
    const int n = bodies.count();
    const double pad = 1e-9 * scale;
    constexpr auto kPending = static_cast<Medium>(-2);
    int pending = 0;
    for (int i = 0; i < n; ++i) {
        const Box &b = bodies.boxes[static_cast<std::size_t>(i)];
        const bool in_box = p.x >= b.lo.x - pad && p.x <= b.hi.x + pad && p.y >= b.lo.y - pad && p.y <= b.hi.y + pad &&
                            p.z >= b.lo.z - pad && p.z <= b.hi.z + pad;
        out[i] = in_box ? kPending : Medium::outside;
        pending += in_box ? 1 : 0;
    }
    if (pending == 0) return;
    // per body: signed crossings on this ray, whether one was ambiguous, and the first ray's answer
    thread_local std::vector<int> count;
    thread_local std::vector<char> ambiguous;
    thread_local std::vector<Medium> first;
    if (count.size() < static_cast<std::size_t>(n)) {
        count.resize(static_cast<std::size_t>(n));
        ambiguous.resize(static_cast<std::size_t>(n));
        first.resize(static_cast<std::size_t>(n));
    }
    for (int i = 0; i < n; ++i) first[static_cast<std::size_t>(i)] = kPending;
    for (const auto &dv : kDirections) {
        const Vec3 d{dv[0], dv[1], dv[2]};
        for (int i = 0; i < n; ++i) {
            count[static_cast<std::size_t>(i)] = 0;
            ambiguous[static_cast<std::size_t>(i)] = 0;
        }
        // from -pad: a point on the surface meets it within pad either way, and is left unknown
        double t = -pad;
        bool overflow = false;
        for (int hits = 0;; ++hits) {
            if (hits == kMaxCrossings) {
                overflow = true;
                break;
            }
            const Hit h = bvh.intersect(p, d, t, std::numeric_limits<double>::infinity());
            if (h.face < 0) break;
            t = h.t;
            const int i = bodies.of(h.face);
            if (i < 0 || out[i] != kPending) continue;
            if (std::fabs(h.t) < pad) {  // p on the surface: no ray tells its side
                out[i] = Medium::unknown;
                --pending;
                continue;
            }
            int agrees;
            const Vec3 g = oriented_normal(s, h.face, agrees);
            const double c = dot(d, g) / norm(g);
            if (std::min(std::min(h.u, h.v), 1.0 - h.u - h.v) < kEdgeSlack || !(std::fabs(c) > kGrazeSlack)) {
                ambiguous[static_cast<std::size_t>(i)] = 1;
                continue;
            }
            count[static_cast<std::size_t>(i)] += c < 0.0 ? 1 : -1;  // entering the back (inside), or leaving
        }
        for (int i = 0; i < n; ++i) {
            if (out[i] != kPending || ambiguous[static_cast<std::size_t>(i)]) continue;
            // along a ray to infinity from outside, every entry has its exit; from inside, one more exit
            const int k = count[static_cast<std::size_t>(i)];
            const Medium m = overflow ? Medium::unknown : (k == 0 ? Medium::outside : (k == -1 ? Medium::inside : Medium::unknown));
            if (m == Medium::unknown) {
                out[i] = Medium::unknown;
                --pending;
            } else if (first[static_cast<std::size_t>(i)] == kPending) {
                first[static_cast<std::size_t>(i)] = m;
            } else {
                // two rays must agree: a ray through an edge that both faces miss by a rounding
                // (a crack) would count one crossing too few
                out[i] = first[static_cast<std::size_t>(i)] == m ? m : Medium::unknown;
                --pending;
            }
        }
        if (pending == 0) return;
    }
    for (int i = 0; i < n; ++i)
        if (out[i] == kPending) out[i] = Medium::unknown;
}

void box_media(const ClosedBodies &bodies, const RenderScene &s, const Bvh &bvh, double scale, const Box &b, Medium *out) {
    const Vec3 c = 0.5 * (b.lo + b.hi);
    body_media(bodies, s, bvh, scale, c, out);
    const bool point = b.lo.x == b.hi.x && b.lo.y == b.hi.y && b.lo.z == b.hi.z;
    if (point) return;
    for (int i = 0; i < bodies.count(); ++i) {
        const Box &o = bodies.boxes[static_cast<std::size_t>(i)];
        const bool overlap = b.lo.x <= o.hi.x && b.hi.x >= o.lo.x && b.lo.y <= o.hi.y && b.hi.y >= o.lo.y &&
                             b.lo.z <= o.hi.z && b.hi.z >= o.lo.z;
        if (overlap) out[i] = Medium::unknown;
    }
}

bool bodies_allow(const RenderScene &s, const ClosedBodies &bodies, const ChainSpec &chain, const std::int64_t *fs,
                  const Vec3 &x, const Medium *mx, const Vec3 &L, const Medium *mL) {
    const int k = chain.vertices;
    const std::int64_t first = fs[0], last = fs[k - 1];
    const int b0 = bodies.of(first), b1 = bodies.of(last);
    if (b0 < 0 && b1 < 0) return true;
    // the side of its plane each endpoint lies on: the path arrives there from the inside when -1
    const int s0 = b0 >= 0 ? face_side(s, first, x) : 0, s1 = b1 >= 0 ? face_side(s, last, L) : 0;
    auto against = [](int side, Medium m) { return side != 0 && m != Medium::unknown && (side < 0) != (m == Medium::inside); };
    if (b0 >= 0 && against(s0, mx[b0])) return false;
    if (b1 >= 0 && against(s1, mL[b1])) return false;
    if (k == 2 && b0 >= 0 && b0 == b1 && s0 != 0 && s1 != 0) {
        // the segment between the vertices: the side of the first it leaves on, the side of the
        // second it arrives from (a refraction changes sides, a reflection keeps them)
        const int leaves = chain.reflect(0) ? s0 : -s0, arrives = chain.reflect(1) ? s1 : -s1;
        if ((leaves < 0) != (arrives < 0)) return false;
    }
    return true;
}

}  // namespace specpoly
