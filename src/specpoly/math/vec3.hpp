// Small double-precision 3-vector used by every kernel. Header-only so the solver's inner loops
// inline it; no allocation, no exceptions.
#pragma once

#include <algorithm>
#include <cmath>

namespace specpoly {

struct Vec3 {
    double x = 0.0, y = 0.0, z = 0.0;

    constexpr Vec3() = default;
    constexpr Vec3(double x_, double y_, double z_) : x(x_), y(y_), z(z_) {}

    [[nodiscard]] constexpr double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    constexpr Vec3 &operator+=(const Vec3 &o) { x += o.x; y += o.y; z += o.z; return *this; }
    constexpr Vec3 &operator-=(const Vec3 &o) { x -= o.x; y -= o.y; z -= o.z; return *this; }
    constexpr Vec3 &operator*=(double s) { x *= s; y *= s; z *= s; return *this; }
};

[[nodiscard]] constexpr Vec3 operator+(const Vec3 &a, const Vec3 &b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
[[nodiscard]] constexpr Vec3 operator-(const Vec3 &a, const Vec3 &b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
[[nodiscard]] constexpr Vec3 operator-(const Vec3 &a) { return {-a.x, -a.y, -a.z}; }
[[nodiscard]] constexpr Vec3 operator*(double s, const Vec3 &a) { return {s * a.x, s * a.y, s * a.z}; }
[[nodiscard]] constexpr Vec3 operator*(const Vec3 &a, double s) { return {s * a.x, s * a.y, s * a.z}; }
[[nodiscard]] constexpr double dot(const Vec3 &a, const Vec3 &b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
[[nodiscard]] constexpr Vec3 cross(const Vec3 &a, const Vec3 &b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
[[nodiscard]] inline double norm(const Vec3 &a) { return std::sqrt(dot(a, a)); }
[[nodiscard]] inline double max_abs(const Vec3 &a) { return std::max(std::fabs(a.x), std::max(std::fabs(a.y), std::fabs(a.z))); }
// The length without under- or overflow of the squares (norm() loses vectors below 1e-154 and
// above 1e154): the largest component times the length of the vector divided by it. For the
// set-up of a query and its checks, not for kernels (a division and a branch more).
[[nodiscard]] inline double scaled_norm(const Vec3 &a) {
    const double m = max_abs(a);
    if (!(m > 0.0) || !std::isfinite(m)) return m;
    return m * norm(Vec3{a.x / m, a.y / m, a.z / m});
}
// Returns the zero vector for a zero input instead of NaN; callers test the norm when it matters.
[[nodiscard]] inline Vec3 normalize(const Vec3 &a) {
    const double l = norm(a);
    return l > 0.0 ? (1.0 / l) * a : Vec3{};
}
[[nodiscard]] inline bool is_finite(const Vec3 &a) {
    return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z);
}

// An orthonormal pair (s, t) perpendicular to the unit vector n (Duff et al. 2017, "Building an
// Orthonormal Basis, Revisited"): branch-free except for the sign, stable for every direction.
inline void orthonormal_basis(const Vec3 &n, Vec3 &s, Vec3 &t) {
    const double sign = std::copysign(1.0, n.z);
    const double a = -1.0 / (sign + n.z);
    const double b = n.x * n.y * a;
    s = {1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x};
    t = {b, sign + n.y * n.y * a, -n.y};
}

}  // namespace specpoly
