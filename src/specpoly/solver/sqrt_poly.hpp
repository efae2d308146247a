// Polynomials with one square root, a + s b with s = sqrt(beta): the algebra of refraction at the
// first vertex of a two-vertex chain (TT), kept exact, and bounds of such values on a piece.
//
// With d = x1 - x0, n = n1 and eta' = eta_prev / eta_next at vertex 1, the refracted direction
// scaled by |d| |n|^2 is d~ = eta' (d |n|^2 - (d . n) n) + sigma s n with s = sqrt(beta),
// beta = |d|^2 |n|^2 - eta'^2 (|d|^2 |n|^2 - (d . n)^2), sigma = +-1 the
// crossing side (pair.cpp searches each).
// Every later quantity is then a + s b with polynomials a, b (s^2 = beta reduces higher powers):
// the same degrees as after a reflection, counting s as degree 2.
#pragma once

#include <algorithm>

#include "specpoly/math/rounding.hpp"
#include "specpoly/math/vec3.hpp"
#include "specpoly/polynomial/bernstein.hpp"
#include "specpoly/polynomial/poly2.hpp"

namespace specpoly {

template <int D>
struct SPoly {
    static constexpr int degree = D;
    Poly2<D> a;
    Poly2<(D >= 2 ? D - 2 : 0)> b;
};
template <int D>
struct SVec {
    SPoly<D> x, y, z;
};

template <int A, int B>
SPoly<A + B> smul(const SPoly<A> &x, const SPoly<B> &y, const Poly2<4> &beta) {
    SPoly<A + B> r;
    r.a = x.a * y.a + beta * (x.b * y.b);
    r.b = x.a * y.b + x.b * y.a;
    return r;
}
template <int P, int B>
SPoly<P + B> pmul(const Poly2<P> &p, const SPoly<B> &y) {
    return {p * y.a, p * y.b};
}
template <int A, int B>
SPoly<std::max(A, B)> operator+(const SPoly<A> &x, const SPoly<B> &y) {
    return {x.a + y.a, x.b + y.b};
}
template <int A, int B>
SPoly<std::max(A, B)> operator-(const SPoly<A> &x, const SPoly<B> &y) {
    return {x.a - y.a, x.b - y.b};
}
template <int A>
SPoly<A> operator*(double c, SPoly<A> x) {
    x.a *= c;
    x.b *= c;
    return x;
}
template <int A, int B>
SPoly<A + B> sdot(const SVec<A> &x, const SVec<B> &y, const Poly2<4> &beta) {
    return smul(x.x, y.x, beta) + smul(x.y, y.y, beta) + smul(x.z, y.z, beta);
}
template <int A, int B>
SVec<A + B> scross(const SVec<A> &x, const SVec<B> &y, const Poly2<4> &beta) {
    return {smul(x.y, y.z, beta) - smul(x.z, y.y, beta), smul(x.z, y.x, beta) - smul(x.x, y.z, beta),
            smul(x.x, y.y, beta) - smul(x.y, y.x, beta)};
}
template <int A, int P>
SVec<A + P> scross(const SVec<A> &x, const VPoly2<P> &y) {
    return {pmul(y.z, x.y) - pmul(y.y, x.z), pmul(y.x, x.z) - pmul(y.z, x.x), pmul(y.y, x.x) - pmul(y.x, x.y)};
}
template <int A, int P>
SPoly<A + P> sdot(const SVec<A> &x, const VPoly2<P> &y) {
    return pmul(y.x, x.x) + pmul(y.y, x.y) + pmul(y.z, x.z);
}
template <int A>
SPoly<A> sdot(const SVec<A> &x, const Vec3 &c) {
    return c.x * x.x + c.y * x.y + c.z * x.z;
}

// Bounds of a + s b on the unit triangle, s in sr.
template <int D>
struct SBounds {
    Bernstein2<D> a;
    Bernstein2<(D >= 2 ? D - 2 : 0)> b;
    explicit SBounds(const SPoly<D> &p) : a(p.a), b(p.b) {}
    [[nodiscard]] Range range(Range sr) const { return a.range() + b.range() * sr; }
};

// Bounds of a + s b through the tangent of the square root at the piece's centroid: with
// l = s_c + (beta - beta_c) / (2 s_c) (a polynomial), a + s b = (a + l b) + (s - l) b, and the
// first term's Bernstein range is free of the cancellation between a and s b that makes
// interval arithmetic on a + [s] [b] useless where both are large; the remainder s - l is
// O(h^2) on a piece of size h (Taylor: sqrt(1 + x) - 1 - x / 2 in [-x^2 / (8 (1 + x_lo)^1.5), 0]).
template <int D>
struct LinBounds {
    Bernstein2<D + 2> g;
    Bernstein2<(D >= 2 ? D - 2 : 0)> b;
    LinBounds(const SPoly<D> &p, const Poly2<4> &ell) : g(p.a + ell * p.b), b(p.b) {}
    [[nodiscard]] Range range(Range rs) const { return g.range() + b.range() * rs; }
};

// Range of a + s b on the piece: through the tangent l when beta > 0 there, else by intervals.
template <int D>
Range srange(const SPoly<D> &p, bool lin, const Poly2<4> &ell, Range rs, Range sr) {
    if (lin) return LinBounds<D>(p, ell).range(rs);
    return SBounds<D>(p).range(sr);
}

}  // namespace specpoly
