// Bivariate polynomials of fixed total degree D in (u, v), and 3-vectors of them.
//
// The degree is a template parameter so that products have compile-time sizes
// (Poly2<A> * Poly2<B> -> Poly2<A+B>) and the constraint builders of the solver unroll fully.
// Coefficient c[i][j] multiplies u^i v^j; entries with i + j > D are always zero.
#pragma once

#include <algorithm>
#include <cmath>

#include "specpoly/math/constants.hpp"
#include "specpoly/math/vec3.hpp"
#include "specpoly/polynomial/poly1.hpp"

namespace specpoly {

template <int D>
struct Poly2 {
    static_assert(D >= 0);
    static constexpr int degree = D;
    double c[D + 1][D + 1] = {};

    // c0 + cu u + cv v (only for D >= 1).
    [[nodiscard]] static constexpr Poly2 linear(double c0, double cu, double cv) {
        Poly2 p;
        p.c[0][0] = c0;
        if constexpr (D >= 1) {
            p.c[1][0] = cu;
            p.c[0][1] = cv;
        }
        return p;
    }

    [[nodiscard]] constexpr double operator()(double u, double v) const {
        double r = 0.0;
        for (int i = D; i >= 0; --i) {
            double row = 0.0;
            for (int j = D - i; j >= 0; --j) row = row * v + c[i][j];
            r = r * u + row;
        }
        return r;
    }

    // Sum of |c_ij| |u|^i |v|^j: the rounding scale of operator().
    [[nodiscard]] constexpr double abs_sum(double u, double v) const {
        const double au = std::fabs(u), av = std::fabs(v);
        double r = 0.0;
        for (int i = D; i >= 0; --i) {
            double row = 0.0;
            for (int j = D - i; j >= 0; --j) row = row * av + std::fabs(c[i][j]);
            r = r * au + row;
        }
        return r;
    }

    [[nodiscard]] constexpr double max_abs_coefficient() const {
        double m = 0.0;
        for (int i = 0; i <= D; ++i)
            for (int j = 0; j <= D - i; ++j) m = std::max(m, std::fabs(c[i][j]));
        return m;
    }

    constexpr Poly2 &operator*=(double s) {
        for (int i = 0; i <= D; ++i)
            for (int j = 0; j <= D - i; ++j) c[i][j] *= s;
        return *this;
    }

    // The coefficient of u^i as a polynomial in v (structural degree D - i).
    template <int Cap>
    [[nodiscard]] constexpr Poly1<Cap> coefficient_in_u(int i) const {
        static_assert(Cap >= D + 1);
        Poly1<Cap> p;
        if (i > D) return p;
        p.deg = D - i;
        for (int j = 0; j <= D - i; ++j) p.c[j] = c[i][j];
        return p;
    }

