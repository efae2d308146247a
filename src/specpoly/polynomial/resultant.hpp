// Resultants with respect to u when one polynomial has u-degree 1 or 2: the cases of every
// single-vertex system (coplanarity is quadratic in u). Much cheaper than a Bezout determinant
// (no n x n expansion) and exact in the same sense: coefficient arithmetic only.
//
// F(u, v) = sum_{i<=nF} f_i(v) u^i, G(u, v) = g2 u^2 + g1(v) u + g0(v).
// Quadratic G with a constant, nonzero g2 (so division needs no fractions in v): reduce F modulo
// G to R1(v) u + R0(v); at the roots u1, u2 of G, F(u_k) = R1 u_k + R0, so
//     Res(G, F) = g2^nF F(u1) F(u2) = g2^(nF-1) (g2 R0^2 - g1 R0 R1 + g0 R1^2)
// using u1 u2 = g0/g2 and u1 + u2 = -g1/g2. The constant g2^(nF-1) does not move roots and is
// dropped. Linear G: Res(G, F) = sum_i f_i (-g0)^i g1^(nF-i), evaluated by homogeneous Horner.
#pragma once

#include <algorithm>

#include "specpoly/polynomial/poly1.hpp"

namespace specpoly {

// r(v) proportional to Res_u(G, F) (by the positive or negative constant g2^(nF-1)).
// g[0..2] with g[2].deg == 0 (a constant) and g[2].c[0] != 0; f[0..nF]. Requires the degrees of
// all products to fit in Cap.
template <int Cap, int CapIn>
constexpr void resultant_quadratic(const Poly1<CapIn> *g, const Poly1<CapIn> *f_in, int nF, Poly1<Cap> &r) {
    // nF <= 15
    Poly1<Cap> f[16];
    for (int i = 0; i <= nF; ++i) {
        f[i].deg = -1;
        add_product(f[i], 1.0, f_in[i], Poly1<1>::constant(1.0));
    }
    const double inv = 1.0 / g[2].c[0];
    for (int i = nF; i >= 2; --i) {
        // f -= (f_i / g2) u^(i-2) G
        add_product(f[i - 1], -inv, f[i], g[1]);
        add_product(f[i - 2], -inv, f[i], g[0]);
    }
    const Poly1<Cap> &R1 = f[1], &R0 = f[0];
    Poly1<Cap> t;  // R0 * R1 first, then scaled by g1
    add_product(t, 1.0, R0, R1);
    r.deg = -1;
    add_product(r, g[2].c[0], R0, R0);
    add_product(r, -1.0, g[1], t);
    Poly1<Cap> s;
    add_product(s, 1.0, R1, R1);
    add_product(r, 1.0, g[0], s);
}

// r(v) = Res_u(G, F) for G = g[1] u + g[0].
template <int Cap, int CapIn>
constexpr void resultant_linear(const Poly1<CapIn> *g, const Poly1<CapIn> *f, int nF, Poly1<Cap> &r) {
    Poly1<CapIn> minus_g0 = g[0];
    minus_g0 *= -1.0;
    Poly1<Cap> pw = Poly1<Cap>::constant(1.0);  // g1^(nF - i)
    r.deg = -1;
    add_product(r, 1.0, f[nF], Poly1<1>::constant(1.0));
    for (int i = nF - 1; i >= 0; --i) {
        Poly1<Cap> next_pw;
        add_product(next_pw, 1.0, pw, g[1]);
        pw = next_pw;
        Poly1<Cap> next;
        add_product(next, 1.0, r, minus_g0);
        add_product(next, 1.0, f[i], pw);
        r = next;
    }
}

}  // namespace specpoly
