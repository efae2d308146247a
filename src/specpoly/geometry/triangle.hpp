// A specular triangle and the checks that make it usable (METHOD.md section 2).
#pragma once

#include <algorithm>
#include <cmath>

#include "specpoly/math/vec3.hpp"

namespace specpoly {

// Vertices p[0..2], vertex normals n[0..2] (any nonzero length, pointing to the outside, whose
// index is 1) and eta, the index of refraction of the inside (used by T vertices only).
struct Triangle {
    Vec3 p[3];
    Vec3 n[3];
    double eta = 1.0;
};

enum class TriangleDefect {
    none = 0,
    non_finite,        // a coordinate is NaN or infinite
    zero_area,         // |(p1 - p0) x (p2 - p0)| is zero relative to the squared edge lengths
    zero_normal,       // a vertex normal has zero length
    unorientable,      // n0 + n1 + n2 is zero, so the outside cannot be told from the inside
    bad_eta,           // eta is not finite and positive, or equals 1 (a refraction without interface)
};

[[nodiscard]] inline const char *describe(TriangleDefect d) {
    switch (d) {
        case TriangleDefect::none: return "ok";
        case TriangleDefect::non_finite: return "coordinates must be finite";
        case TriangleDefect::zero_area: return "triangle has zero area";
        case TriangleDefect::zero_normal: return "a vertex normal is zero";
        case TriangleDefect::unorientable: return "n0 + n1 + n2 is zero: the outside is undefined";
        case TriangleDefect::bad_eta: return "eta must be finite, positive and different from 1";
    }
    return "unknown defect";
}

// The checks are relative (scale-free) so that a 1e-100 triangle and a 1e160 triangle are judged
// alike: edges are divided by their largest component before the area test (whose squares would
// under- or overflow otherwise), and normal lengths are taken by scaled_norm.
[[nodiscard]] inline TriangleDefect check_triangle(const Triangle &t, bool refractive) {
    for (int i = 0; i < 3; ++i)
        if (!is_finite(t.p[i]) || !is_finite(t.n[i])) return TriangleDefect::non_finite;
    Vec3 e1 = t.p[1] - t.p[0], e2 = t.p[2] - t.p[0], e3 = t.p[2] - t.p[1];
    const double s = std::max(max_abs(e1), std::max(max_abs(e2), max_abs(e3)));
    if (!std::isfinite(s)) return TriangleDefect::non_finite;  // the edges overflow
    if (!(s > 0.0)) return TriangleDefect::zero_area;
    e1 = Vec3{e1.x / s, e1.y / s, e1.z / s};
    e2 = Vec3{e2.x / s, e2.y / s, e2.z / s};
    e3 = Vec3{e3.x / s, e3.y / s, e3.z / s};
    const double l2 = std::max(dot(e1, e1), std::max(dot(e2, e2), dot(e3, e3)));
    const Vec3 g = cross(e1, e2);
    // sin of the smallest angle below ~1e-12: no usable plane.
    if (!(norm(g) > 1e-12 * l2)) return TriangleDefect::zero_area;
    double nmax = 0.0;
    for (int i = 0; i < 3; ++i) {
        const double l = scaled_norm(t.n[i]);
        if (!(l > 0.0)) return TriangleDefect::zero_normal;
        nmax = std::max(nmax, l);
    }
    // the sum of three normals overflows only if one is within a factor 3 of the largest double
    if (!(scaled_norm(t.n[0] + t.n[1] + t.n[2]) > 1e-12 * nmax)) return TriangleDefect::unorientable;
    if (refractive && !(std::isfinite(t.eta) && t.eta > 0.0 && t.eta != 1.0)) return TriangleDefect::bad_eta;
    return TriangleDefect::none;
}

// The longest edge of t (scaled_norm: no under- or overflow for 1e-100 or 1e160 triangles).
[[nodiscard]] inline double longest_edge(const Triangle &t) {
    return std::max(scaled_norm(t.p[1] - t.p[0]), std::max(scaled_norm(t.p[2] - t.p[0]), scaled_norm(t.p[2] - t.p[1])));
}

// A triangle in a solver's local frame: positions relative to `origin` times `inv` (one over
// the frame's length scale), normals divided by the longest vertex normal so that
// n(u, v) = n0 + u dn1 + v dn2 is of order one, and the unit geometric normal oriented like
// n0 + n1 + n2 (METHOD.md section 2). Working there keeps every quantity of order one for a
// 1e-4 triangle seen from 1e3 away (METHOD.md section 3.5). The one conversion every solver
// uses (single vertices: law.hpp; chains: chain.cpp).
struct LocalTriangle {
    Vec3 p0, e1, e2;    // p0 - origin, p1 - p0, p2 - p0 (times inv)
    Vec3 n0, dn1, dn2;  // n(u, v) = n0 + u dn1 + v dn2
    Vec3 g;             // unit geometric normal
};
[[nodiscard]] inline LocalTriangle to_local(const Triangle &t, const Vec3 &origin, double inv) {
    LocalTriangle l;
    const double nmax = std::max(scaled_norm(t.n[0]), std::max(scaled_norm(t.n[1]), scaled_norm(t.n[2])));
    const double ninv = 1.0 / nmax;
    l.p0 = inv * (t.p[0] - origin);
    l.e1 = inv * (t.p[1] - t.p[0]);
    l.e2 = inv * (t.p[2] - t.p[0]);
    l.n0 = ninv * t.n[0];
    l.dn1 = ninv * (t.n[1] - t.n[0]);
    l.dn2 = ninv * (t.n[2] - t.n[0]);
    Vec3 g = cross(l.e1, l.e2);
    if (dot(g, t.n[0] + t.n[1] + t.n[2]) < 0.0) g = -g;
    l.g = normalize(g);
    return l;
}

// One plane to single precision: a few units of float32's rounding (2^-24) of the largest
// coordinate involved (one_plane).
inline constexpr double kOnePlaneTolerance = 4.0 * 0x1p-24;

// Whether the triangles with corners a and b lie in one plane to the precision of stored
// coordinates: every corner of each within kOnePlaneTolerance (of the largest coordinate) of
// the other's plane. A degenerate triangle (no plane) is in none.
[[nodiscard]] inline bool one_plane(const Vec3 (&a)[3], const Vec3 (&b)[3]) {
    double m = 0.0;
    for (const Vec3 &p : a) m = std::max({m, std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)});
    for (const Vec3 &p : b) m = std::max({m, std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)});
    const double tol = kOnePlaneTolerance * m;
    auto within = [tol](const Vec3 (&t)[3], const Vec3 (&o)[3]) {
        const Vec3 g = cross(t[1] - t[0], t[2] - t[0]);
        const double len = norm(g);
        if (!(len > 0.0)) return false;
        for (const Vec3 &p : o)
            if (!(std::fabs(dot(p - t[0], g)) <= tol * len)) return false;
        return true;
    };
    return within(a, b) && within(b, a);
}

}  // namespace specpoly
