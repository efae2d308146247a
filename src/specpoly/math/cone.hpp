// Circular cones bounding sets of directions, shared by the solver's exclusion tests and the
// specular hierarchy.
#pragma once

#include <algorithm>

#include "specpoly/math/vec3.hpp"

namespace specpoly {

// A circular cone (unit axis: the normalized sum of the unit directions; cos_half: the cosine of
// its half-angle, the widest angle to a direction) bounding the unit directions of v[0..n), and
// so their positive hull. False, with no claim, when a vector is zero or the cone reaches
// 90 degrees (cos_half <= 1e-6).
[[nodiscard]] inline bool bounding_cone(const Vec3 *v, int n, Vec3 &axis, double &cos_half) {
    Vec3 sum;
    for (int i = 0; i < n; ++i) {
        const double l = norm(v[i]);
        if (!(l > 0.0)) return false;
        sum += (1.0 / l) * v[i];
    }
    const double sl = norm(sum);
    if (!(sl > 0.0)) return false;
    axis = (1.0 / sl) * sum;
    cos_half = 1.0;
    for (int i = 0; i < n; ++i) cos_half = std::min(cos_half, dot(axis, v[i]) / norm(v[i]));
    return cos_half > 1e-6;
}

}  // namespace specpoly
