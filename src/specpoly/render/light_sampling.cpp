#include "specpoly/render/light_sampling.hpp"

#include "specpoly/render/sampling.hpp"

namespace specpoly {

void sample_emitters(const RenderContext &ctx, std::uint64_t key, std::vector<Emitter> &out) {
    const RenderScene &s = ctx.scene;
    out.clear();
    for (std::size_t li = 0; li < s.point_lights.size(); ++li) {
        const auto &I = s.point_lights[li].intensity;
        out.push_back({s.point_lights[li].position, Vec3{}, {I[0], I[1], I[2]}, false, static_cast<int>(li), 0,
                       &s.point_lights[li]});
    }
    const int n = ctx.cfg.light_samples;
    for (std::size_t li = 0; li < s.area_lights.size(); ++li) {
        const RenderAreaLight &al = s.area_lights[li];
        const double w = al.area() / n;
        // The points: a rank-1 lattice (the Fibonacci lattice, ((j + 1/2) / N, j / phi) mod 1)
        // shifted by one random offset per pixel sample and light (Cranley-Patterson rotation),
        // the same for every shading point of this pixel sample (seeded, thread-independent).
        // Every point is uniform on the light (unbiased), and together they are stratified: the
        // variance of a smooth integrand falls faster than 1 / N.
        const std::uint64_t h = mix(key ^ mix(0x632be59bd9b4e019ULL * (li + 1)));
        const double r1 = unit(h), r2 = unit(mix(h));
        for (int j = 0; j < n; ++j) {
            double s1, s2;
            light_lattice(j, n, r1, r2, s1, s2);
            Emitter em;
            al.sample(s1, s2, em.y, em.n);
            for (int k = 0; k < 3; ++k) em.I[k] = al.radiance[static_cast<std::size_t>(k)] * w;
            em.oriented = true;
            em.light = static_cast<int>(s.point_lights.size() + li);
            em.cell = ctx.beams.cell(em.light, s1, s2);
            out.push_back(em);
        }
    }
}

}  // namespace specpoly
