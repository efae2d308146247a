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
// Refraction at vertex 1 (TR, TT) needs the rational square root of the next step of issue 3.
#pragma once

#include "specpoly/polynomial/poly2.hpp"
#include "specpoly/solver/chain.hpp"

namespace specpoly {

// The polynomials of an R-first two-vertex chain in (u1, v1), in q's local frame.
struct ReflectedMapping {
    VPoly2<3> dir;   // d~: the reflected direction at vertex 1 (unnormalized)
    Poly2<3> kappa;  // denominator of (u2, v2)
    Poly2<4> u2, v2; // numerators of (u2, v2)
    VPoly2<4> n2;    // kappa n2(u2, v2)
    VPoly2<4> next2; // kappa (x3 - x2)
};

// q.k == 2 and q.reflect[0]. Pure polynomial arithmetic: no allocation, no exceptions.
[[nodiscard]] inline ReflectedMapping reflected_mapping(const ChainQuery &q) {
    ReflectedMapping m;
    const VPoly2<1> x1 = VPoly2<1>::affine(q.p0[0], q.e1[0], q.e2[0]);
    const VPoly2<1> n1 = VPoly2<1>::affine(q.n0[0], q.dn1[0], q.dn2[0]);
    VPoly2<1> d = x1;  // x1 - x0
    d.x.c[0][0] -= q.a.x;
    d.y.c[0][0] -= q.a.y;
    d.z.c[0][0] -= q.a.z;
    const Poly2<2> nn = dot(n1, n1);
    const Poly2<2> dn = dot(d, n1);
    const Poly2<3> two_dn_x = (2.0 * dn) * n1.x, two_dn_y = (2.0 * dn) * n1.y, two_dn_z = (2.0 * dn) * n1.z;
    m.dir = {d.x * nn - two_dn_x, d.y * nn - two_dn_y, d.z * nn - two_dn_z};
    const Vec3 &f1 = q.e1[1], &f2 = q.e2[1];
    VPoly2<1> r = x1;  // x1 - q0
    r.x.c[0][0] -= q.p0[1].x;
    r.y.c[0][0] -= q.p0[1].y;
    r.z.c[0][0] -= q.p0[1].z;
    m.kappa = -1.0 * dot(m.dir, cross(f1, f2));
    m.u2 = -1.0 * dot(m.dir, cross(r, f2));
    // f1 x r = -(r x f1)
    m.v2 = dot(m.dir, cross(r, f1));
    auto affine_in = [&](const Vec3 &c0, const Vec3 &c1, const Vec3 &c2) {
        // kappa c0 + u~ c1 + v~ c2
        VPoly2<4> out;
        const Poly2<4> k4 = m.kappa + Poly2<4>{};
        out.x = k4 * Poly2<0>::linear(c0.x, 0, 0) + m.u2 * Poly2<0>::linear(c1.x, 0, 0) + m.v2 * Poly2<0>::linear(c2.x, 0, 0);
        out.y = k4 * Poly2<0>::linear(c0.y, 0, 0) + m.u2 * Poly2<0>::linear(c1.y, 0, 0) + m.v2 * Poly2<0>::linear(c2.y, 0, 0);
        out.z = k4 * Poly2<0>::linear(c0.z, 0, 0) + m.u2 * Poly2<0>::linear(c1.z, 0, 0) + m.v2 * Poly2<0>::linear(c2.z, 0, 0);
        return out;
    };
    m.n2 = affine_in(q.n0[1], q.dn1[1], q.dn2[1]);
    m.next2 = affine_in(q.b - q.p0[1], -f1, -f2);
    return m;
}

}  // namespace specpoly

namespace specpoly {

// Coplanarity at vertex 2 in the endpoint-difference form, ((-d~) x (x3 - x1)) . N2 (degree 8).
[[nodiscard]] inline Poly2<8> coplanarity_at_second(const ChainQuery &q, const ReflectedMapping &m) {
    const VPoly2<1> x1 = VPoly2<1>::affine(q.p0[0], q.e1[0], q.e2[0]);
    const VPoly2<1> span = constant_minus(q.b, x1);
    VPoly2<4> c = cross(m.dir, span);
    c *= -1.0;
    return dot(c, m.n2);
}

// Product-form reflection law at vertex 2 with tangent t = N2 x e (degree 15). As at a single
// vertex (single.cpp), e should be close to the normal of the plane of incidence.
[[nodiscard]] inline Poly2<15> product_law_at_second(const ReflectedMapping &m, const Vec3 &e) {
    VPoly2<3> prev = m.dir;
    prev *= -1.0;
    const VPoly2<4> t = cross(m.n2, e);
    return dot(prev, m.n2) * dot(m.next2, t) + dot(prev, t) * dot(m.next2, m.n2);
}

// Squared Snell magnitude law at vertex 2 (degree 22), eta on each side of triangle 2.
[[nodiscard]] inline Poly2<22> square_law_at_second(const ChainQuery &q, const ReflectedMapping &m) {
    const VPoly2<7> pn = cross(m.dir, m.n2);
    const VPoly2<8> nn = cross(m.next2, m.n2);
    const double ep = q.eta_prev[1], en = q.eta_next[1];
    return (ep * ep) * (dot(m.next2, m.next2) * dot(pn, pn)) - (en * en) * (dot(m.dir, m.dir) * dot(nn, nn));
}

}  // namespace specpoly
