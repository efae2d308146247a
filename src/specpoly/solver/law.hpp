// The exact specular law at one vertex, in a local frame, with its Newton solver and the
// admissibility test (METHOD.md section 2). Shared by the polynomial solver (polish) and the
// Newton baseline, so both are judged by exactly the same criterion.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "specpoly/geometry/triangle.hpp"
#include "specpoly/math/cone.hpp"
#include "specpoly/math/vec3.hpp"
#include "specpoly/solver/config.hpp"

namespace specpoly {

// A query expressed in the triangle's local frame: origin p0, lengths divided by `scale` (the
// longest edge), normals divided by the longest vertex normal. Working here keeps every quantity
// of order one for a 1e-4 triangle seen from 1e3 away (METHOD.md section 3.5).
struct LocalVertex {
    Vec3 origin;
    double scale = 1.0;
    Vec3 e1, e2;          // p1 - p0, p2 - p0
    Vec3 n0, dn1, dn2;    // n(u, v) = n0 + u dn1 + v dn2
    Vec3 g;               // geometric normal, oriented like n0 + n1 + n2
    Vec3 a, b;            // endpoints (previous and next neighbour)
    Vec3 d;               // (b - a) / scale, computed from the inputs directly
    double eta_a = 1.0, eta_b = 1.0;  // index of the medium on a's side and on b's side
    bool reflect = true;

