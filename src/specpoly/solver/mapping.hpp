// Rational coordinate mapping between consecutive vertices and the bivariate system of a
// two-vertex chain (METHOD.md section 3.2; Fan et al. 2024, "Variable reduction").
//
// Vertex 1 at (u1, v1) is x1 = p0 + u1 e1 + v1 e2 with interpolated normal n1. The exactly
// reflected direction, scaled by |n1|^2 |x1 - x0| to stay polynomial,
//     d~ = d |n1|^2 - 2 (d . n1) n1,   d = x1 - x0            (degree 3 in u1, v1),
// traced into the plane of triangle 2 by Cramer's rule (Moller-Trumbore) gives
//     u2 = u~ / kappa,  v2 = v~ / kappa,
//     kappa = -d~ . (f1 x f2),  u~ = -d~ . (r x f2),  v~ = -d~ . (f1 x r),  r = x1 - q0
// (degrees 3, 4, 4) for triangle 2 = (q0, f1, f2). Every constraint at vertex 2 is homogeneous
// in x2's numerator form, so the denominators never appear: with
//     N2 = kappa m0 + u~ dm1 + v~ dm2             (n2 times kappa, degree 4),
//     D2 = kappa (x3 - q0) - u~ f1 - v~ f2        ((x3 - x2) times kappa, degree 4),
// and the previous direction at vertex 2 along -d~ (x1 - x2 = -t d~), coplanarity in the
// endpoint-difference form and the product (R) or squared-magnitude (T) law at vertex 2 are
//     C2 = ((-d~) x (x3 - x1)) . N2                                   (degree 8),
//     P2 = ((-d~) . N2)(D2 . t) + ((-d~) . t)(D2 . N2), t = N2 x e    (degree 15),
//     S2 = eta_p^2 |D2|^2 |d~ x N2|^2 - eta_n^2 |d~|^2 |D2 x N2|^2      (degree 22).
// A solution of the chain is a common root (u1, v1) of C2 and P2 (or S2) inside triangle 1 whose
// image (u2, v2) is inside triangle 2; the mapping makes vertex 1's law hold by construction.
// Only reflection at vertex 1 maps rationally: refraction there (TT) carries a square root,
// which pair.cpp keeps exact.
#pragma once

#include <algorithm>
#include <cmath>

#include "specpoly/polynomial/poly2.hpp"
#include "specpoly/solver/chain.hpp"

