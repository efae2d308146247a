// What a specular path contributes (METHOD.md section 5): the Jacobian between the solid angle
// leaving a point light and the area it lands on at the receiver, through the chain's triangles
// with their interpolated normals, and the Fresnel factors along the chain.
//
// With a light of intensity I, the irradiance at the receiver point x0 is E = I T / |dA/domega|.
// dA/domega is computed exactly by tracing the ray from the light through the chain with
// dual numbers (first derivatives along two directions orthogonal to the ray): every step (ray /
// plane intersection, barycentrics, normal interpolation and normalisation, reflection,
// refraction) is smooth inside a triangle, so forward-mode differentiation gives the derivative
// of the whole map, not a finite-difference estimate (Igehy, "Tracing ray differentials",
// SIGGRAPH 1999, propagates the same quantities by hand).
#pragma once

#include <cmath>
#include <complex>

#include "specpoly/math/vec3.hpp"

namespace specpoly {

// A number with derivatives along two parameters.
struct Dual2 {
    double v = 0.0, d0 = 0.0, d1 = 0.0;
};
inline Dual2 operator+(Dual2 a, Dual2 b) { return {a.v + b.v, a.d0 + b.d0, a.d1 + b.d1}; }
inline Dual2 operator-(Dual2 a, Dual2 b) { return {a.v - b.v, a.d0 - b.d0, a.d1 - b.d1}; }
inline Dual2 operator-(Dual2 a) { return {-a.v, -a.d0, -a.d1}; }
inline Dual2 operator*(Dual2 a, Dual2 b) { return {a.v * b.v, a.d0 * b.v + a.v * b.d0, a.d1 * b.v + a.v * b.d1}; }
inline Dual2 operator*(double s, Dual2 a) { return {s * a.v, s * a.d0, s * a.d1}; }
inline Dual2 operator/(Dual2 a, Dual2 b) {
    const double inv = 1.0 / b.v;
    return {a.v * inv, (a.d0 * b.v - a.v * b.d0) * inv * inv, (a.d1 * b.v - a.v * b.d1) * inv * inv};
}
inline Dual2 sqrt(Dual2 a) {
    const double s = std::sqrt(a.v);
    return {s, 0.5 * a.d0 / s, 0.5 * a.d1 / s};
}

struct DVec {
    Dual2 x, y, z;
};
inline DVec operator+(const DVec &a, const DVec &b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline DVec operator-(const DVec &a, const DVec &b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline DVec operator*(Dual2 s, const DVec &a) { return {s * a.x, s * a.y, s * a.z}; }
inline DVec operator*(double s, const DVec &a) { return {s * a.x, s * a.y, s * a.z}; }
inline DVec constant(const Vec3 &c) { return {{c.x}, {c.y}, {c.z}}; }
inline Dual2 dot(const DVec &a, const DVec &b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Dual2 dot(const DVec &a, const Vec3 &b) { return b.x * a.x + b.y * a.y + b.z * a.z; }
inline DVec cross(const DVec &a, const Vec3 &b) {
    return {a.y * Dual2{b.z} - a.z * Dual2{b.y}, a.z * Dual2{b.x} - a.x * Dual2{b.z}, a.x * Dual2{b.y} - a.y * Dual2{b.x}};
}
inline DVec normalize(const DVec &a) {
    const Dual2 inv = Dual2{1.0} / sqrt(dot(a, a));
    return inv * a;
}

// One specular vertex for the trace: its triangle (p0, e1 = p1 - p0, e2 = p2 - p0), normals
// n(u, v) = n0 + u dn1 + v dn2 pointing outside, and the index inside (T) or true for a mirror.
struct TraceVertex {
    Vec3 p0, e1, e2, n0, dn1, dn2;
    double eta = 1.0;
    bool reflect = true;
    // A refraction on its law's other root: the path leaves on its incoming side of the shading
    // plane. METHOD.md section 2 decides sides (and indices) by the geometric plane, so with
    // tilted shading normals a path can cross the geometric plane this way (refraction_mirrored).
    bool mirrored = false;
};

// The geometric normal of a trace vertex's triangle, oriented like its vertex normals.
[[nodiscard]] inline Vec3 oriented_normal(const TraceVertex &t) {
    const Vec3 g = cross(t.e1, t.e2);
    return dot(g, 3.0 * t.n0 + t.dn1 + t.dn2) >= 0.0 ? g : -g;
}

// Whether a path refracted at x on t's triangle, from `from` to `to` (on opposite sides of its
// geometric plane), takes the law's other root. The law makes h = eta_f w_f + eta_t w_t (unit
// directions to the neighbours, indices of their geometric sides) parallel to the shading normal,
// so both directions lie on one side of the shading plane exactly when w_f . h and w_t . h have
// one sign; no normal is needed.
[[nodiscard]] inline bool refraction_mirrored(const TraceVertex &t, const Vec3 &from, const Vec3 &x, const Vec3 &to) {
    const Vec3 g = oriented_normal(t);
    const double ef = dot(from - t.p0, g) > 0.0 ? 1.0 : t.eta, et = dot(to - t.p0, g) > 0.0 ? 1.0 : t.eta;
    const double c = dot(normalize(from - x), normalize(to - x));
    return (ef + et * c) * (ef * c + et) > 0.0;
}

struct LightJacobian {
    bool valid = false;   // false: the ray misses a plane, or is totally reflected
    Vec3 landing;         // where the traced ray meets the receiver plane
    double area = 0.0;    // |dA / domega| on the receiver plane (area per steradian)
    double cos_in[8] = {};  // |cos| of incidence at each vertex, in trace order (light first)
    bool front[8] = {};     // the ray arrives at each vertex on the side its shading normal faces
    double eta_i[8] = {}, eta_t[8] = {};  // indices before and after each refraction (1, 1 for R)
};

// Traces from `light` along `dir` (unit, towards the first vertex) through vertices[0..k-1] in
// that order (the light's side first) to the plane through `receiver` with unit normal
// `receiver_normal`. k <= 8. No allocation, no exceptions.
[[nodiscard]] inline LightJacobian light_jacobian(const Vec3 &light, const Vec3 &dir, const TraceVertex *vertices, int k,
                                                  const Vec3 &receiver, const Vec3 &receiver_normal) {
    LightJacobian out;
    Vec3 t1, t2;
    orthonormal_basis(dir, t1, t2);
    // omega(a, b) = normalize(dir + a t1 + b t2): at a = b = 0 (a, b) are solid-angle coordinates
    DVec d = {{dir.x, t1.x, t2.x}, {dir.y, t1.y, t2.y}, {dir.z, t1.z, t2.z}};
    d = normalize(d);
    DVec o = constant(light);
    for (int i = 0; i < k && i < 8; ++i) {
        const TraceVertex &tv = vertices[i];
        // o + t d = p0 + u e1 + v e2 (Cramer's rule)
        const Vec3 F = cross(tv.e1, tv.e2);
        const Dual2 den = -1.0 * dot(d, F);
        if (!(std::fabs(den.v) > 0.0)) return out;
        const DVec r = o - constant(tv.p0);
        const Dual2 t = dot(r, F) / den;
        // u = -(d . (r x e2)) / den, v = (d . (r x e1)) / den
        const DVec rxe2 = cross(r, tv.e2), rxe1 = cross(r, tv.e1);
        const Dual2 uu = -1.0 * dot(d, rxe2) / den, vv = dot(d, rxe1) / den;
        if (!(t.v > 0.0)) return out;
        const DVec x = o + t * d;
        DVec n = constant(tv.n0) + uu * constant(tv.dn1) + vv * constant(tv.dn2);
        n = normalize(n);
        Dual2 c = -1.0 * dot(d, n);  // cos of incidence against n
        out.front[i] = c.v > 0.0;
        out.eta_i[i] = out.eta_t[i] = 1.0;
        if (tv.reflect) {
            d = d + (2.0 * c) * n;
        } else {
            // indices by the geometric side the ray comes from (METHOD.md section 2)
            const bool outside = dot(Vec3{o.x.v, o.y.v, o.z.v} - tv.p0, oriented_normal(tv)) > 0.0;
            const double eta_i = outside ? 1.0 : tv.eta, eta_t = outside ? tv.eta : 1.0;
            if (c.v < 0.0) {  // n towards the incoming side
                n = Dual2{-1.0} * n;
                c = -c;
            }
            out.eta_i[i] = eta_i;
            out.eta_t[i] = eta_t;
            const double ratio = eta_i / eta_t;
            const Dual2 k2 = Dual2{1.0} - (ratio * ratio) * (Dual2{1.0} - c * c);
            if (!(k2.v >= 0.0)) return out;  // total internal reflection
            // across the shading plane, or (mirrored) back to the incoming side of it
            d = ratio * d + (ratio * c - (tv.mirrored ? -1.0 : 1.0) * sqrt(k2)) * n;
        }
        out.cos_in[i] = std::fabs(c.v);
        o = x;
    }
    const Dual2 den = dot(d, receiver_normal);
    if (!(std::fabs(den.v) > 0.0)) return out;
    const Dual2 t = dot(constant(receiver) - o, receiver_normal) / den;
    if (!(t.v > 0.0)) return out;
    const DVec y = o + t * d;
    out.landing = {y.x.v, y.y.v, y.z.v};
    const Vec3 ya{y.x.d0, y.y.d0, y.z.d0}, yb{y.x.d1, y.y.d1, y.z.d1};
    out.area = std::fabs(dot(cross(ya, yb), receiver_normal));
    out.valid = std::isfinite(out.area);
    return out;
}

// Unpolarized Fresnel reflectance of a dielectric interface for |cos| of incidence cos_i, from
// index eta_i into eta_t (1 under total internal reflection).
[[nodiscard]] inline double fresnel_dielectric(double cos_i, double eta_i, double eta_t) {
    cos_i = std::fabs(cos_i);
    const double s2 = (eta_i / eta_t) * (eta_i / eta_t) * (1.0 - cos_i * cos_i);
    if (s2 >= 1.0) return 1.0;
    const double cos_t = std::sqrt(1.0 - s2);
    const double rs = (eta_i * cos_i - eta_t * cos_t) / (eta_i * cos_i + eta_t * cos_t);
    const double rp = (eta_t * cos_i - eta_i * cos_t) / (eta_t * cos_i + eta_i * cos_t);
    return 0.5 * (rs * rs + rp * rp);
}

// Unpolarized Fresnel reflectance of a conductor with complex index eta + i k (outside index 1).
[[nodiscard]] inline double fresnel_conductor(double cos_i, double eta, double k) {
    cos_i = std::fabs(cos_i);
    const std::complex<double> n(eta, k);
    const double sin2 = 1.0 - cos_i * cos_i;
    const std::complex<double> cos_t = std::sqrt(1.0 - sin2 / (n * n));
    const std::complex<double> rs = (cos_i - n * cos_t) / (cos_i + n * cos_t);
    const std::complex<double> rp = (n * cos_i - cos_t) / (n * cos_i + cos_t);
    return 0.5 * (std::norm(rs) + std::norm(rp));
}

}  // namespace specpoly
