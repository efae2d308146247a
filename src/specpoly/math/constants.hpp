// The named numeric constants of the library, each with why its value.
#pragma once

#include <limits>
#include <numbers>

namespace specpoly {

inline constexpr double kPi = std::numbers::pi;
inline constexpr double kHalfPi = std::numbers::pi / 2;  // exact: halving a double rounds nothing
// Machine epsilon of double, 2^-52: the unit of every rounding-error bound (a rounded operation
// errs by at most kEps / 2 relative).
inline constexpr double kEps = std::numeric_limits<double>::epsilon();
// Slack on every angle a certified bound compares: acos near 1 amplifies a rounding of the
// cosine (1e-16) to 1e-8 in the angle, so bounds keep a margin well above it.
inline constexpr double kAngleSlack = 1e-7;
// A bounding cone of directions is useful only while its half-angle stays below 90 degrees by a
// margin: at cos_half <= kMinConeCos (half-angle within 6e-5 degrees of 90) the cone is taken
// to bound nothing, since separation tests with it would rest on cosines at rounding level.
inline constexpr double kMinConeCos = 1e-6;

}  // namespace specpoly
