// Seeded, thread-independent sample values: a hash of the pixel, sample and light indices
// (splitmix64) mapped to [0, 1), and the rank-1 lattice that places an area light's points.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "specpoly/math/constants.hpp"
#include "specpoly/math/vec3.hpp"

namespace specpoly {

// A well-mixed 64-bit hash (splitmix64).
[[nodiscard]] inline std::uint64_t mix(std::uint64_t x) {
    x += 0x9e3779b97f4a7c15ULL;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
    return x ^ (x >> 31);
}

// The top 53 bits of h as a double in [0, 1).
[[nodiscard]] inline double unit(std::uint64_t h) { return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0); }

// A stream of sample values from one seeded state: the sampling baselines' many random choices
// per shading point (sampled_caustics.hpp).
struct Rng {
    std::uint64_t state;
    [[nodiscard]] double next() {
        state = mix(state);
        return unit(state);
    }
};

// 1 / phi, the golden ratio's fractional part: the rank-1 lattice's second generator.
inline constexpr double kGoldenFraction = 0.6180339887498949;

// Point j of the rank-1 lattice of n points ((j + 1/2) / n, j / phi) mod 1 (the Fibonacci
// lattice), shifted by (r1, r2) (Cranley-Patterson rotation; 0, 0: unshifted).
inline void light_lattice(int j, int n, double r1, double r2, double &s1, double &s2) {
    s1 = (j + 0.5) / n + r1;
    s2 = j * kGoldenFraction + r2;
    s1 -= std::floor(s1);
    s2 -= std::floor(s2);
}

// The direction of lattice point (s1, s2) cosine-weighted about the unit normal n (t1, t2 its
// tangents): density cos / pi, so that each of n directions estimates an irradiance by pi L / n.
[[nodiscard]] inline Vec3 cosine_direction(const Vec3 &n, const Vec3 &t1, const Vec3 &t2, double s1, double s2) {
    const double r = std::sqrt(s1), phi = 2.0 * kPi * s2;
    return (r * std::cos(phi)) * t1 + (r * std::sin(phi)) * t2 + std::sqrt(std::max(0.0, 1.0 - s1)) * n;
}

}  // namespace specpoly