    [[nodiscard]] Vec3 position(double u, double v) const { return u * e1 + v * e2; }
    [[nodiscard]] Vec3 normal(double u, double v) const { return n0 + u * dn1 + v * dn2; }
    [[nodiscard]] Vec3 world_position(double u, double v) const { return origin + scale * position(u, v); }
};

// Builds the local query and applies the side condition: R needs a and b on the same side of
// the geometric plane, T on opposite sides. Returns false (no path can exist) otherwise, or when
// an endpoint lies on the plane (within kSideTolerance). `type` is 'R' or 'T'.
[[nodiscard]] inline bool make_local_vertex(char type, const Triangle &tri, const Vec3 &a, const Vec3 &b,
                                            LocalVertex &q) {
    const double scale = longest_edge(tri);
    const double inv = 1.0 / scale;
    const LocalTriangle l = to_local(tri, tri.p[0], inv);
    q.origin = tri.p[0];
    q.scale = scale;
    q.e1 = l.e1;
    q.e2 = l.e2;
    q.n0 = l.n0;
    q.dn1 = l.dn1;
    q.dn2 = l.dn2;
    q.g = l.g;
    q.a = inv * (a - tri.p[0]);
    q.b = inv * (b - tri.p[0]);
    q.d = inv * (b - a);
    const double sa = dot(q.a, q.g), sb = dot(q.b, q.g);
    if (!(std::fabs(sa) > kSideTolerance * std::max(1.0, norm(q.a))) || !(std::fabs(sb) > kSideTolerance * std::max(1.0, norm(q.b))))
        return false;  // an endpoint on the plane (within kSideTolerance)
    q.reflect = (type == 'R');
    const bool same_side = (sa > 0.0) == (sb > 0.0);
    if (q.reflect != same_side) return false;
    if (q.reflect) {
        q.eta_a = q.eta_b = 1.0;  // the law only needs their ratio
    } else {
        q.eta_a = sa > 0.0 ? 1.0 : tri.eta;
        q.eta_b = sb > 0.0 ? 1.0 : tri.eta;
    }
    return true;
}

// |normalize(h) x normalize(n)| at (u, v); +inf where it is undefined (an endpoint on the
// vertex, h = 0, or n = 0).
[[nodiscard]] inline double law_residual(const LocalVertex &q, double u, double v) {
    const Vec3 x = q.position(u, v);
    const Vec3 wa = normalize(q.a - x), wb = normalize(q.b - x);
    const Vec3 h = q.eta_a * wa + q.eta_b * wb;
    const Vec3 n = q.normal(u, v);
    const double hl = norm(h), nl = norm(n);
    if (!(hl > 0.0) || !(nl > 0.0) || !(norm(q.a - x) > 0.0) || !(norm(q.b - x) > 0.0))
        return std::numeric_limits<double>::infinity();
    return norm(cross(h, n)) / (hl * nl);
}

// Newton's method on the exact, unsquared law: F(u, v) = ((h x n) . s1, (h x n) . s2) with
// h = eta_a w_a + eta_b w_b from unit directions and (s1, s2) spanning the plane normal to the
// starting normal; the analytic Jacobian uses d w / d u = -(I - w w^T) e1 / |x_end - x|.
// Runs at most `iterations` steps and stops once a step is below 1e-15 (barycentric). Returns
// false if the iteration produced a non-finite value or a singular Jacobian.
// F(u, v) = ((h x n) . s1, (h x n) . s2) and its Jacobian J (rows: F's components, columns: u,
// v). False where a direction is undefined (an endpoint on the vertex).
inline bool law_system(const LocalVertex &q, double u, double v, const Vec3 &s1, const Vec3 &s2, double (&f)[2],
                       double (&J)[2][2]) {
    const Vec3 x = q.position(u, v);
    const Vec3 da = q.a - x, db = q.b - x;
    const double la = norm(da), lb = norm(db);
    if (!(la > 0.0) || !(lb > 0.0)) return false;
    const Vec3 wa = (1.0 / la) * da, wb = (1.0 / lb) * db;
    const Vec3 wa_u = (1.0 / la) * (dot(wa, q.e1) * wa - q.e1);
    const Vec3 wa_v = (1.0 / la) * (dot(wa, q.e2) * wa - q.e2);
    const Vec3 wb_u = (1.0 / lb) * (dot(wb, q.e1) * wb - q.e1);
    const Vec3 wb_v = (1.0 / lb) * (dot(wb, q.e2) * wb - q.e2);
    const Vec3 h = q.eta_a * wa + q.eta_b * wb;
    const Vec3 h_u = q.eta_a * wa_u + q.eta_b * wb_u;
    const Vec3 h_v = q.eta_a * wa_v + q.eta_b * wb_v;
    const Vec3 n = q.normal(u, v);
    const Vec3 c = cross(h, n);
    const Vec3 c_u = cross(h_u, n) + cross(h, q.dn1);
    const Vec3 c_v = cross(h_v, n) + cross(h, q.dn2);
    f[0] = dot(c, s1);
    f[1] = dot(c, s2);
    J[0][0] = dot(c_u, s1);
    J[0][1] = dot(c_v, s1);
    J[1][0] = dot(c_u, s2);
    J[1][1] = dot(c_v, s2);
    return true;
}

inline bool newton_refine(const LocalVertex &q, double &u, double &v, int iterations) {
    Vec3 s1, s2;
    const Vec3 n_start = normalize(q.normal(u, v));
    if (!(norm(n_start) > 0.0)) return false;
    orthonormal_basis(n_start, s1, s2);
    for (int it = 0; it < iterations; ++it) {
        double f[2], J[2][2];
        if (!law_system(q, u, v, s1, s2, f, J)) return false;
        const double f1 = f[0], f2 = f[1];
        const double j11 = J[0][0], j12 = J[0][1], j21 = J[1][0], j22 = J[1][1];
        const double det = j11 * j22 - j12 * j21;
        if (!(std::fabs(det) > 0.0) || !std::isfinite(det)) return false;
        const double du = -(j22 * f1 - j12 * f2) / det;
        const double dv = -(-j21 * f1 + j11 * f2) / det;
        if (!std::isfinite(du) || !std::isfinite(dv)) return false;
        u += du;
        v += dv;
        if (std::max(std::fabs(du), std::fabs(dv)) < 1e-15) break;
    }
    return std::isfinite(u) && std::isfinite(v);
}

// Certified cone test (in the spirit of the Path Cuts bound, Wang et al. 2020) for one vertex,
// given unit directions whose convex cone contains every direction toward the previous
// neighbour (wa[0..na)) and toward the next one (wb[0..nb)), the indices there, and the vertex
// normals. Each set is bounded by a cone (axis: the normalized sum, half-angle: the widest
// member), so h = eta_a w_a + eta_b w_b lies in a ball around H = eta_a c_a + eta_b c_b of
// radius eta_a |chord_a| + eta_b |chord_b|: within angle theta_h of H. The interpolated normal
// lies in the convex cone of the vertex normals. No solution when, for each sign of H, the cap of
// half-angle theta_h around +-H lies beyond one of that cone's three side planes. Returns false
// (no claim) when a cone reaches 90 degrees or the normal cone is flat.
[[nodiscard]] inline bool cone_excludes_directions(const Vec3 *wa, int na, const Vec3 *wb, int nb, double eta_a,
                                                   double eta_b, const Vec3 (&normals)[3]) {
    Vec3 ca, cb;
    double cos_a, cos_b;
    if (!bounding_cone(wa, na, ca, cos_a) || !bounding_cone(wb, nb, cb, cos_b)) return false;
    const Vec3 H = eta_a * ca + eta_b * cb;
    const double radius =
        eta_a * std::sqrt(std::max(0.0, 2.0 - 2.0 * cos_a)) + eta_b * std::sqrt(std::max(0.0, 2.0 - 2.0 * cos_b));
    const double hl = norm(H);
    if (!(hl > radius)) return false;
    const Vec3 hh = (1.0 / hl) * H;
    const double sin_h = radius / hl;
    const Vec3 m[3] = {normalize(normals[0]), normalize(normals[1]), normalize(normals[2])};
    const double vol = dot(m[0], cross(m[1], m[2]));
    if (!(std::fabs(vol) > 1e-9)) return false;  // nearly flat cone: leave it to the solver
    const double orient = vol > 0.0 ? 1.0 : -1.0;
    double side_pos = 1.0, side_neg = 1.0;  // most negative signed distance of +H / -H
    for (int i = 0; i < 3; ++i) {
        const Vec3 e = normalize(orient * cross(m[i], m[(i + 1) % 3]));
        const double d = dot(e, hh);
        side_pos = std::min(side_pos, d);
        side_neg = std::min(side_neg, -d);
    }
    // 1e-9: rounding of the normalizations above, far below any geometric margin that matters
    const double limit = -sin_h - 1e-9;
    return side_pos < limit && side_neg < limit;
}

// The cone test for a single vertex: directions from the triangle to a point lie in the
// spherical triangle of the directions to its vertices.
[[nodiscard]] inline bool cone_excludes(const LocalVertex &q) {
    const Vec3 pv[3] = {Vec3{}, q.e1, q.e2};
    Vec3 wa[3], wb[3];
    for (int j = 0; j < 3; ++j) {
        wa[j] = normalize(q.a - pv[j]);
        wb[j] = normalize(q.b - pv[j]);
    }
    const Vec3 nv[3] = {q.n0, q.n0 + q.dn1, q.n0 + q.dn2};
    return cone_excludes_directions(wa, 3, wb, 3, q.eta_a, q.eta_b, nv);
}

// Inside (with tolerance) and law residual below tolerance; the side condition was applied by
// make_local_vertex. Writes the residual.
[[nodiscard]] inline bool admissible(const LocalVertex &q, double u, double v, const SolverConfig &cfg,
                                     double &residual) {
    const double tol = cfg.inside_tolerance;
    if (!(u >= -tol && v >= -tol && u + v <= 1.0 + tol)) return false;
    residual = law_residual(q, u, v);
    return residual <= cfg.residual_tolerance;
}

}  // namespace specpoly
