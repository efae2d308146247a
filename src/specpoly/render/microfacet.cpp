#include "specpoly/render/microfacet.hpp"

#include <limits>
#include <vector>

#include "specpoly/render/contribution.hpp"

namespace specpoly {

double erfinv(double x) {
    if (!(std::fabs(x) < 1.0)) {
        if (x == 1.0) return std::numeric_limits<double>::infinity();
        if (x == -1.0) return -std::numeric_limits<double>::infinity();
        return std::numeric_limits<double>::quiet_NaN();
    }
    double w = -std::log((1.0 - x) * (1.0 + x)), p;
    if (w < 5.0) {
        w -= 2.5;
        p = 2.81022636e-08;
        for (const double c : {3.43273939e-07, -3.5233877e-06, -4.39150654e-06, 0.00021858087, -0.00125372503,
                               -0.00417768164, 0.246640727, 1.50140941})
            p = c + p * w;
    } else {
        w = std::sqrt(w) - 3.0;
        p = -0.000200214257;
        for (const double c : {0.000100950558, 0.00134934322, -0.00367342844, 0.00573950773, -0.0076224613,
                               0.00943887047, 1.00167406, 2.83297682})
            p = c + p * w;
    }
    double y = p * x;
    const double two_over_sqrt_pi = 2.0 / std::sqrt(kPi);
    for (int i = 0; i < 2; ++i) y -= (std::erf(y) - x) / (two_over_sqrt_pi * std::exp(-y * y));
    return y;
}

namespace {

// Shirley and Chiu's concentric map of [0, 1]^2 onto the unit disk.
void concentric_disk(double u1, double u2, double &px, double &py) {
    const double x = 2.0 * u1 - 1.0, y = 2.0 * u2 - 1.0;
    px = py = 0.0;
    if (x == 0.0 && y == 0.0) return;
    const bool steep = std::fabs(x) < std::fabs(y);
    const double r = steep ? y : x, rp = steep ? x : y;
    double phi = 0.25 * kPi * rp / r;
    if (steep) phi = 0.5 * kPi - phi;
    px = r * std::cos(phi);
    py = r * std::sin(phi);
}

// GGX: the slopes of the visible normals of the unit-roughness distribution seen from a
// direction of cosine c (after stretching), for the disk point (px, py): its half towards the
// viewer squeezed by the projected area, lifted to the hemisphere and seen as a slope.
void ggx_visible_slopes(double c, double px, double py, double &sx, double &sy) {
    const double s = std::sqrt(std::max(0.0, 1.0 - c * c)), t = 0.5 * (1.0 + c);
    py = (1.0 - t) * std::sqrt(std::max(0.0, 1.0 - px * px)) + t * py;
    const double pz = std::sqrt(std::max(0.0, 1.0 - px * px - py * py));
    const double inv = 1.0 / (s * py + c * pz);
    sx = (c * py - s * pz) * inv;
    sy = px * inv;
}

// Beckmann: the x slope of a visible normal (unit roughness, cosine c) inverts the visible
// slopes' CDF at u1, written in the erf domain, from the analytic solution at grazing incidence
// with three Newton steps; the y slope is Gaussian, erfinv(2 u2 - 1), independent of c.
double beckmann_visible_slope_x(double c, double u1) {
    const double s = std::sqrt(std::max(0.0, 1.0 - c * c));
    const double tan_i = s / c, cot_i = 1.0 / tan_i, inv_sqrt_pi = 1.0 / std::sqrt(kPi);
    const double maxval = std::erf(cot_i);
    u1 = std::clamp(u1, 1e-6, 1.0 - 1e-6);
    double x = maxval - (maxval + 1.0) * std::erf(std::sqrt(-std::log(u1)));
    u1 *= 1.0 + maxval + inv_sqrt_pi * tan_i * std::exp(-cot_i * cot_i);
    for (int i = 0; i < 3; ++i) {
        const double slope = erfinv(x);
        const double value = 1.0 + x + inv_sqrt_pi * tan_i * std::exp(-slope * slope) - u1;
        x -= value / (1.0 - slope * tan_i);
    }
    return erfinv(x);
}
double beckmann_visible_slope_y(double u2) { return erfinv(2.0 * std::clamp(u2, 1e-6, 1.0 - 1e-6) - 1.0); }

// The cosine of wi = (sqrt(1 - mu^2), 0, mu) stretched to unit roughness (its azimuth stays 0).
double stretched_cos(double mu, double alpha) {
    const double sx = alpha * std::sqrt(std::max(0.0, 1.0 - mu * mu));
    return mu / std::sqrt(sx * sx + mu * mu);
}

// Gauss-Legendre nodes and weights on [-1, 1] (Newton on the Legendre recurrence from
// Chebyshev's roots).
void gauss_legendre(int n, std::vector<double> &x, std::vector<double> &w) {
    x.assign(static_cast<std::size_t>(n), 0.0);
    w.assign(static_cast<std::size_t>(n), 0.0);
    for (int i = 0; i < (n + 1) / 2; ++i) {
        double z = -std::cos(kPi * (i + 0.75) / (n + 0.5)), dp = 1.0;
        for (int it = 0; it < 100; ++it) {
            double p0 = 1.0, p1 = z;
            for (int k = 2; k <= n; ++k) {
                const double p2 = ((2.0 * k - 1.0) * z * p1 - (k - 1.0) * p0) / k;
                p0 = p1;
                p1 = p2;
            }
            dp = n * (z * p1 - p0) / (z * z - 1.0);
            const double step = p1 / dp;
            z -= step;
            if (std::fabs(step) <= 4.0 * kEps * std::fabs(z)) break;
        }
        x[static_cast<std::size_t>(i)] = z;
        x[static_cast<std::size_t>(n - 1 - i)] = -z;
        w[static_cast<std::size_t>(i)] = w[static_cast<std::size_t>(n - 1 - i)] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
}

// A quadrature over the visible normals: n x n Gauss-Legendre nodes on [0, 1]^2 with what of
// Mitsuba's sampling map does not depend on the direction (GGX's disk points, Beckmann's y
// slopes) computed once.
struct VisibleQuadrature {
    int n = 0;
    bool ggx = true;
    std::vector<double> u, w;       // nodes on [0, 1] and their weights (summing to 1)
    std::vector<double> px, py;     // GGX: the disk point of node (a, b) at a * n + b
    std::vector<double> slope_y;    // Beckmann: the y slope of node b

    VisibleQuadrature(int n_, bool ggx_) : n(n_), ggx(ggx_) {
        gauss_legendre(n, u, w);
        for (int i = 0; i < n; ++i) u[static_cast<std::size_t>(i)] = 0.5 * u[static_cast<std::size_t>(i)] + 0.5;
        for (double &x : w) x *= 0.5;
        if (ggx) {
            px.resize(static_cast<std::size_t>(n * n));
            py.resize(static_cast<std::size_t>(n * n));
            for (int a = 0; a < n; ++a)
                for (int b = 0; b < n; ++b)
                    concentric_disk(u[static_cast<std::size_t>(a)], u[static_cast<std::size_t>(b)],
                                    px[static_cast<std::size_t>(a * n + b)], py[static_cast<std::size_t>(a * n + b)]);
        } else {
            slope_y.resize(static_cast<std::size_t>(n));
            for (int b = 0; b < n; ++b) slope_y[static_cast<std::size_t>(b)] = beckmann_visible_slope_y(u[static_cast<std::size_t>(b)]);
        }
    }

    // The fraction of light from wi = (sqrt(1 - mu^2), 0, mu) that a rough interface of index
    // eta (seen from wi's side) transmits (transmit) or reflects, and that leaves unmasked: the
    // mean over its visible normals m of (1 - F) G1(refracted, m) or F G1(reflected, m).
    [[nodiscard]] double interface_fraction(double mu, double alpha, double eta, bool transmit) const {
        const Vec3 wi{std::sqrt(1.0 - mu * mu), 0.0, mu};
        const double c = stretched_cos(mu, alpha);
        double sum = 0.0;
        for (int a = 0; a < n; ++a) {
            const double sx_b = ggx ? 0.0 : beckmann_visible_slope_x(c, u[static_cast<std::size_t>(a)]);
            for (int b = 0; b < n; ++b) {
                double sx = sx_b, sy = 0.0;
                if (ggx)
                    ggx_visible_slopes(c, px[static_cast<std::size_t>(a * n + b)], py[static_cast<std::size_t>(a * n + b)], sx, sy);
                else
                    sy = slope_y[static_cast<std::size_t>(b)];
                const Vec3 m = normalize(Vec3{-alpha * sx, -alpha * sy, 1.0});
                const double cm = dot(wi, m), F = fresnel_dielectric(cm, 1.0, eta);
                double g = 0.0;
                if (transmit) {
                    const double s2 = (1.0 - cm * cm) / (eta * eta);
                    if (s2 < 1.0) {
                        const Vec3 wt = (cm / eta - std::sqrt(1.0 - s2)) * m - (1.0 / eta) * wi;
                        if (wt.z * wi.z < 0.0) g = smith_g1(wt.z, dot(wt, m), alpha, ggx) * (1.0 - F);
                    }
                } else {
                    const Vec3 wr = (2.0 * cm) * m - wi;
                    if (wr.z > 0.0 && wi.z > 0.0) g = smith_g1(wr.z, dot(wr, m), alpha, ggx) * F;
                }
                sum += g * w[static_cast<std::size_t>(a)] * w[static_cast<std::size_t>(b)];
            }
        }
        return sum;
    }
};

}  // namespace

Vec3 sample_visible_normal(double mu, double u1, double u2, double alpha, bool ggx) {
    // stretch wi to unit roughness, sample there, and unstretch the slopes
    const double c = stretched_cos(mu, alpha);
    double sx, sy;
    if (ggx) {
        double px, py;
        concentric_disk(u1, u2, px, py);
        ggx_visible_slopes(c, px, py, sx, sy);
    } else {
        sx = beckmann_visible_slope_x(c, u1);
        sy = beckmann_visible_slope_y(u2);
    }
    return normalize(Vec3{-alpha * sx, -alpha * sy, 1.0});
}

RoughTransmittance rough_transmittance(double alpha, double eta, bool ggx) {
    RoughTransmittance r;
    const VisibleQuadrature outside(eta > 1.0 ? 32 : 128, ggx), inside(1.0 / eta > 1.0 ? 32 : 128, ggx);
    double sum = 0.0;
    for (int i = 0; i < kRoughRes; ++i) {
        const double mu = std::max(1e-6, static_cast<double>(i) / (kRoughRes - 1));
        r.transmittance[static_cast<std::size_t>(i)] = outside.interface_fraction(mu, alpha, eta, true);
        sum += inside.interface_fraction(mu, alpha, 1.0 / eta, false) * mu;
    }
    r.internal_reflectance = 2.0 * sum / kRoughRes;
    return r;
}

}  // namespace specpoly
