// Interval arithmetic: the remainders of the Taylor models (taylor.hpp) that bound where a piece
// of a triangle sends light (render/beams.hpp).
//
// Every operation rounds outwards (by a relative 2^-51 and the smallest normal on both ends), so
// enclosures hold in floating point. No allocation, no exceptions; an operation that is undefined on its interval (a square
// root reaching below 0, a division by an interval holding 0) yields the whole line and sets
// `ok` false on the result, which callers test once at the end.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

namespace specpoly {

struct Interval {
    double lo = 0.0, hi = 0.0;
    bool ok = true;

    constexpr Interval() = default;
    constexpr Interval(double x) : lo(x), hi(x) {}  // NOLINT: a point is an interval
    constexpr Interval(double l, double h, bool good = true) : lo(l), hi(h), ok(good) {}
    [[nodiscard]] double mid() const { return 0.5 * (lo + hi); }
    [[nodiscard]] double mag() const { return std::max(std::fabs(lo), std::fabs(hi)); }
    [[nodiscard]] bool contains_zero() const { return lo <= 0.0 && hi >= 0.0; }
    static Interval whole() {
        constexpr double inf = std::numeric_limits<double>::infinity();
        return {-inf, inf, false};
    }
};

namespace detail {
// Cheaper than std::nextafter and at least one ulp: |x| 2^-51 + the smallest normal.
inline double down(double x) { return x - (std::fabs(x) * 4.440892098500626e-16 + 2.2250738585072014e-308); }
inline double up(double x) { return x + (std::fabs(x) * 4.440892098500626e-16 + 2.2250738585072014e-308); }
inline Interval outward(double lo, double hi, bool ok) { return {down(lo), up(hi), ok && lo == lo && hi == hi}; }
}  // namespace detail

inline Interval operator+(const Interval &a, double b) { return detail::outward(a.lo + b, a.hi + b, a.ok); }
inline Interval operator*(double s, const Interval &a) {
    return s >= 0.0 ? detail::outward(s * a.lo, s * a.hi, a.ok) : detail::outward(s * a.hi, s * a.lo, a.ok);
}
inline Interval hull(const Interval &a, const Interval &b) { return {std::min(a.lo, b.lo), std::max(a.hi, b.hi), a.ok && b.ok}; }
inline Interval operator+(const Interval &a, const Interval &b) { return detail::outward(a.lo + b.lo, a.hi + b.hi, a.ok && b.ok); }
inline Interval operator-(const Interval &a, const Interval &b) { return detail::outward(a.lo - b.hi, a.hi - b.lo, a.ok && b.ok); }
inline Interval operator-(const Interval &a) { return {-a.hi, -a.lo, a.ok}; }
inline Interval operator*(const Interval &a, const Interval &b) {
    const double p[4] = {a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi};
    return detail::outward(std::min(std::min(p[0], p[1]), std::min(p[2], p[3])), std::max(std::max(p[0], p[1]), std::max(p[2], p[3])),
                           a.ok && b.ok);
}
inline Interval operator/(const Interval &a, const Interval &b) {
    if (b.contains_zero()) return Interval::whole();
    const Interval inv = detail::outward(1.0 / b.hi, 1.0 / b.lo, b.ok);
    return a * inv;
}
inline Interval sqr(const Interval &a) {
    const double l = a.lo * a.lo, h = a.hi * a.hi;
    if (a.contains_zero()) return detail::outward(0.0, std::max(l, h), a.ok);
    return detail::outward(std::min(l, h), std::max(l, h), a.ok);
}
inline Interval sqrt(const Interval &a) {
    if (!(a.lo >= 0.0)) return Interval::whole();
    return detail::outward(std::sqrt(a.lo), std::sqrt(a.hi), a.ok);
}
// The intersection of two enclosures of one quantity (both hold it, so the overlap does).
inline Interval intersect(const Interval &a, const Interval &b) {
    return {std::max(a.lo, b.lo), std::min(a.hi, b.hi), a.ok && b.ok && std::max(a.lo, b.lo) <= std::min(a.hi, b.hi)};
}

}  // namespace specpoly