    // The polynomial in u obtained by fixing v (degree D in u).
    template <int Cap>
    [[nodiscard]] constexpr Poly1<Cap> at_v(double v) const {
        static_assert(Cap >= D + 1);
        Poly1<Cap> p;
        p.deg = D;
        for (int i = 0; i <= D; ++i) {
            double row = 0.0;
            for (int j = D - i; j >= 0; --j) row = row * v + c[i][j];
            p.c[i] = row;
        }
        return p;
    }
};

template <int A, int B>
[[nodiscard]] constexpr Poly2<A + B> operator*(const Poly2<A> &a, const Poly2<B> &b) {
    Poly2<A + B> r;
    for (int i = 0; i <= A; ++i)
        for (int j = 0; j <= A - i; ++j) {
            const double aij = a.c[i][j];
            for (int k = 0; k <= B; ++k)
                for (int l = 0; l <= B - k; ++l) r.c[i + k][j + l] += aij * b.c[k][l];
        }
    return r;
}

template <int A, int B>
[[nodiscard]] constexpr Poly2<std::max(A, B)> operator+(const Poly2<A> &a, const Poly2<B> &b) {
    Poly2<std::max(A, B)> r;
    for (int i = 0; i <= A; ++i)
        for (int j = 0; j <= A - i; ++j) r.c[i][j] += a.c[i][j];
    for (int i = 0; i <= B; ++i)
        for (int j = 0; j <= B - i; ++j) r.c[i][j] += b.c[i][j];
    return r;
}

template <int A, int B>
[[nodiscard]] constexpr Poly2<std::max(A, B)> operator-(const Poly2<A> &a, const Poly2<B> &b) {
    Poly2<std::max(A, B)> r;
    for (int i = 0; i <= A; ++i)
        for (int j = 0; j <= A - i; ++j) r.c[i][j] += a.c[i][j];
    for (int i = 0; i <= B; ++i)
        for (int j = 0; j <= B - i; ++j) r.c[i][j] -= b.c[i][j];
    return r;
}

template <int D>
[[nodiscard]] constexpr Poly2<D> operator*(double s, Poly2<D> a) {
    a *= s;
    return a;
}

// True when the quadratic P provably keeps one sign on the triangle u, v >= -margin,
// u + v <= 1 + margin: its Bernstein coefficients there (vertex values, and 2 f(midpoint) minus
// the mean of the edge's end values) all exceed the rounding bound with the same sign. By the
// convex hull property P then has no zero on the triangle. `term_scale` bounds the size of the
// products P's coefficients were summed from: a P that should vanish identically has rounding
// noise of that size, which must not pass for a sign.
[[nodiscard]] inline bool sign_certain_on_triangle(const Poly2<2> &P, double margin, double term_scale) {
    const double lo = -margin, hi = 1.0 + 2.0 * margin;
    const double f0 = P(lo, lo), f1 = P(hi, lo), f2 = P(lo, hi);
    const double m01 = P(0.5 * (lo + hi), lo), m02 = P(lo, 0.5 * (lo + hi)), m12 = P(0.5 * (hi + lo), 0.5 * (hi + lo));
    const double b[6] = {f0, f1, f2, 2.0 * m01 - 0.5 * (f0 + f1), 2.0 * m02 - 0.5 * (f0 + f2), 2.0 * m12 - 0.5 * (f1 + f2)};
    const double tol = 64.0 * kEps * std::max(P.abs_sum(hi, hi), term_scale);
    bool pos = true, neg = true;
    for (double x : b) {
        pos = pos && x > tol;
        neg = neg && x < -tol;
    }
    return pos || neg;
}

// A 3-vector whose components are Poly2<D>: positions, normals and differences of a vertex.
template <int D>
struct VPoly2 {
    Poly2<D> x, y, z;

    // p0 + u e1 + v e2, the affine map of barycentric coordinates (D = 1).
    [[nodiscard]] static constexpr VPoly2 affine(const Vec3 &p0, const Vec3 &e1, const Vec3 &e2) {
        static_assert(D >= 1);
        return {Poly2<D>::linear(p0.x, e1.x, e2.x), Poly2<D>::linear(p0.y, e1.y, e2.y),
                Poly2<D>::linear(p0.z, e1.z, e2.z)};
    }
    constexpr VPoly2 &operator*=(double s) {
        x *= s;
        y *= s;
        z *= s;
        return *this;
    }
};

// c - p for a constant vector c.
template <int D>
[[nodiscard]] constexpr VPoly2<D> constant_minus(const Vec3 &c, const VPoly2<D> &p) {
    VPoly2<D> r = p;
    r *= -1.0;
    r.x.c[0][0] += c.x;
    r.y.c[0][0] += c.y;
    r.z.c[0][0] += c.z;
    return r;
}

template <int A, int B>
[[nodiscard]] constexpr Poly2<A + B> dot(const VPoly2<A> &a, const VPoly2<B> &b) {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

template <int A, int B>
[[nodiscard]] constexpr VPoly2<A + B> cross(const VPoly2<A> &a, const VPoly2<B> &b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

// Products with a constant vector keep the degree (no polynomial multiplication needed).
template <int A>
[[nodiscard]] constexpr Poly2<A> dot(const VPoly2<A> &a, const Vec3 &b) {
    return b.x * a.x + b.y * a.y + b.z * a.z;
}

template <int A>
[[nodiscard]] constexpr VPoly2<A> cross(const VPoly2<A> &a, const Vec3 &b) {
    return {b.z * a.y - b.y * a.z, b.x * a.z - b.z * a.x, b.y * a.x - b.x * a.y};
}

}  // namespace specpoly
