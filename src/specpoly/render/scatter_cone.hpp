// Cones of directions: how a specular vertex maps a cone of incoming directions, through a cone
// of shading normals, to a cone bounding every outgoing direction the law allows (METHOD.md
// section 2). The light-side beams (beams.hpp) chain these bounds from the light to the
// receiver-side triangle.
//
// The bounds are Lipschitz arguments on the sphere. For a fixed normal m the law is a map
// d -> w of the incoming propagation direction d; it commutes with rotations, so for a normal
// n = R m (R a rotation by gamma = angle(n, m)) w(d, n) = R w(R^-1 d, m), and
//     angle(w(d, n), w(c, m)) <= gamma + L angle(R^-1 d, d) + L angle(d, c) <= (1 + L) beta + L alpha
// for d within alpha of the cone's axis c and n within beta of m, where L is the map's largest
// stretch over the incidence angles concerned (a rotation by gamma moves any vector by at most
// gamma). Reflection stretches nothing (L = 1, the bound alpha + 2 beta). Refraction keeps the
// component of w tangential to n at r = eta_i / eta_t times that of d, on either side of the
// shading plane: w = r d_t +- sqrt(1 - r^2 |d_t|^2) n. Each sign is a smooth map across grazing
// incidence (d_t is continuous there); its stretch is r across the plane of incidence and
// r |cos psi| / sqrt(1 - r^2 sin^2 psi) within it (psi = angle(d, n)), at most r when r <= 1 and
// growing without bound towards the critical angle when r > 1. There a second bound holds,
// free of the stretch: two unit vectors w, e on one side of the plane whose tangential parts
// differ by delta satisfy |w - e|^2 <= delta^2 + 2 delta (their normal parts sqrt(1 - |.|^2)
// differ by at most sqrt(2 delta)), and the tangential parts of the refracted directions differ
// by at most r times the chord between the incoming ones. The smaller bound is used. METHOD.md
// admits both signs wherever the geometric sides are right, so both are returned; the caller
// keeps those that reach the required side.
#pragma once

#include <algorithm>
#include <cmath>

#include "specpoly/math/cone.hpp"
#include "specpoly/math/constants.hpp"
#include "specpoly/math/vec3.hpp"

namespace specpoly {

// A circular cone of unit directions: unit axis and half-angle in [0, pi] (pi: every direction).
struct DirCone {
    Vec3 axis{0.0, 0.0, 1.0};
    double half = kPi;
    [[nodiscard]] bool bounded() const { return half < kPi; }
};

// The cone bounding v[0..n) (math/cone.hpp), or the unbounded cone when it reaches 90 degrees or
// a vector is zero.
[[nodiscard]] inline DirCone cone_of_vectors(const Vec3 *v, int n) {
    DirCone c;
    double cos_half;
    if (bounding_cone(v, n, c.axis, cos_half)) c.half = std::acos(std::min(1.0, cos_half)) + kAngleSlack;
    return c;
}

// The angle between two unit vectors, robust near 0 and pi.
[[nodiscard]] inline double angle_between(const Vec3 &a, const Vec3 &b) {
    return std::atan2(norm(cross(a, b)), dot(a, b));
}

// True when the cones may share a direction.
[[nodiscard]] inline bool cones_meet(const DirCone &a, const DirCone &b) {
    if (a.half + b.half >= kPi) return true;
    return angle_between(a.axis, b.axis) <= a.half + b.half + kAngleSlack;
}

// True when some direction of the cone points strictly to the side s g (g a unit plane normal,
// s = +-1) of a plane.
[[nodiscard]] inline bool cone_reaches_side(const DirCone &c, const Vec3 &g, int s) {
    if (c.half >= kHalfPi) return true;
    return angle_between(c.axis, static_cast<double>(s) * g) < kHalfPi + c.half + kAngleSlack;
}

// The widening of the normal cone that covers the residual tolerance of an admissible path
// (|normalize(h) x normalize(n)| <= 1e-9: h is parallel to a normal within 1e-9 rad of n).
inline constexpr double kResidualAngle = 1e-8;

// Bounds on the outgoing directions at a vertex with incoming propagation directions in `in`
// and unit shading normals in `normal` (either orientation). A reflection writes one cone; a
// refraction from index eta_i into eta_t writes the two branches (outgoing on the normal's side,
// then against it), or none when every direction of `in` is totally reflected. A cone that
// cannot be bounded is written unbounded. Returns the number of cones written.
[[nodiscard]] inline int scatter_cones(const DirCone &in, const DirCone &normal, bool reflect, double eta_i, double eta_t,
                                       DirCone (&out)[2]) {
    const double alpha = in.half, beta = normal.half + kResidualAngle;
    if (!(alpha < kHalfPi) || !(beta < kHalfPi)) {
        out[0] = DirCone{};
        return 1;
    }
    const Vec3 &c = in.axis, &m = normal.axis;
    const double cm = dot(c, m);
    if (reflect) {
        out[0].axis = normalize(c - (2.0 * cm) * m);
        out[0].half = std::min(kPi, alpha + 2.0 * beta + kAngleSlack);
        return 1;
    }
    const double r = eta_i / eta_t;
    // the range of sin(psi), psi = angle(d, n), over the two cones
    const double phi = angle_between(c, m), lo = std::max(0.0, phi - alpha - beta), hi = std::min(kPi, phi + alpha + beta);
    const double s_min = std::min(std::sin(lo), std::sin(hi)) - 1e-12;
    const double s_max = (lo <= kHalfPi && hi >= kHalfPi) ? 1.0 : std::max(std::sin(lo), std::sin(hi)) + 1e-12;
    if (r * s_min >= 1.0 + 1e-9) return 0;  // totally reflected everywhere
    // The reference direction: the axis refracted, or where the axis itself is totally reflected
    // the grazing direction along its tangential part (at `offset` from it).
    const Vec3 ct = c - cm * m;
    Vec3 wt = r * ct;
    const double lt = norm(wt), offset = std::max(0.0, lt - 1.0);
    if (lt > 1.0) wt = (1.0 / lt) * wt;
    const double wn = std::sqrt(std::max(0.0, 1.0 - dot(wt, wt)));
    // the bound free of the stretch, then the Lipschitz one where the critical angle is out of reach
    const double delta = 2.0 * r * std::sin(0.5 * (alpha + beta)) + offset + 1e-12;
    double half = beta + 2.0 * std::asin(std::min(1.0, 0.5 * std::sqrt(delta * delta + 2.0 * delta)));
    if (r * s_max < 1.0) {
        const double L = r <= 1.0 ? r : std::max(r, r * std::sqrt(std::max(0.0, 1.0 - s_max * s_max)) / std::sqrt(1.0 - r * r * s_max * s_max));
        half = std::min(half, L * alpha + (1.0 + L) * beta);
    }
    half = std::min(kPi, half + kAngleSlack);
    out[0] = {normalize(wt + wn * m), half};
    out[1] = {normalize(wt - wn * m), half};
    return 2;
}

}  // namespace specpoly
