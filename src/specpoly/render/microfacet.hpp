// Mitsuba 3's isotropic microfacet model, as its `roughconductor` and `roughplastic` evaluate it:
// the normal distribution D (GGX or Beckmann), Smith's shadowing-masking G1 (Beckmann's with
// Mitsuba's rational fit), sampling of the visible normals, and `roughplastic`'s precomputed
// tables of the coating's rough transmittance, computed with Mitsuba's quadrature so that its
// eval is matched to 1e-4 (tests/scene/test_receivers.py; measured worst 8.8e-6 over GGX and Beckmann,
// alpha 0.05 to 0.8, indices 0.8 to 1.5).
// Plain functions; no allocation, no exceptions.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>

#include "specpoly/math/constants.hpp"
#include "specpoly/math/vec3.hpp"

namespace specpoly {

// Mitsuba's microfacet normal distribution D at a microfacet normal with cosine cos_h to the
// shading normal, roughness alpha.
[[nodiscard]] inline double microfacet_d(double cos_h, double alpha, bool ggx) {
    if (!(cos_h > 0.0)) return 0.0;
    const double c2 = cos_h * cos_h, t2 = (1.0 - c2) / c2, a2 = alpha * alpha;
    if (ggx) {
        const double k = 1.0 + t2 / a2;
        return 1.0 / (kPi * a2 * c2 * c2 * k * k);
    }
    return std::exp(-t2 / a2) / (kPi * a2 * c2 * c2);
}

// Mitsuba's Smith shadowing-masking for one direction v (cosine cos_v to the shading normal;
// v . m its cosine to the microfacet normal), with Beckmann's rational approximation.
[[nodiscard]] inline double smith_g1(double cos_v, double v_dot_m, double alpha, bool ggx) {
    if (!(v_dot_m * cos_v > 0.0)) return 0.0;  // the back of a microfacet is not seen from the front
    const double xy = alpha * alpha * std::max(0.0, 1.0 - cos_v * cos_v);
    if (xy == 0.0) return 1.0;
    const double t = xy / (cos_v * cos_v);
    if (ggx) return 2.0 / (1.0 + std::sqrt(1.0 + t));
    const double a = 1.0 / std::sqrt(t);
    return a >= 1.6 ? 1.0 : (3.535 * a + 2.181 * a * a) / (1.0 + 2.276 * a + 2.577 * a * a);
}

// The inverse error function on (-1, 1): Giles' single-precision polynomial ("Approximating the
// erfinv function", GPU Computing Gems, 2011) refined by two Newton steps on std::erf, which
// take its 1e-7 relative error to the double's; +-inf at +-1, NaN outside [-1, 1].
[[nodiscard]] double erfinv(double x);

// A microfacet normal of Mitsuba's visible-normal sampling (Heitz and d'Eon 2014; GGX by
// Heitz's 2018 projection of a concentric disk sample, Beckmann by Mitsuba's numerical
// inversion: three Newton steps in the erf domain) for the direction wi = (sqrt(1 - mu^2), 0, mu)
// and the point (u1, u2) of [0, 1]^2. The same map as Mitsuba's, so that a quadrature over it
// gives Mitsuba's sums.
[[nodiscard]] Vec3 sample_visible_normal(double mu, double u1, double u2, double alpha, bool ggx);

// Mitsuba's `roughplastic` precomputes, per material, the coating's transmittance at kRoughRes
// cosines mu_i = max(1e-6, i / (kRoughRes - 1)) (the fraction of light from a direction of
// cosine mu that refracts through the rough interface and is not masked), interpolated linearly
// in mu, and the internal reflectance: the mean over the same cosines of the interface's
// reflectance from inside (index 1 / eta) times 2 mu. Both by Gauss-Legendre quadrature over the
// visible normals, 32 x 32 nodes where the index seen is above 1, 128 x 128 where below (total
// internal reflection makes the integrand kink). The same rule, not a converged integral: with
// 400 x 400 nodes the GGX transmittance moves by up to 5e-4 and 1 / (1 - internal reflectance)
// by up to 2e-4 (alpha 0.05 to 0.8, eta 1.1 and 1.5), more than the 1e-4 asked of the match.
inline constexpr int kRoughRes = 64;

struct RoughTransmittance {
    std::array<double, kRoughRes> transmittance{};
    double internal_reflectance = 0.0;
    // The transmittance at cosine mu in [0, 1], linear between the tabulated cosines.
    [[nodiscard]] double at(double mu) const {
        const double x = std::clamp(mu, 0.0, 1.0) * (kRoughRes - 1);
        const int i = std::min(static_cast<int>(x), kRoughRes - 2);
        const double w = x - i;
        return (1.0 - w) * transmittance[static_cast<std::size_t>(i)] + w * transmittance[static_cast<std::size_t>(i + 1)];
    }
};

// The tables of a rough dielectric interface of roughness alpha and relative index eta (> 0,
// != 1): 25 to 60 ms on one core (a million integrand evaluations, most in the 128 x 128 rule),
// once per material when the Renderer is built.
[[nodiscard]] RoughTransmittance rough_transmittance(double alpha, double eta, bool ggx);

}  // namespace specpoly
