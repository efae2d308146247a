// Double-double arithmetic (an unevaluated sum hi + lo of two doubles, about 106 bits): the
// error-free transformations of Knuth (two_sum) and of the fused multiply-add (two_prod), as in
// Hida, Li and Bailey, "Algorithms for quad-double precision floating point arithmetic"
// (ARITH 2001). The solver uses it to finish a root to a value that does not depend on where
// its search started (solver/chain.hpp, chain_refine). std::fma is exact by IEEE 754, so results
// are the same on every machine (in software where the hardware has no FMA).
#pragma once

#include <cmath>

#include "specpoly/math/vec3.hpp"

namespace specpoly {

struct DD {
    double hi = 0.0, lo = 0.0;
    constexpr DD() = default;
    constexpr DD(double x) : hi(x) {}  // NOLINT: a double is a double-double
    constexpr DD(double h, double l) : hi(h), lo(l) {}
};

namespace detail {
inline DD two_sum(double a, double b) {
    const double s = a + b, bb = s - a;
    return {s, (a - (s - bb)) + (b - bb)};
}
inline DD quick_two_sum(double a, double b) {
    const double s = a + b;
    return {s, b - (s - a)};
}
inline DD two_prod(double a, double b) {
    const double p = a * b;
    return {p, std::fma(a, b, -p)};
}
}  // namespace detail

inline DD operator+(const DD &a, const DD &b) {
    DD s = detail::two_sum(a.hi, b.hi);
    const DD t = detail::two_sum(a.lo, b.lo);
    s.lo += t.hi;
    s = detail::quick_two_sum(s.hi, s.lo);
    s.lo += t.lo;
    return detail::quick_two_sum(s.hi, s.lo);
}
inline DD operator-(const DD &a) { return {-a.hi, -a.lo}; }
inline DD operator-(const DD &a, const DD &b) { return a + (-b); }
inline DD operator*(const DD &a, const DD &b) {
    DD p = detail::two_prod(a.hi, b.hi);
    p.lo += a.hi * b.lo + a.lo * b.hi;
    return detail::quick_two_sum(p.hi, p.lo);
}
inline DD operator/(const DD &a, const DD &b) {
    // long division: q1 = a / b in double, then the correction from the remainder
    const double q1 = a.hi / b.hi;
    const DD r = a - b * DD(q1);
    const double q2 = r.hi / b.hi;
    const DD r2 = r - b * DD(q2);
    const double q3 = r2.hi / b.hi;
    return DD(detail::quick_two_sum(q1, q2)) + DD(q3);
}
inline DD sqrt(const DD &a) {
    if (!(a.hi > 0.0)) return DD(a.hi == 0.0 ? 0.0 : std::sqrt(a.hi));
    // one Newton step from the double root (Karp's trick): x + (a - x^2) / (2 x)
    const double x = std::sqrt(a.hi);
    const DD r = a - detail::two_prod(x, x);
    return detail::quick_two_sum(x, r.hi / (2.0 * x));
}

struct DVec3 {
    DD x, y, z;
};
inline DVec3 operator+(const DVec3 &a, const DVec3 &b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline DVec3 operator-(const DVec3 &a, const DVec3 &b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline DVec3 operator*(const DD &s, const DVec3 &a) { return {s * a.x, s * a.y, s * a.z}; }
inline DVec3 to_dd(const Vec3 &v) { return {DD(v.x), DD(v.y), DD(v.z)}; }
inline DD dot(const DVec3 &a, const DVec3 &b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline DVec3 cross(const DVec3 &a, const DVec3 &b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

}  // namespace specpoly
