// First-order Taylor models over a triangle (Berz and Makino, "Verified integration of ODEs and
// flows using differential algebraic methods on high-order Taylor models", Reliable Computing
// 4(4), 1998): a smooth quantity f(s, t) over the triangle s, t >= 0, s + t <= 1 is held as its
// value and gradient at the centroid plus a remainder radius,
//     f in c + gs (s - 1/3) + gt (t - 1/3) + [-rad, rad],
// and arithmetic keeps the linear part exact (products and divisions add only second-order
// terms, bounded over the triangle, to the remainder). Natural interval arithmetic loses the
// cancellations a smooth map has (a normalised direction, a refraction) and overestimates at
// first order in the triangle's size; a Taylor model overestimates at second order, which is
// what lets the light-side beams (render/beams.hpp) follow a lens or a curved mirror tightly.
//
// Remainders are symmetric (midpoint-radius form), so every bound is a few scalar operations:
// the linear part's range over the triangle is bounded by its largest corner value. Rounding:
// the value and gradient carry a rounding error, which each operation adds to the remainder (a
// relative 2^-51 of its operands' magnitudes), and remainders are rounded up. An operation
// undefined somewhere on the triangle (a square root of a range reaching 0, a reciprocal of one
// holding 0) marks the result not ok (rad infinite).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "specpoly/math/interval.hpp"

namespace specpoly {

struct Tm {
    double c = 0.0, gs = 0.0, gt = 0.0, rad = 0.0;
    Tm() = default;
    Tm(double x) : c(x) {}  // NOLINT: a constant
    Tm(double x, double s, double t, double r) : c(x), gs(s), gt(t), rad(r) {}
    [[nodiscard]] bool ok() const { return std::isfinite(rad) && std::isfinite(c) && std::isfinite(gs) && std::isfinite(gt); }
    static Tm undefined() { return {0.0, 0.0, 0.0, std::numeric_limits<double>::infinity()}; }
};

namespace detail {
constexpr double kRound = 4.440892098500626e-16;  // 2^-51: two roundings of a double operation
constexpr double kUp = 1.0 + 8.881784197001252e-16;  // rounds a sum of a few positive terms up
// The largest |gs (s - 1/3) + gt (t - 1/3)| over the triangle: at one of its corners.
inline double linear_radius(double gs, double gt) {
    constexpr double third = 1.0 / 3.0;
    return kUp * third * std::max(std::fabs(gs + gt), std::max(std::fabs(2.0 * gs - gt), std::fabs(2.0 * gt - gs)));
}
inline double magnitude(const Tm &a) { return std::fabs(a.c) + std::fabs(a.gs) + std::fabs(a.gt); }
}  // namespace detail

// The range of a over the triangle: exact for the linear part (its corners), plus the remainder.
inline Interval range(const Tm &a) {
    constexpr double third = 1.0 / 3.0;
    const double v0 = -third * (a.gs + a.gt), v1 = third * (2.0 * a.gs - a.gt), v2 = third * (2.0 * a.gt - a.gs);
    const double lo = std::min(v0, std::min(v1, v2)), hi = std::max(v0, std::max(v1, v2));
    const double slack = detail::kRound * detail::magnitude(a);
    return {a.c + lo - a.rad - slack - detail::kRound * std::fabs(a.c + lo), a.c + hi + a.rad + slack + detail::kRound * std::fabs(a.c + hi),
            a.ok()};
}

inline Tm operator+(const Tm &a, const Tm &b) {
    return {a.c + b.c, a.gs + b.gs, a.gt + b.gt, detail::kUp * (a.rad + b.rad + detail::kRound * (detail::magnitude(a) + detail::magnitude(b)))};
}
inline Tm operator-(const Tm &a, const Tm &b) {
    return {a.c - b.c, a.gs - b.gs, a.gt - b.gt, detail::kUp * (a.rad + b.rad + detail::kRound * (detail::magnitude(a) + detail::magnitude(b)))};
}
inline Tm operator-(const Tm &a) { return {-a.c, -a.gs, -a.gt, a.rad}; }
inline Tm operator*(double s, const Tm &a) {
    const double m = std::fabs(s);
    return {s * a.c, s * a.gs, s * a.gt, detail::kUp * (m * a.rad + detail::kRound * m * detail::magnitude(a))};
}
inline Tm operator*(const Tm &a, const Tm &b) {
    const double la = detail::linear_radius(a.gs, a.gt), lb = detail::linear_radius(b.gs, b.gt);
    // (ca + La + ra)(cb + Lb + rb) = ca cb + (ca Lb + cb La) + [La Lb + (ca + La + ra) rb + (cb + Lb) ra]
    const double rem = la * lb + (std::fabs(a.c) + la + a.rad) * b.rad + (std::fabs(b.c) + lb) * a.rad;
    return {a.c * b.c, a.c * b.gs + b.c * a.gs, a.c * b.gt + b.c * a.gt,
            detail::kUp * (rem + detail::kRound * detail::magnitude(a) * detail::magnitude(b))};
}

// f(a) for a smooth f with f(c), f'(c) and a bound on |f''| / 2 over a's range: the linear part
// f(c) + f'(c) La, the remainder |f'(c)| ra + (|f''| / 2) (|La| + ra)^2 (Taylor's theorem with
// Lagrange's remainder).
inline Tm compose(const Tm &a, double f, double df, double half_d2f) {
    const double d = detail::linear_radius(a.gs, a.gt) + a.rad;
    const double rem = std::fabs(df) * a.rad + half_d2f * d * d;
    return {f, df * a.gs, df * a.gt, detail::kUp * (rem + detail::kRound * (std::fabs(f) + std::fabs(df) * detail::magnitude(a)))};
}
inline Tm reciprocal(const Tm &a) {
    const Interval R = range(a);
    if (!R.ok || R.contains_zero() || a.c == 0.0) return Tm::undefined();
    const double m = std::min(std::fabs(R.lo), std::fabs(R.hi));  // f'' / 2 = 1 / x^3
    return compose(a, 1.0 / a.c, -1.0 / (a.c * a.c), detail::kUp / (m * m * m));
}
inline Tm sqrt(const Tm &a) {
    const Interval R = range(a);
    if (!R.ok || !(R.lo > 0.0)) return Tm::undefined();
    const double s = std::sqrt(a.c);
    return compose(a, s, 0.5 / s, detail::kUp * 0.125 / (R.lo * std::sqrt(R.lo)));  // |f''| / 2 = 1 / (8 x^(3/2))
}
inline Tm operator/(const Tm &a, const Tm &b) { return a * reciprocal(b); }

}  // namespace specpoly
