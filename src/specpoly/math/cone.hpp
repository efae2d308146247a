// Circular cones bounding sets of directions, shared by the solver's exclusion tests and the
// specular hierarchy.
#pragma once

#include <algorithm>
#include <cmath>

#include "specpoly/math/constants.hpp"
#include "specpoly/math/vec3.hpp"

namespace specpoly {

// A circular cone (unit axis: the normalized sum of the unit directions; cos_half: the cosine of
// its half-angle, the widest angle to a direction) bounding the unit directions of v[0..n), and
// so their positive hull. False, with no claim, when a vector is zero or the cone reaches
// 90 degrees (cos_half <= kMinConeCos).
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
    return cos_half > kMinConeCos;
}

// The largest cosine between the unit vector t and a direction of the positive hull of
// v[0..n) (nonzero vectors, n <= 16); 1 when the hull may hold t. Over a polyhedral cone the cosine
// to a target outside it peaks on a generator or on the plane cone of two generators (its facets
// are among those), and a target inside it lies in the cone of three (Caratheodory): every
// generator, pair and triple is tried. Slightly above the true value (by 1e-12), never below.
[[nodiscard]] inline double positive_hull_max_cos(const Vec3 *v, int n, const Vec3 &t) {
    Vec3 u[16];
    for (int i = 0; i < n; ++i) u[i] = (1.0 / norm(v[i])) * v[i];
    double best = -1.0;
    for (int i = 0; i < n; ++i) best = std::max(best, dot(u[i], t));
    for (int i = 0; i < n; ++i)
        for (int j = i + 1; j < n; ++j) {
            const Vec3 m = cross(u[i], u[j]);
            const double lm = norm(m);
            if (!(lm > 1e-12)) continue;  // collinear: the generators cover it
            const Vec3 mh = (1.0 / lm) * m;
            const Vec3 pr = t - dot(t, mh) * mh;
            const double lp = norm(pr);
            if (dot(cross(u[i], pr), m) >= -1e-12 * lm * lp && dot(cross(pr, u[j]), m) >= -1e-12 * lm * lp)
                best = std::max(best, lp);
            for (int k = j + 1; k < n; ++k) {
                const double D = dot(m, u[k]);
                if (!(std::fabs(D) > 1e-12)) continue;  // coplanar: the pairs cover it
                const double al = dot(cross(t, u[j]), u[k]) / D, be = dot(cross(u[i], t), u[k]) / D, ga = dot(m, t) / D;
                const double tol = 1e-9 * (std::fabs(al) + std::fabs(be) + std::fabs(ga));
                if (al >= -tol && be >= -tol && ga >= -tol) return 1.0;
            }
        }
    return std::min(1.0, best + 1e-12);
}

}  // namespace specpoly
