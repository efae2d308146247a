// Univariate polynomials with fixed capacity, coefficients in increasing degree.
//
// `Poly1<Cap>` stores at most Cap coefficients (degree <= Cap - 1) inline. `deg` is the
// structural degree: the largest index that may be nonzero. Arithmetic keeps structural degrees
// exact (deg(a*b) = deg a + deg b) instead of trimming tiny values, so terms that must cancel
// (METHOD.md section 3.5) never appear above the degree bound in the first place.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>

namespace specpoly {

template <int Cap>
struct Poly1 {
    static_assert(Cap >= 1);
    static constexpr int capacity = Cap;
    // Only c[0..deg] is meaningful; the rest is left uninitialised on purpose (the solver builds
    // thousands of these per query, and zero-filling them was measurable).
    std::array<double, Cap> c;
    int deg = -1;  // -1: the zero polynomial

    [[nodiscard]] static constexpr Poly1 zero() { return Poly1{}; }
    [[nodiscard]] static constexpr Poly1 constant(double a) {
        Poly1 p;
        p.c[0] = a;
        p.deg = 0;
        return p;
    }

    // Horner evaluation.
    [[nodiscard]] constexpr double operator()(double x) const {
        double r = 0.0;
        for (int i = deg; i >= 0; --i) r = r * x + c[i];
        return r;
    }

    // Value and first derivative together (one Horner pass).
    constexpr void eval_with_derivative(double x, double &value, double &derivative) const {
        double p = 0.0, dp = 0.0;
        for (int i = deg; i >= 0; --i) {
            dp = dp * x + p;
            p = p * x + c[i];
        }
        value = p;
        derivative = dp;
    }

    // Sum of |c_i| |x|^i: the scale against which the rounding error of operator() is measured.
    [[nodiscard]] constexpr double abs_sum(double x) const {
        const double ax = std::fabs(x);
        double r = 0.0;
        for (int i = deg; i >= 0; --i) r = r * ax + std::fabs(c[i]);
        return r;
    }

    [[nodiscard]] constexpr double max_abs_coefficient() const {
        double m = 0.0;
        for (int i = 0; i <= deg; ++i) m = std::max(m, std::fabs(c[i]));
        return m;
    }

    [[nodiscard]] constexpr Poly1 derivative() const {
        Poly1 d;
        d.deg = deg - 1;
        for (int i = 1; i <= deg; ++i) d.c[i - 1] = i * c[i];
        return d;
    }

    constexpr Poly1 &operator*=(double s) {
        for (int i = 0; i <= deg; ++i) c[i] *= s;
        return *this;
    }
};

// r += s * a * b. The caller guarantees deg a + deg b < Cap (structural degree bounds are known
// at every call site; see bezout.hpp).
template <int Cap, int CapA, int CapB>
constexpr void add_product(Poly1<Cap> &r, double s, const Poly1<CapA> &a, const Poly1<CapB> &b) {
    if (a.deg < 0 || b.deg < 0) return;
    const int d = a.deg + b.deg;
    for (int i = r.deg + 1; i <= d; ++i) r.c[i] = 0.0;
    r.deg = std::max(r.deg, d);
    for (int i = 0; i <= a.deg; ++i) {
        const double ai = s * a.c[i];
        for (int j = 0; j <= b.deg; ++j) r.c[i + j] += ai * b.c[j];
    }
}

template <int Cap>
[[nodiscard]] constexpr Poly1<Cap> operator+(const Poly1<Cap> &a, const Poly1<Cap> &b) {
    Poly1<Cap> r = a.deg >= b.deg ? a : b;
    const Poly1<Cap> &o = a.deg >= b.deg ? b : a;
    for (int i = 0; i <= o.deg; ++i) r.c[i] += o.c[i];
    return r;
}

template <int Cap>
[[nodiscard]] constexpr Poly1<Cap> operator-(const Poly1<Cap> &a, const Poly1<Cap> &b) {
    Poly1<Cap> r = a;
    for (int i = r.deg + 1; i <= b.deg; ++i) r.c[i] = 0.0;
    r.deg = std::max(a.deg, b.deg);
    for (int i = 0; i <= b.deg; ++i) r.c[i] -= b.c[i];
    return r;
}

template <int Cap>
[[nodiscard]] constexpr Poly1<Cap> operator*(const Poly1<Cap> &a, const Poly1<Cap> &b) {
    Poly1<Cap> r;
    add_product(r, 1.0, a, b);
    return r;
}

}  // namespace specpoly
