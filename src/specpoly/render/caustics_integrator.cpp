#include "specpoly/render/caustics_integrator.hpp"

#include <cmath>
#include <limits>
#include <vector>

#include "specpoly/math/constants.hpp"
#include "specpoly/render/chain_gather.hpp"
#include "specpoly/render/contribution.hpp"
#include "specpoly/render/light_sampling.hpp"
#include "specpoly/render/ray_offsets.hpp"
#include "specpoly/render/sampled_caustics.hpp"
#include "specpoly/render/sampling.hpp"
#include "specpoly/render/timer.hpp"

namespace specpoly {

void CausticsIntegrator::shade(const Vec3 &x, const Vec3 &ng_in, const Vec3 &wo, const ReceiverBsdf &b, std::uint64_t key,
                               const std::uint8_t *skip, double out[3], RenderStats &st) const {
    ++st.shading_points;
    const Vec3 ng = dot(ng_in, wo) >= 0.0 ? ng_in : -ng_in;
    double e[3] = {0, 0, 0};  // irradiance
    thread_local std::vector<Emitter> emitters;  // reused: no allocation per call
    sample_emitters(ctx_, key, emitters);
    const std::size_t lights = ctx_.lights();
    const ReceiverBsdf *glossy = b.lambertian ? nullptr : &b;
    const CausticMethod method = ctx_.cfg.caustics;
    for (std::size_t j = 0; j < emitters.size(); ++j) {
        const Emitter &em = emitters[j];
        const Vec3 &L = em.y;
        // direct light
        const Vec3 l = L - x;
        const double r2 = dot(l, l), c = dot(l, ng) / std::sqrt(r2);
        // the emitter's cosine towards x, or a spot's falloff
        const double cy = em.oriented ? -dot(l, em.n) / std::sqrt(r2) : em.falloff(-1.0 * l);
        if (c > 0.0 && cy > 0.0) {
            if (ctx_.visible(x, L, st)) {
                double w[3] = {1, 1, 1};
                if (!b.lambertian) b.weight((1.0 / std::sqrt(r2)) * l, w);
                for (int k = 0; k < 3; ++k) e[k] += em.I[k] * cy * c / r2 * w[k];
            }
        }
        // caustics: every specular chain to the emitter, but those the pixel takes from a splat
        // (or a baseline's estimate of them, sampled_caustics.hpp; path tracing's follows)
        for (std::size_t ci = 0; ci < ctx_.chains.size(); ++ci) {
            if (skip && skip[ci * lights + static_cast<std::size_t>(em.light)]) continue;
            switch (method) {
                case CausticMethod::solver: gather_chain(ctx_, ci, em, x, ng, glossy, st, e); break;
                case CausticMethod::mnee: mnee_chain(ctx_, ci, em, x, ng, glossy, st, e); break;
                case CausticMethod::sms:
                case CausticMethod::sms_biased:
                    sms_chain(ctx_, ci, em, x, ng, glossy, method == CausticMethod::sms_biased, mix(key ^ mix(j)), st, e);
                    break;
                case CausticMethod::path_tracing: break;
            }
        }
    }
    if (method == CausticMethod::path_tracing) pt_caustics(ctx_, x, ng, glossy, key, st, e);
    const RenderEnvironment &env = ctx_.scene.environment;
    if (env.active()) {
        // the environment's direct light: light_samples directions, cosine-weighted about ng
        // (pdf cos / pi, so each unoccluded one adds pi / n of its radiance to the irradiance),
        // a lattice shifted once per pixel sample as an area light's points are
        const int n = ctx_.cfg.light_samples;
        const std::uint64_t h = mix(key ^ 0x9e6c63d0676a9a99ULL);
        const double r1 = unit(h), r2 = unit(mix(h));
        Vec3 t1, t2;
        orthonormal_basis(ng, t1, t2);
        for (int j = 0; j < n; ++j) {
            double s1, s2;
            light_lattice(j, n, r1, r2, s1, s2);
            const Vec3 w = cosine_direction(ng, t1, t2, s1, s2);
            if (!ctx_.escapes(x, w, st)) continue;
            double f[3] = {1, 1, 1}, L[3];
            if (!b.lambertian) b.weight(w, f);
            env.eval(w, L);
            for (int k = 0; k < 3; ++k) e[k] += kPi / n * L[k] * f[k];
        }
    }
    // a Lambertian receiver's radiance is albedo / pi times the irradiance; a glossy one's
    // contributions are weighted by its BSDF already
    for (int k = 0; k < 3; ++k) out[k] += b.lambertian ? b.albedo[k] / kPi * e[k] : e[k];
}

void CausticsIntegrator::radiance(const Vec3 &o, const Vec3 &d, int depth, const double weight[3], std::uint64_t key,
                                  const std::uint8_t *skip, double out[3], RenderStats &st) const {
    const RenderScene &s = ctx_.scene;
    Hit h;
    // an area light in front of the surface: its radiance
    const RenderAreaLight *seen = ctx_.trace(o, d, h, st);
    if (seen) {
        for (int k = 0; k < 3; ++k) out[k] += weight[k] * seen->radiance[static_cast<std::size_t>(k)];
        return;
    }
    if (h.face < 0) {  // the environment, if any
        if (s.environment.active()) {
            double L[3];
            s.environment.eval(d, L);
            for (int k = 0; k < 3; ++k) out[k] += weight[k] * L[k];
        }
        return;
    }
    const auto &fc = s.faces[static_cast<std::size_t>(h.face)];
    const Vec3 &p0 = s.positions[static_cast<std::size_t>(fc[0])], &p1 = s.positions[static_cast<std::size_t>(fc[1])],
               &p2 = s.positions[static_cast<std::size_t>(fc[2])];
    const Vec3 x = o + h.t * d;
    Vec3 ng = normalize(cross(p1 - p0, p2 - p0));
    const Vec3 ns = shading_normal(s, h.face, h.u, h.v);
    if (dot(ng, ns) < 0.0) ng = -ng;  // orient like the normals (outside)
    const RenderMaterial &m = ctx_.material(h.face);
    const Vec3 wd = normalize(d);
    const double cos_i = -dot(wd, ns);
    // one-sided materials are black from behind their shading normal (Mitsuba's diffuse and
    // conductor: no light scatters towards a viewer there)
    if (m.type != MaterialType::dielectric && !m.twosided && !(cos_i > 0.0)) return;
    if (is_receiver(m.type)) {
        double c[3] = {0, 0, 0};
        shade(x, ng, -wd, receiver_bsdf(s, m, h.face, h.u, h.v, ns, ng, -wd), key, depth == 0 ? skip : nullptr, c, st);
        for (int k = 0; k < 3; ++k) out[k] += weight[k] * c[k];
        if (m.type != MaterialType::plastic || depth >= ctx_.cfg.max_delta) return;
        // a plastic's coating: a smooth dielectric's reflection, times its specular reflectance
        // (Mitsuba's plastic is one-sided: cos_i > 0 here, or twosided about the viewer's side)
        const double c_i = std::fabs(cos_i), F = fresnel_dielectric(c_i, 1.0, m.eta);
        double w[3];
        for (int k = 0; k < 3; ++k) w[k] = weight[k] * F * m.specular[k];
        radiance(x, wd + (2.0 * cos_i) * ns, depth + 1, w, key, nullptr, out, st);
        return;
    }
    if (depth >= ctx_.cfg.max_delta) return;
    const Vec3 refl = wd + (2.0 * cos_i) * ns;
    if (m.type == MaterialType::conductor) {
        double w[3];
        for (int k = 0; k < 3; ++k) w[k] = weight[k] * fresnel_conductor(cos_i, m.eta3[k], m.k3[k]) * m.specular[k];
        radiance(x, refl, depth + 1, w, key, nullptr, out, st);
        return;
    }
    // dielectric: both branches (deterministic); radiance scales by (eta_i / eta_t)^2 across
    const bool entering = dot(wd, ng) < 0.0;
    const double eta_i = entering ? 1.0 : m.eta, eta_t = entering ? m.eta : 1.0;
    const Vec3 n = cos_i >= 0.0 ? ns : -ns;
    const double c = std::fabs(cos_i);
    const double F = fresnel_dielectric(c, eta_i, eta_t);
    double wr[3];
    for (int k = 0; k < 3; ++k) wr[k] = weight[k] * F;
    radiance(x, wd + (2.0 * c) * n, depth + 1, wr, key, nullptr, out, st);
    const double r = eta_i / eta_t, k2 = 1.0 - r * r * (1.0 - c * c);
    if (k2 >= 0.0 && F < 1.0) {
        const Vec3 t = r * wd + (r * c - std::sqrt(k2)) * n;
        double wt[3];
        for (int k = 0; k < 3; ++k) wt[k] = weight[k] * (1.0 - F) * r * r;
        radiance(x, t, depth + 1, wt, key, nullptr, out, st);
    }
}

}  // namespace specpoly
