// First-order Taylor models over a triangle (Berz and Makino, "Verified integration of ODEs and
// flows using differential algebraic methods on high-order Taylor models", Reliable Computing
// 4(4), 1998): a smooth quantity f(s, t) over the triangle s, t >= 0, s + t <= 1 is held as its
// value and gradient at the centroid plus an interval remainder,
//     f in c + gs (s - 1/3) + gt (t - 1/3) + [r],
// and arithmetic keeps the linear part exact (products and divisions add only second-order
// terms, bounded over the triangle, to the remainder). Natural interval arithmetic loses the
// cancellations a smooth map has (a normalised direction, a refraction) and overestimates at
// first order in the triangle's size; a Taylor model overestimates at second order, which is
// what lets the light-side beams (render/beams.hpp) follow a lens or a curved mirror tightly.
//
// Rounding: the double-precision value and gradient carry a rounding error, which each operation
// adds to the remainder (a relative 2^-51 of its operands' magnitudes); remainders round outwards.
// An operation undefined somewhere on the triangle (a square root of a range reaching 0, a
// reciprocal of one holding 0) marks the result not ok.
#pragma once

#include <algorithm>
#include <cmath>

#include "specpoly/math/interval.hpp"

namespace specpoly {

struct Tm {
    double c = 0.0, gs = 0.0, gt = 0.0;
    Interval r{0.0};
    Tm() = default;
    Tm(double x) : c(x) {}  // NOLINT: a constant
    Tm(double x, double s, double t, Interval rem) : c(x), gs(s), gt(t), r(rem) {}
    [[nodiscard]] bool ok() const { return r.ok && std::isfinite(c) && std::isfinite(gs) && std::isfinite(gt); }
};

namespace detail {
constexpr double kRound = 4.440892098500626e-16;  // 2^-51: two roundings of a double operation
// The range of gs (s - 1/3) + gt (t - 1/3) over the triangle: at its corners.
inline Interval linear_range(double gs, double gt) {
    const double a = (-gs - gt) / 3.0, b = (2.0 * gs - gt) / 3.0, c = (2.0 * gt - gs) / 3.0;
    return outward(std::min(a, std::min(b, c)), std::max(a, std::max(b, c)), true);
}
inline double magnitude(const Tm &a) { return std::fabs(a.c) + std::fabs(a.gs) + std::fabs(a.gt); }
inline Interval rounding(double mag) { return {-kRound * mag, kRound * mag}; }
}  // namespace detail

// The range of a over the triangle.
inline Interval range(const Tm &a) { return (detail::linear_range(a.gs, a.gt) + a.c) + a.r; }

inline Tm operator+(const Tm &a, const Tm &b) {
    return {a.c + b.c, a.gs + b.gs, a.gt + b.gt, (a.r + b.r) + detail::rounding(detail::magnitude(a) + detail::magnitude(b))};
}
inline Tm operator-(const Tm &a, const Tm &b) {
    return {a.c - b.c, a.gs - b.gs, a.gt - b.gt, (a.r - b.r) + detail::rounding(detail::magnitude(a) + detail::magnitude(b))};
}
inline Tm operator-(const Tm &a) { return {-a.c, -a.gs, -a.gt, -a.r}; }
inline Tm operator*(double s, const Tm &a) { return {s * a.c, s * a.gs, s * a.gt, s * a.r + detail::rounding(std::fabs(s) * detail::magnitude(a))}; }
inline Tm operator*(const Tm &a, const Tm &b) {
    const Interval la = detail::linear_range(a.gs, a.gt), lb = detail::linear_range(b.gs, b.gt);
    // (ca + La + ra)(cb + Lb + rb) = ca cb + (ca Lb + cb La) + [La Lb + (ca + La + ra) rb + (cb + Lb) ra]
    const Interval rem = la * lb + ((la + a.c) + a.r) * b.r + (lb + b.c) * a.r;
    return {a.c * b.c, a.c * b.gs + b.c * a.gs, a.c * b.gt + b.c * a.gt,
            rem + detail::rounding(detail::magnitude(a) * detail::magnitude(b))};
}

// f(a) for a smooth f with f(c), f'(c) and an enclosure of f''/2 over a's range: the linear part
// f(c) + f'(c) (La), the remainder f'(c) ra + [f''/2] (La + ra)^2 (Taylor's theorem with
// Lagrange's remainder).
inline Tm compose(const Tm &a, double f, double df, const Interval &half_d2f) {
    const Interval d = detail::linear_range(a.gs, a.gt) + a.r;
    const Interval rem = df * a.r + half_d2f * sqr(d);
    return {f, df * a.gs, df * a.gt, rem + detail::rounding(std::fabs(f) + std::fabs(df) * detail::magnitude(a))};
}
inline Tm reciprocal(const Tm &a) {
    const Interval R = range(a);
    if (!R.ok || R.contains_zero() || a.c == 0.0) return {0.0, 0.0, 0.0, Interval::whole()};
    const Interval cube = R * sqr(R);  // f'' / 2 = 1 / x^3
    return compose(a, 1.0 / a.c, -1.0 / (a.c * a.c), Interval(1.0) / cube);
}
inline Tm sqrt(const Tm &a) {
    const Interval R = range(a);
    if (!R.ok || !(R.lo > 0.0)) return {0.0, 0.0, 0.0, Interval::whole()};
    const double s = std::sqrt(a.c);
    // f'' / 2 = -1 / (8 x^(3/2))
    const Interval x32 = R * sqrt(R);
    return compose(a, s, 0.5 / s, Interval(-0.125) / x32);
}
inline Tm operator/(const Tm &a, const Tm &b) { return a * reciprocal(b); }

}  // namespace specpoly
