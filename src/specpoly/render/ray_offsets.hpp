// How far rays and visibility segments keep from the surfaces they leave or reach, relative to
// the scene's size (the renderer's scale: the diagonal of the box of its geometry, lights and
// camera), so that an image does not depend on the scene's units. The renderer and the splat
// (splat.hpp) use the same offsets, so that both see the same occluders.
#pragma once

#include <algorithm>

#include "specpoly/math/vec3.hpp"

namespace specpoly {

// A ray leaving a surface point ignores hits closer than kRayOffset x scale: far above the
// rounding of a hit point (~1e-16 of the scene), far below any feature of a scene.
inline constexpr double kRayOffset = 1e-9;
// A visibility segment between two points stops kSegmentOffset x scale (plus 1e-9 of its
// length) short of each end: its ends are solver vertices, which lie on their triangles only to
// the inside tolerance (1e-12 in barycentrics) and within rounding of the plane, so the segment
// must not meet the triangles it joins; 1e-7 clears them with a wide margin.
inline constexpr double kSegmentOffset = 1e-7;
// A path traced from the light through its vertices lands within kLandingTolerance x scale of
// the receiver point it was solved for, or it is not the path (a trace that took another
// branch of the law at a grazing vertex).
inline constexpr double kLandingTolerance = 1e-6;

// The ray parameter below which o + t d ignores hits (d need not be unit).
[[nodiscard]] inline double ray_t_min(double scale, const Vec3 &d) { return kRayOffset * scale / std::max(norm(d), 1e-300); }

// The parameter offset at each end of the segment a + t (b - a), t in [0, 1] (d = b - a).
[[nodiscard]] inline double segment_offset(double scale, const Vec3 &d) {
    return kSegmentOffset * scale / std::max(norm(d), 1e-300) + 1e-9;
}

}  // namespace specpoly
