// The BSDF of a receiver, the surface whose shading point gathers direct light and caustics: a
// Lambertian surface (albedo / pi, or its texture), Mitsuba 3's `roughconductor` (isotropic GGX
// or Beckmann microfacets, Smith shadowing-masking, conductor Fresnel: microfacet.hpp), the
// diffuse part of its `plastic` (a Lambertian base under a smooth dielectric coating; the
// coating's own reflection is a delta, followed by camera rays) or its `roughplastic` (the same
// base under a rough coating: the coating's glossy reflection plus the base's light through
// the coating's tabulated rough transmittance), evaluated as Mitsuba evaluates them
// (tests/scene/test_receivers.py: against its bsdf.eval on random directions, relative error
// below 1e-4). Plain functions; no allocation, no exceptions.
#pragma once

#include <algorithm>
#include <cmath>

#include "specpoly/math/constants.hpp"
#include "specpoly/render/contribution.hpp"
#include "specpoly/render/microfacet.hpp"
#include "specpoly/render/scene.hpp"

namespace specpoly {

// Mitsuba's fit (Egan and Hilgeman 1973) of the diffuse Fresnel reflectance of an interface of
// relative index eta: the share of uniformly diffuse light inside a plastic's coating that the
// coating sends back in (at eta = 1 / 1.5, 0.596).
[[nodiscard]] inline double fresnel_diffuse_reflectance(double eta) {
    if (eta < 1.0) return 0.0636 / eta + eta * (eta * -1.4399 + 0.7099) + 0.6681;
    const double r = 1.0 / eta, r2 = r * r, r3 = r2 * r, r4 = r3 * r, r5 = r4 * r;
    return 0.919317 - 3.4793 * r + 6.75335 * r2 - 7.80989 * r3 + 4.98554 * r4 - 1.36881 * r5;
}

// What is wrong with material m's values (a phrase for an error message), or nullptr: an unknown
// type, non-finite values, a roughness that is not positive, an index of refraction out of range
// (a plastic's in [1e-4, 1e4], and a smooth plastic's within the range of Mitsuba's fit of its
// internal reflectance, which leaves [0, 1) above an index of about 3.9: its BSDF would turn
// negative, as Mitsuba's does).
[[nodiscard]] inline const char *material_error(const RenderMaterial &m) {
    const auto finite3 = [](const double *v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); };
    const MaterialType t = m.type;
    if (t != MaterialType::diffuse && t != MaterialType::conductor && t != MaterialType::dielectric &&
        t != MaterialType::rough_conductor && t != MaterialType::plastic && t != MaterialType::rough_plastic)
        return "unknown type";
    if ((t == MaterialType::rough_conductor || t == MaterialType::rough_plastic) && !(m.alpha > 0.0 && std::isfinite(m.alpha)))
        return "alpha must be positive and finite";
    if (!finite3(m.albedo) || !finite3(m.eta3) || !finite3(m.k3) || !finite3(m.specular)) return "values must be finite";
    if (t == MaterialType::dielectric && !(m.eta > 0.0 && std::isfinite(m.eta))) return "eta must be positive and finite";
    if ((t == MaterialType::plastic || t == MaterialType::rough_plastic) && !(m.eta >= 1e-4 && m.eta <= 1e4 && m.eta != 1.0))
        return "a plastic's eta must be in [1e-4, 1e4] and differ from 1";
    if (t == MaterialType::plastic) {
        const double fdr = fresnel_diffuse_reflectance(1.0 / m.eta);
        if (!(fdr >= 0.0 && fdr < 1.0)) return "a plastic's eta is outside the range of Mitsuba's fit of its internal reflectance";
    }
    return nullptr;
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
        const double base = D * G > 0.0 ? D * G / (4.0 * cv * cg) : 0.0;
        if (m->type == MaterialType::rough_plastic) {
            // the coating's glossy reflection (dielectric Fresnel), and the base's light through
            // the coating's rough transmittance both ways (its table: microfacet.hpp)
            const double spec = base * fresnel_dielectric(dot(wo, h), 1.0, m->eta);
            const double ri = m->rough.internal_reflectance;
            const double diff = m->rough.at(cv) * m->rough.at(cl) / (kPi * m->eta * m->eta) * cl / cg;
            for (int k = 0; k < 3; ++k)
                out[k] = spec * m->specular[k] + albedo[k] / (1.0 - (m->nonlinear ? albedo[k] * ri : ri)) * diff;
            return;
        }
        if (!(base > 0.0)) return;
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
    if (m.type == MaterialType::plastic || m.type == MaterialType::rough_plastic) diffuse_albedo(s, m, f, u, v, b.albedo);
    const bool flip = dot(wo, ns) < 0.0;
    b.n = flip ? -ns : ns;
    b.ng = flip ? -ng : ng;
    b.wo = wo;
    return b;
}

}  // namespace specpoly
