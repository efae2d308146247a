// Named constants shared by the geometric bounds.
#pragma once

namespace specpoly {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kHalfPi = 1.5707963267948966;
// Slack on every angle a certified bound compares: acos near 1 amplifies a rounding of the
// cosine (1e-16) to 1e-8 in the angle, so bounds keep a margin well above it.
inline constexpr double kAngleSlack = 1e-7;

}  // namespace specpoly
