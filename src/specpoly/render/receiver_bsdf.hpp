// The BSDF of a receiver, the surface whose shading point gathers direct light and caustics: a
// Lambertian surface (albedo / pi, or its texture), Mitsuba 3's `roughconductor` (isotropic GGX
// or Beckmann microfacets, Smith shadowing-masking, conductor Fresnel) or the diffuse part of its
// `plastic` (a Lambertian base under a smooth dielectric coating; the coating's own reflection
// is a delta, followed by camera rays), evaluated as Mitsuba evaluates them
// (tests/scene/test_receivers.py: against its bsdf.eval on random directions, relative error
// below 1e-4). Plain functions; no allocation, no exceptions.
#pragma once

#include <algorithm>
#include <cmath>

#include "specpoly/math/constants.hpp"
#include "specpoly/render/contribution.hpp"
#include "specpoly/render/scene.hpp"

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

// Mitsuba's fit (Egan and Hilgeman 1973) of the diffuse Fresnel reflectance of an interface of
// relative index eta: the share of uniformly diffuse light inside a plastic's coating that the
// coating sends back in (at eta = 1 / 1.5, 0.596).
[[nodiscard]] inline double fresnel_diffuse_reflectance(double eta) {
    if (eta < 1.0) return 0.0636 / eta + eta * (eta * -1.4399 + 0.7099) + 0.6681;
    const double r = 1.0 / eta, r2 = r * r, r3 = r2 * r, r4 = r3 * r, r5 = r4 * r;
    return 0.919317 - 3.4793 * r + 6.75335 * r2 - 7.80989 * r3 + 4.98554 * r4 - 1.36881 * r5;
}

struct ReceiverBsdf {
    bool lambertian = true;
    double albedo[3] = {0, 0, 0};  // Lambertian: the reflectance at the point (plastic: its base's)
    const RenderMaterial *m = nullptr;
    Vec3 n, ng, wo;  // glossy: unit shading and geometric normals on the viewer's side, unit view direction

    // A glossy receiver's f(wi, wo) cos_s(wi) / cos_g(wi) for the unit direction wi to the
    // light side: the factor that turns irradiance on the geometric plane, from wi, into
    // radiance towards wo (the shading cosine is Mitsuba's; for flat receivers cos_s = cos_g).
    void weight(const Vec3 &wi, double out[3]) const {
        const double cv = dot(wo, n), cl = dot(wi, n), cg = dot(wi, ng);
        for (int k = 0; k < 3; ++k) out[k] = 0.0;
        if (!(cv > 0.0 && cl > 0.0 && cg > 0.0)) return;
        if (m->type == MaterialType::plastic) {
            // the light refracted in through the coating, scattered by the base (reflected back
            // and forth inside the coating: 1 / (1 - fdr)), and refracted out
            const double ti = 1.0 - fresnel_dielectric(cv, 1.0, m->eta), to = 1.0 - fresnel_dielectric(cl, 1.0, m->eta);
            const double fdr = fresnel_diffuse_reflectance(1.0 / m->eta);
            const double base = ti * to / (kPi * m->eta * m->eta) * cl / cg;
            for (int k = 0; k < 3; ++k) out[k] = albedo[k] / (1.0 - (m->nonlinear ? albedo[k] * fdr : fdr)) * base;
            return;
        }
        const Vec3 h = normalize(wi + wo);
        const double D = microfacet_d(dot(h, n), m->alpha, m->ggx);
        const double G = smith_g1(cv, dot(wo, h), m->alpha, m->ggx) * smith_g1(cl, dot(wi, h), m->alpha, m->ggx);
        if (!(D * G > 0.0)) return;
        const double base = D * G / (4.0 * cv * cg);
        for (int k = 0; k < 3; ++k) out[k] = base * fresnel_conductor(dot(wo, h), m->eta3[k], m->k3[k]) * m->specular[k];
    }
};

// The receiver at barycentrics (u, v) of face f with unit shading normal ns and geometric normal
// ng (both oriented like the vertex normals), seen along the unit direction wo: its material's
// BSDF there. A twosided material seen from behind is evaluated with the normals turned to the
// viewer, as Mitsuba's `twosided` does.
[[nodiscard]] inline ReceiverBsdf receiver_bsdf(const RenderScene &s, const RenderMaterial &m, std::int64_t f, double u,
                                                double v, const Vec3 &ns, const Vec3 &ng, const Vec3 &wo) {
    ReceiverBsdf b;
    if (m.type == MaterialType::diffuse) {
        diffuse_albedo(s, m, f, u, v, b.albedo);
        return b;
    }
    b.lambertian = false;
    b.m = &m;
    if (m.type == MaterialType::plastic) diffuse_albedo(s, m, f, u, v, b.albedo);
    const bool flip = dot(wo, ns) < 0.0;
    b.n = flip ? -ns : ns;
    b.ng = flip ? -ng : ng;
    b.wo = wo;
    return b;
}

}  // namespace specpoly
