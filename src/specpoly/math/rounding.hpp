// The two kinds of bound arithmetic the certified two-vertex search uses. `Range` is interval
// arithmetic without outward rounding: its operations are few, and every test that uses one
// compares against a tolerance far above their rounding. `ME` is a first-order running bound
// on the rounding error of a computed polynomial, from which those tolerances come. (Interval,
// in interval.hpp, rounds outwards instead: the beams' Taylor models chain many operations.)
#pragma once

#include <algorithm>

#include "specpoly/math/constants.hpp"

namespace specpoly {

// A closed interval [lo, hi].
struct Range {
    double lo = 0.0, hi = 0.0;
    [[nodiscard]] bool excludes_zero(double tol) const { return lo > tol || hi < -tol; }
};

// Interval arithmetic (outward rounding is not needed: callers compare against tolerances far
// above the rounding of these few operations).
[[nodiscard]] inline Range operator+(Range a, Range b) { return {a.lo + b.lo, a.hi + b.hi}; }
[[nodiscard]] inline Range operator-(Range a, Range b) { return {a.lo - b.hi, a.hi - b.lo}; }
[[nodiscard]] inline Range operator*(Range a, Range b) {
    const double p[4] = {a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi};
    return {std::min(std::min(p[0], p[1]), std::min(p[2], p[3])), std::max(std::max(p[0], p[1]), std::max(p[2], p[3]))};
}

[[nodiscard]] inline Range widen(Range r, double d) { return {r.lo - d, r.hi + d}; }

// First-order running error bounds (Wilkinson, "Rounding errors in algebraic processes", 1963)
// for the polynomials of a piece: for each quantity its size m (the absolute coefficient sum of
// the computed polynomial where it is at hand, which bounds its values on the piece, else a
// bound) and a bound e on the absolute coefficient sum of its rounding error. Sizes taken from
// the computed intermediates keep the bound tight where an intermediate is small by
// cancellation (a ray nearly parallel to triangle 2 makes kappa, N2 and x3 - x2 small together,
// and the laws scale with their fourth power). The rounding of the inputs (positions, normals,
// the square root's argument) is a relative perturbation of the query, not of the solve.
struct ME {
    double m = 0.0, e = 0.0;
};
inline constexpr double kGamma = 128.0 * kEps;  // longest dot product of coefficients, times eps
[[nodiscard]] inline ME mul(ME x, ME y) { return {x.m * y.m, x.m * y.e + y.m * x.e + kGamma * x.m * y.m}; }
[[nodiscard]] inline ME add(ME x, ME y) { return {x.m + y.m, x.e + y.e + kGamma * (x.m + y.m)}; }
[[nodiscard]] inline ME sized(ME x, double m) { return {m, x.e}; }
[[nodiscard]] inline ME exact(double m) { return {m, 0.0}; }

// The sign-test tolerance of a degree-D polynomial P with error bound e (and the conversion to
// Bernstein form: D + 1 terms of weight <= 1), with a factor of two to spare.
[[nodiscard]] inline double tolerance(int D, ME err, double size) { return 2.0 * (err.e + (D + 1) * kEps * size); }

}  // namespace specpoly