namespace specpoly {

// The polynomials of a two-vertex chain in (u1, v1), in q's local frame, for a direction at
// vertex 1 of degree DD (3 for reflection).
template <int DD>
struct Mapping {
    VPoly2<DD> dir;       // d~: the scattered direction at vertex 1 (unnormalized)
    Poly2<DD> kappa;      // denominator of (u2, v2)
    Poly2<DD + 1> u2, v2; // numerators of (u2, v2)
    VPoly2<DD + 1> n2;    // kappa n2(u2, v2)
    VPoly2<DD + 1> next2; // kappa (x3 - x2)
};
using ReflectedMapping = Mapping<3>;

namespace detail {

// Fills kappa, u2, v2, n2 and next2 of m from m.dir (Cramer's rule against triangle 2's plane).
template <int DD>
void trace_into_second(const ChainQuery &q, Mapping<DD> &m) {
    const VPoly2<1> x1 = VPoly2<1>::affine(q.p0[0], q.e1[0], q.e2[0]);
    const Vec3 &f1 = q.e1[1], &f2 = q.e2[1];
    VPoly2<1> r = x1;  // x1 - q0
    r.x.c[0][0] -= q.p0[1].x;
    r.y.c[0][0] -= q.p0[1].y;
    r.z.c[0][0] -= q.p0[1].z;
    m.kappa = -1.0 * dot(m.dir, cross(f1, f2));
    m.u2 = -1.0 * dot(m.dir, cross(r, f2));
    m.v2 = dot(m.dir, cross(r, f1));  // f1 x r = -(r x f1)
    auto affine_in = [&](const Vec3 &c0, const Vec3 &c1, const Vec3 &c2) {
        // kappa c0 + u~ c1 + v~ c2
        const Poly2<DD + 1> k = m.kappa + Poly2<DD + 1>{};
        VPoly2<DD + 1> out;
        out.x = c0.x * k + c1.x * m.u2 + c2.x * m.v2;
        out.y = c0.y * k + c1.y * m.u2 + c2.y * m.v2;
        out.z = c0.z * k + c1.z * m.u2 + c2.z * m.v2;
        return out;
    };
    m.n2 = affine_in(q.n0[1], q.dn1[1], q.dn2[1]);
    m.next2 = affine_in(q.b - q.p0[1], -f1, -f2);
}

}  // namespace detail

// q.k == 2 and q.reflect[0]. Pure polynomial arithmetic: no allocation, no exceptions.
[[nodiscard]] inline ReflectedMapping reflected_mapping(const ChainQuery &q) {
    ReflectedMapping m;
    const VPoly2<1> x1 = VPoly2<1>::affine(q.p0[0], q.e1[0], q.e2[0]);
    const VPoly2<1> n1 = VPoly2<1>::affine(q.n0[0], q.dn1[0], q.dn2[0]);
    VPoly2<1> d = constant_minus(q.a, x1);  // x1 - x0
    d *= -1.0;
    const Poly2<2> nn = dot(n1, n1);
    const Poly2<2> dn = dot(d, n1);
    m.dir = {d.x * nn - (2.0 * dn) * n1.x, d.y * nn - (2.0 * dn) * n1.y, d.z * nn - (2.0 * dn) * n1.z};
    detail::trace_into_second(q, m);
    return m;
}

}  // namespace specpoly

namespace specpoly {

// Coplanarity at vertex 2 in the endpoint-difference form, ((-d~) x (x3 - x1)) . N2
// (degree 2 DD + 2: 8 after a reflection).
template <int DD>
[[nodiscard]] Poly2<2 * DD + 2> coplanarity_at_second(const ChainQuery &q, const Mapping<DD> &m) {
    const VPoly2<1> x1 = VPoly2<1>::affine(q.p0[0], q.e1[0], q.e2[0]);
    const VPoly2<1> span = constant_minus(q.b, x1);
    VPoly2<DD + 1> c = cross(m.dir, span);
    c *= -1.0;
    return dot(c, m.n2);
}

// Product-form reflection law at vertex 2 with tangent t = N2 x e (degree 4 DD + 3: 15 after a
// reflection). As at a single vertex (single.cpp), e should be close to the normal of the plane
// of incidence.
template <int DD>
[[nodiscard]] Poly2<4 * DD + 3> product_law_at_second(const Mapping<DD> &m, const Vec3 &e) {
    VPoly2<DD> prev = m.dir;
    prev *= -1.0;
    const VPoly2<DD + 1> t = cross(m.n2, e);
    return dot(prev, m.n2) * dot(m.next2, t) + dot(prev, t) * dot(m.next2, m.n2);
}

// Squared Snell magnitude law at vertex 2 (degree 6 DD + 4: 22 after a reflection), eta on
// each side of triangle 2.
template <int DD>
[[nodiscard]] Poly2<6 * DD + 4> square_law_at_second(const ChainQuery &q, const Mapping<DD> &m) {
    const VPoly2<2 * DD + 1> pn = cross(m.dir, m.n2);
    const VPoly2<2 * DD + 2> nn = cross(m.next2, m.n2);
    const double ep = q.eta_prev[1], en = q.eta_next[1];
    return (ep * ep) * (dot(m.next2, m.next2) * dot(pn, pn)) - (en * en) * (dot(m.dir, m.dir) * dot(nn, nn));
}

}  // namespace specpoly
