// Resultants with respect to u when one polynomial has u-degree 1 or 2: the cases of every
// single-vertex system (coplanarity is quadratic in u). Much cheaper than a Bezout determinant
// (no n x n expansion) and exact in the same sense: coefficient arithmetic only.
//
// F(u, v) = sum_{i<=nF} f_i(v) u^i, G(u, v) = g2 u^2 + g1(v) u + g0(v) or g1(v) u + g0(v).
// Linear G: Res(G, F) = sum_i f_i (-g0)^i g1^(nF-i), by homogeneous Horner (exact arithmetic on
// coefficients). Quadratic G with constant g2: by interpolation, see below.
#pragma once

#include <algorithm>
#include <cmath>

#include "specpoly/math/constants.hpp"
#include "specpoly/polynomial/poly1.hpp"

namespace specpoly {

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

namespace specpoly {

namespace detail {

// Monomial coefficients of T_j(2v - 1), the Chebyshev polynomials shifted to [0, 1], and the
// cosines of the Chebyshev nodes, for interpolation up to degree 31.
struct ShiftedChebyshev {
    static constexpr int kMax = 32;
    double mono[kMax][kMax] = {};  // mono[j][i]: coefficient of v^i in T_j(2v - 1)
    double node[kMax + 1][kMax] = {};  // node[K][k] = cos(pi (k + 1/2) / K), the K Chebyshev nodes
    constexpr ShiftedChebyshev() {
        // cos by its Taylor series at compile time after reducing to [-pi/2, pi/2] (|error| < 1e-16)
        for (int K = 1; K <= kMax; ++K)
            for (int k = 0; k < K; ++k) {
                double x = kPi * (k + 0.5) / K;  // in (0, pi)
                double sign = 1.0;
                if (x > kPi / 2) {
                    x = kPi - x;
                    sign = -1.0;
                }
                double term = 1.0, sum = 1.0;
                for (int i = 1; i < 30; ++i) {
                    term *= -x * x / ((2 * i - 1) * (2 * i));
                    sum += term;
                }
                node[K][k] = sign * sum;
            }
        mono[0][0] = 1.0;
        mono[1][0] = -1.0;
        mono[1][1] = 2.0;
        for (int j = 1; j + 1 < kMax; ++j)
            for (int i = 0; i <= j + 1; ++i) {
                // T_{j+1} = 2 (2v - 1) T_j - T_{j-1}
                double t = -2.0 * mono[j][i] - mono[j - 1][i];
                if (i > 0) t += 4.0 * mono[j][i - 1];
                mono[j + 1][i] = t;
            }
    }
};
inline constexpr ShiftedChebyshev shifted_chebyshev{};

}  // namespace detail

// Res_u(G, F) for G = g2 u^2 + g1(v) u + g0(v) (g2 constant, any size, nonzero), by evaluation at
// deg + 1 Chebyshev nodes of [0, 1] and interpolation. At each node the value is formed without
// cancellation: with q = -(g1 + sign(g1) sqrt(disc)) / 2 the roots are u1 = g0 / q (the small one)
// and u2 = q / g2, and
//     Res = g2^nF F(u1) F(u2) = F(u1) * sum_i f_i q^i g2^(nF - i)
// (homogeneous form: no power of a large root appears); for complex roots Res = g2^nF |F(u)|^2.
// Unlike reduction modulo G, nothing is divided by g2, which is small whenever the endpoints are
// far from the triangle (measured: the reduction lost the root 0.998208 to 0.998768 at g2 = 0.02).
// deg: the degree bound of the result (<= 31). Writes r.c[0..deg]. Returns the largest |value|
// at the nodes divided by the largest size of the terms it was formed from (1 for a well-scaled
// resultant, rounding level for one that vanishes identically).
template <int Cap, int CapIn>
double resultant_quadratic_interpolated(const Poly1<CapIn> *g, const Poly1<CapIn> *f, int nF, int deg, Poly1<Cap> &r) {
    const int K = deg + 1;
    const double g2 = g[2].c[0];
    double g2pow[16];
    g2pow[0] = 1.0;
    for (int i = 1; i <= nF; ++i) g2pow[i] = g2pow[i - 1] * g2;
    double values[32], cosines[32];
    double vmax = 0.0, smax = 0.0;
    for (int k = 0; k < K; ++k) {
        const double t = detail::shifted_chebyshev.node[K][k];
        cosines[k] = t;
        const double v = 0.5 + 0.5 * t;
        double fv[16];
        for (int i = 0; i <= nF; ++i) fv[i] = f[i](v);
        const double g1 = g[1](v), g0 = g[0](v);
        const double disc = g1 * g1 - 4.0 * g2 * g0;
        double res;
        if (disc >= 0.0) {
            const double q = -0.5 * (g1 + std::copysign(std::sqrt(disc), g1));
            if (q == 0.0) {  // g1 = g0 = 0: a double root at u = 0
                res = g2pow[nF] * fv[0] * fv[0];
                smax = std::max(smax, std::fabs(res));
            } else {
                const double u1 = g0 / q;
                double fu1 = 0.0, h = 0.0, sa = 0.0, sb = 0.0;
                for (int i = nF; i >= 0; --i) {
                    fu1 = fu1 * u1 + fv[i];
                    h = h * q + fv[i] * g2pow[nF - i];
                    sa = sa * std::fabs(u1) + std::fabs(fv[i]);
                    sb = sb * std::fabs(q) + std::fabs(fv[i] * g2pow[nF - i]);
                }
                res = fu1 * h;
                smax = std::max(smax, sa * sb);
            }
        } else {
            // u = (-g1 + i sqrt(-disc)) / (2 g2); complex Horner
            const double re = -g1 / (2.0 * g2), im = std::sqrt(-disc) / (2.0 * std::fabs(g2));
            double br = 0.0, bi = 0.0, sa = 0.0;
            const double mod = std::sqrt(re * re + im * im);
            for (int i = nF; i >= 0; --i) {
                const double nr = br * re - bi * im + fv[i];
                bi = br * im + bi * re;
                br = nr;
                sa = sa * mod + std::fabs(fv[i]);
            }
            res = g2pow[nF] * (br * br + bi * bi);
            smax = std::max(smax, std::fabs(g2pow[nF]) * sa * sa);
        }
        values[k] = res;
        vmax = std::max(vmax, std::fabs(res));
    }
    // Chebyshev coefficients (discrete cosine transform at the nodes), then monomials in v.
    // T_j at every node comes from the three-term recurrence, carried across j: O(K^2) in all.
    r.deg = deg;
    for (int i = 0; i <= deg; ++i) r.c[i] = 0.0;
    double t_prev[32], t_cur[32];
    for (int k = 0; k < K; ++k) {
        t_prev[k] = 1.0;        // T_0
        t_cur[k] = cosines[k];  // T_1
    }
    for (int j = 0; j < K; ++j) {
        double cj = 0.0;
        if (j == 0) {
            for (int k = 0; k < K; ++k) cj += values[k];
        } else {
            for (int k = 0; k < K; ++k) cj += values[k] * t_cur[k];
            for (int k = 0; k < K; ++k) {  // advance to T_{j+1}
                const double next = 2.0 * cosines[k] * t_cur[k] - t_prev[k];
                t_prev[k] = t_cur[k];
                t_cur[k] = next;
            }
        }
        cj *= (j == 0 ? 1.0 : 2.0) / K;
        for (int i = 0; i <= j; ++i) r.c[i] += cj * detail::shifted_chebyshev.mono[j][i];
    }
    return smax > 0.0 ? vmax / smax : 0.0;
}

}  // namespace specpoly
