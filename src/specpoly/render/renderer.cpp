#include "specpoly/render/renderer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#if defined(__x86_64__) || defined(__i386__)
#include <x86intrin.h>
#endif

#include "specpoly/geometry/triangle.hpp"
#include "specpoly/math/parallel.hpp"
#include "specpoly/render/contribution.hpp"
#include "specpoly/render/ray_offsets.hpp"
#include "specpoly/solver/chain.hpp"
#include "specpoly/solver/pair.hpp"
#include "specpoly/solver/single.hpp"

namespace specpoly {

namespace {

std::vector<double> flat_positions(const RenderScene &s) {
    std::vector<double> p;
    p.reserve(3 * s.positions.size());
    for (const Vec3 &v : s.positions) p.insert(p.end(), {v.x, v.y, v.z});
    return p;
}
std::vector<std::int64_t> flat_faces(const RenderScene &s) {
    std::vector<std::int64_t> f;
    f.reserve(3 * s.faces.size());
    for (const auto &t : s.faces) f.insert(f.end(), {t[0], t[1], t[2]});
    return f;
}

// A well-mixed 64-bit hash (splitmix64) for seeded, thread-independent jitter.
std::uint64_t mix(std::uint64_t x) {
    x += 0x9e3779b97f4a7c15ULL;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
    return x ^ (x >> 31);
}

// 1 / phi, the golden ratio's fractional part: the rank-1 lattice's second generator.
constexpr double kGoldenFraction = 0.6180339887498949;

// Point j of the rank-1 lattice of n points ((j + 1/2) / n, j / phi) mod 1 (the Fibonacci
// lattice), shifted by (r1, r2) (Cranley-Patterson rotation; 0, 0: unshifted).
void light_lattice(int j, int n, double r1, double r2, double &s1, double &s2) {
    s1 = (j + 0.5) / n + r1;
    s2 = j * kGoldenFraction + r2;
    s1 -= std::floor(s1);
    s2 -= std::floor(s2);
}

double unit(std::uint64_t h) { return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0); }

// A cheap clock for the time split: the time-stamp counter on x86 (a few ns to read, against
// ~25 ns for steady_clock, which cost 11% of a `plane` render when read around every solve and
// shadow ray), steady_clock elsewhere. Ticks are converted to seconds per thread at the end of
// its work, by the ratio of steady_clock seconds to ticks over the whole of it.
std::uint64_t ticks() {
#if defined(__x86_64__) || defined(__i386__)
    return __rdtsc();
#else
    return static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
#endif
}

// Adds the ticks since construction to an accumulator (a RenderStats time field, which holds
// ticks until render_region converts it) when it goes out of scope.
class ScopedTimer {
  public:
    explicit ScopedTimer(double &acc) : acc_(acc), t0_(ticks()) {}
    ~ScopedTimer() { acc_ += static_cast<double>(ticks() - t0_); }
    ScopedTimer(const ScopedTimer &) = delete;
    ScopedTimer &operator=(const ScopedTimer &) = delete;

  private:
    double &acc_;
    std::uint64_t t0_;
};

// An area light's beam cells: each about kLightCellWidth x the beams' target half-angle wide as
// seen from the light-side triangles, at most kMaxLightGrid^2 of them, and at most
// kMaxLightCellTriangles cells x light-side triangles (each cell's beams are about as many as a
// point light's, a few per triangle). Measured on `plane` (2048 triangles) under a 0.1 x 0.1
// rectangle (0.59 rad from the nearest point of the sheet's box, ~0.3 from most of the sheet),
// 128x128, 16 light samples, one thread: grids 1, 2, 4, 8, 16
// cost 24.2, 17.5, 14.1, 12.9, 12.1 us per light sample (candidates 34, 14, 7.3, 4.5, 3.4;
// against 29.9 with the hierarchy) for builds of 0, 0.05, 0.36, 2.2, 6.8 s (2k to 3.3M beams):
// the rule picks 4.
constexpr double kLightCellWidth = 8.0;
constexpr int kMaxLightGrid = 8;
constexpr double kMaxLightCellTriangles = 1 << 20;

}  // namespace

double RenderAreaLight::area() const {
    return shape == 0 ? 4.0 * kPi * radius * radius : 4.0 * norm(cross(u, v));
}

Vec3 RenderAreaLight::normal() const { return normalize(cross(u, v)); }

void RenderAreaLight::sample(double s1, double s2, Vec3 &y, Vec3 &n) const {
    if (shape == 0) {  // uniform on the sphere (Archimedes: z uniform in [-1, 1])
        const double z = 1.0 - 2.0 * s1, r = std::sqrt(std::max(0.0, 1.0 - z * z)), phi = 2.0 * kPi * s2;
        n = Vec3{r * std::cos(phi), r * std::sin(phi), z};
        y = center + radius * n;
    } else {
        y = center + (2.0 * s1 - 1.0) * u + (2.0 * s2 - 1.0) * v;
        n = normal();
    }
}

double RenderAreaLight::intersect(const Vec3 &o, const Vec3 &d, double t_min, double t_max) const {
    if (shape == 0) {  // the outside of the sphere: the nearer root, from outside
        const Vec3 oc = o - center;
        const double a = dot(d, d), b = dot(oc, d), c = dot(oc, oc) - radius * radius;
        const double disc = b * b - a * c;
        if (c <= 0.0 || !(disc >= 0.0)) return -1.0;
        const double t = (-b - std::sqrt(disc)) / a;
        return t >= t_min && t < t_max ? t : -1.0;
    }
    const Vec3 n = cross(u, v);
    const double dn = dot(d, n);
    if (!(dn < 0.0)) return -1.0;  // the emitting side faces the ray only when d . n < 0
    const double t = dot(center - o, n) / dn;
    if (!(t >= t_min && t < t_max)) return -1.0;
    const Vec3 r = o + t * d - center;
    const double su = dot(r, u) / dot(u, u), sv = dot(r, v) / dot(v, v);
    return std::fabs(su) <= 1.0 && std::fabs(sv) <= 1.0 ? t : -1.0;
}

Renderer::Renderer(RenderScene scene)
    : s_(std::move(scene)),
      bvh_(flat_positions(s_).data(), static_cast<std::int64_t>(s_.positions.size()), flat_faces(s_).data(),
           static_cast<std::int64_t>(s_.faces.size())) {
    if (s_.normals.size() != s_.positions.size()) throw std::invalid_argument("normals: one per vertex");
    if (s_.face_material.size() != s_.faces.size()) throw std::invalid_argument("face_material: one per face");
    if (s_.light_position.size() != s_.light_intensity.size()) throw std::invalid_argument("lights: mismatched");
    for (const RenderAreaLight &l : s_.area_lights) {
        if (l.shape != 0 && l.shape != 1) throw std::invalid_argument("area lights: shape must be 0 (sphere) or 1 (parallelogram)");
        if (!(l.area() > 0.0) || !std::isfinite(l.area())) throw std::invalid_argument("area lights: zero or non-finite area");
    }
    Box box;
    for (const Vec3 &p : s_.positions) box.grow(p);
    for (const Vec3 &p : s_.light_position) box.grow(p);
    for (const RenderAreaLight &l : s_.area_lights) box.grow(l.center);
    box.grow(s_.camera.origin);
    scale_ = std::max(1e-300, norm(box.hi - box.lo));
    for (std::size_t f = 0; f < s_.faces.size(); ++f) {
        const int m = s_.face_material[f];
        if (m < 0 || m >= static_cast<int>(s_.materials.size())) throw std::invalid_argument("face_material: out of range");
        const int type = s_.materials[static_cast<std::size_t>(m)].type;
        if (type == 1 || type == 2) reflective_faces_.push_back(static_cast<std::int64_t>(f));
        if (type == 2) dielectric_faces_.push_back(static_cast<std::int64_t>(f));
    }
    auto point = [&](std::int64_t f, int k) { return s_.positions[static_cast<std::size_t>(s_.faces[static_cast<std::size_t>(f)][k])]; };
    auto normal = [&](std::int64_t f, int k) { return s_.normals[static_cast<std::size_t>(s_.faces[static_cast<std::size_t>(f)][k])]; };
    for (std::size_t i = 0; i < dielectric_faces_.size(); ++i) {
        const double eta = s_.materials[static_cast<std::size_t>(s_.face_material[static_cast<std::size_t>(dielectric_faces_[i])])].eta;
        if (i == 0) dielectric_eta_ = eta;
        if (eta != dielectric_eta_) dielectric_eta_ = 0.0;
    }
    auto beam_triangles = [&](const std::vector<std::int64_t> &faces) {
        std::vector<BeamTriangle> out;
        out.reserve(faces.size());
        for (std::int64_t f : faces) {
            BeamTriangle t;
            for (int k = 0; k < 3; ++k) {
                t.p[k] = point(f, k);
                t.n[k] = normal(f, k);
            }
            const Vec3 g = cross(t.p[1] - t.p[0], t.p[2] - t.p[0]);
            t.g = normalize(dot(g, t.n[0] + t.n[1] + t.n[2]) >= 0.0 ? g : -g);
            const RenderMaterial &mm = s_.materials[static_cast<std::size_t>(s_.face_material[static_cast<std::size_t>(f)])];
            t.eta = mm.type == 2 ? mm.eta : 1.0;
            t.face = f;
            out.push_back(t);
        }
        return out;
    };
    reflective_beam_tris_ = beam_triangles(reflective_faces_);
    dielectric_beam_tris_ = beam_triangles(dielectric_faces_);
    // Up to 16 boxes around the diffuse triangles (median splits of their centroids): beams are
    // clipped to them, so that a beam's box in the beam tree is its footprint on the receivers.
    std::vector<std::int64_t> diffuse;
    for (std::size_t f = 0; f < s_.faces.size(); ++f)
        if (s_.materials[static_cast<std::size_t>(s_.face_material[f])].type == 0) diffuse.push_back(static_cast<std::int64_t>(f));
    auto centroid = [&](std::int64_t f, int axis) { return point(f, 0)[axis] + point(f, 1)[axis] + point(f, 2)[axis]; };
    std::vector<std::array<std::size_t, 3>> ranges{{0, diffuse.size(), 0}};  // first, end, depth
    while (!ranges.empty()) {
        const auto [first, end, depth] = ranges.back();
        ranges.pop_back();
        if (first == end) continue;
        Box b;
        for (std::size_t i = first; i < end; ++i)
            for (int k = 0; k < 3; ++k) b.grow(point(diffuse[i], k));
        if (depth == 4 || end - first == 1) {
            const Vec3 e = b.hi - b.lo;
            const double pad = 1e-9 * (std::fabs(e.x) + std::fabs(e.y) + std::fabs(e.z) + scale_);
            b.lo -= Vec3{pad, pad, pad};
            b.hi += Vec3{pad, pad, pad};
            receiver_boxes_.push_back(b);
            continue;
        }
        const Vec3 e = b.hi - b.lo;
        const int axis = e.x >= e.y && e.x >= e.z ? 0 : (e.y >= e.z ? 1 : 2);
        const std::size_t mid = first + (end - first) / 2;
        std::nth_element(diffuse.begin() + static_cast<std::ptrdiff_t>(first), diffuse.begin() + static_cast<std::ptrdiff_t>(mid),
                         diffuse.begin() + static_cast<std::ptrdiff_t>(end),
                         [&](std::int64_t a, std::int64_t c) { return centroid(a, axis) < centroid(c, axis) || (centroid(a, axis) == centroid(c, axis) && a < c); });
        ranges.push_back({first, mid, depth + 1});
        ranges.push_back({mid, end, depth + 1});
    }
}

Box Renderer::light_box(int light, int grid, int cell) const {
    Box b;
    const std::size_t np = s_.light_position.size();
    if (static_cast<std::size_t>(light) < np) {
        b.grow(s_.light_position[static_cast<std::size_t>(light)]);
        return b;
    }
    const RenderAreaLight &al = s_.area_lights[static_cast<std::size_t>(light) - np];
    // the cell's sample parameters: s1 in [a0, a1], s2 in [c0, c1]
    const double a0 = static_cast<double>(cell / grid) / grid, a1 = static_cast<double>(cell / grid + 1) / grid;
    const double c0 = static_cast<double>(cell % grid) / grid, c1 = static_cast<double>(cell % grid + 1) / grid;
    double margin;  // RenderAreaLight::sample rounds its points: the box holds them with room to spare
    if (al.shape == 0) {
        // z = 1 - 2 s1, phi = 2 pi s2 (RenderAreaLight::sample): the patch's box from the ranges
        // of z, of r = sqrt(1 - z^2) and of cos, sin over [phi0, phi1]
        const double z0 = 1.0 - 2.0 * a1, z1 = 1.0 - 2.0 * a0;
        auto r_of = [](double t) { return std::sqrt(std::max(0.0, 1.0 - t * t)); };
        const double r0 = std::min(r_of(z0), r_of(z1)), r1 = z0 <= 0.0 && z1 >= 0.0 ? 1.0 : std::max(r_of(z0), r_of(z1));
        const double p0 = 2.0 * kPi * c0, p1 = 2.0 * kPi * c1;
        double cs[2] = {std::min(std::cos(p0), std::cos(p1)), std::max(std::cos(p0), std::cos(p1))};
        double sn[2] = {std::min(std::sin(p0), std::sin(p1)), std::max(std::sin(p0), std::sin(p1))};
        for (int q = 1; q < 4; ++q) {  // cos and sin reach -1, 0 or 1 at the multiples of pi / 2 inside
            const double a = 0.5 * kPi * q;
            if (a > p0 && a < p1) {
                const double c = q == 2 ? -1.0 : 0.0, si = q == 1 ? 1.0 : (q == 3 ? -1.0 : 0.0);
                cs[0] = std::min(cs[0], c), cs[1] = std::max(cs[1], c);
                sn[0] = std::min(sn[0], si), sn[1] = std::max(sn[1], si);
            }
        }
        // r >= 0: the products' extremes are at r0 or r1
        const double x0 = std::min(r0 * cs[0], r1 * cs[0]), x1 = std::max(r0 * cs[1], r1 * cs[1]);
        const double y0 = std::min(r0 * sn[0], r1 * sn[0]), y1 = std::max(r0 * sn[1], r1 * sn[1]);
        b.grow(al.center + al.radius * Vec3{x0, y0, z0});
        b.grow(al.center + al.radius * Vec3{x1, y1, z1});
        margin = 1e-9 * al.radius;
    } else {
        for (double a : {a0, a1})
            for (double c : {c0, c1}) b.grow(al.center + (2.0 * a - 1.0) * al.u + (2.0 * c - 1.0) * al.v);
        margin = 1e-9 * (norm(al.u) + norm(al.v));
    }
    margin += 1e-15 * (std::fabs(al.center.x) + std::fabs(al.center.y) + std::fabs(al.center.z));
    b.lo = b.lo - Vec3{margin, margin, margin};
    b.hi = b.hi + Vec3{margin, margin, margin};
    return b;
}

int Renderer::light_grid(int light, const std::vector<BeamTriangle> &far, const BeamConfig &cfg) const {
    if (static_cast<std::size_t>(light) < s_.light_position.size() || far.empty()) return 1;
    if (cfg.light_grid > 0) return cfg.light_grid;
    // Cells about as wide, seen from the light-side triangles, as the beams' target cone: the
    // light's diagonal over its distance to the box of those triangles (pi when it is inside).
    Box tris;
    for (const BeamTriangle &t : far)
        for (const Vec3 &p : t.p) tris.grow(p);
    const Box lb = light_box(light);
    const Vec3 c = 0.5 * (lb.lo + lb.hi), e = lb.hi - lb.lo;
    const Vec3 q{std::clamp(c.x, tris.lo.x, tris.hi.x), std::clamp(c.y, tris.lo.y, tris.hi.y), std::clamp(c.z, tris.lo.z, tris.hi.z)};
    const double d = norm(c - q), diag = norm(e);
    const double angle = d > diag ? diag / (d - 0.5 * diag) : kPi;
    const int by_memory = static_cast<int>(std::sqrt(kMaxLightCellTriangles / static_cast<double>(far.size())));
    const int g = static_cast<int>(std::min(64.0, std::ceil(angle / (kLightCellWidth * cfg.target_half))));
    return std::clamp(std::min(g, by_memory), 1, kMaxLightGrid);
}

Renderer::BeamTable Renderer::prepare_beams(const RenderConfig &cfg, int threads, const std::atomic<bool> *cancel) const {
    BeamTable bt;
    bt.lights = s_.light_position.size() + s_.area_lights.size();
    if (cfg.pruning != Pruning::beams || receiver_boxes_.empty()) return bt;
    bt.beams.assign(cfg.chains.size() * bt.lights, {});
    bt.grid.assign(bt.lights, 1);
    const std::lock_guard<std::mutex> lock(beams_mutex_);
    const auto &tris = [&](char t) -> const std::vector<BeamTriangle> & {
        return t == 'R' ? reflective_beam_tris_ : dielectric_beam_tris_;
    };
    // one grid per light (the cell of a sample does not depend on the chain): the finest the
    // one-vertex chains ask for; two-vertex chains keep one cell unless light_grid says otherwise
    // (a pair's beams are many: ~221k on `ball` for one point light)
    for (std::size_t l = 0; l < bt.lights; ++l)
        for (const std::string &chain : cfg.chains)
            if (chain.size() == 1 || cfg.beams.light_grid > 0)
                bt.grid[l] = std::max(bt.grid[l], light_grid(static_cast<int>(l), tris(chain[chain.size() - 1]), cfg.beams));
    for (std::size_t c = 0; c < cfg.chains.size(); ++c) {
        const std::string &chain = cfg.chains[c];
        const int k = static_cast<int>(chain.size());
        const std::vector<BeamTriangle> &near = tris(chain[0]), &far = tris(chain[static_cast<std::size_t>(k - 1)]);
        for (std::size_t l = 0; l < bt.lights; ++l) {
            const int g = k == 1 || cfg.beams.light_grid > 0 ? bt.grid[l] : 1;
            auto &cells = bt.beams[c * bt.lights + l];
            for (int cell = 0; cell < bt.grid[l] * bt.grid[l]; ++cell) {
                // a chain with one cell serves every cell of the light's grid
                const int own = g == 1 ? 0 : cell;
                if (own != cell) {
                    cells.push_back(cells.front());
                    continue;
                }
                const auto key = std::make_tuple(chain, static_cast<int>(l), g, own, cfg.beams.target_half, cfg.beams.max_depth,
                                                 cfg.beams.max_pieces);
                auto it = beam_cache_.find(key);
                if (it == beam_cache_.end()) {
                    auto lb = std::make_unique<LightBeams>(chain.c_str(), k, near, far, light_box(static_cast<int>(l), g, own),
                                                           receiver_boxes_, cfg.beams, threads, cancel);
                    if (!lb->complete()) {  // cancelled: not kept, nothing rendered
                        bt.cancelled = true;
                        return bt;
                    }
                    it = beam_cache_.emplace(key, std::move(lb)).first;
                }
                cells.push_back(it->second.get());
            }
        }
    }
    return bt;
}

Renderer::SplatTable Renderer::prepare_splats(const RenderConfig &cfg, int threads, const std::atomic<bool> *cancel,
                                              std::uint64_t &traced) const {
    SplatTable spt;
    spt.lights = s_.light_position.size() + s_.area_lights.size();
    if (cfg.splat.samples == 0 || spt.lights == 0) return spt;
    const std::lock_guard<std::mutex> lock(beams_mutex_);
    for (const std::string &chain : cfg.chains)
        for (std::size_t l = 0; l < spt.lights; ++l) {
            const bool area = l >= s_.light_position.size();
            const int points = area ? cfg.splat.light_points : 1;
            const auto key = std::make_tuple(chain, static_cast<int>(l), cfg.splat.samples, points);
            auto it = splat_cache_.find(key);
            if (it == splat_cache_.end()) {
                std::vector<SplatEmitter> emitters;
                if (!area) {
                    const auto &I = s_.light_intensity[l];
                    emitters.push_back({s_.light_position[l], Vec3{}, {I[0], I[1], I[2]}, false});
                } else {
                    // the area light's quadrature: the rank-1 lattice of shade_diffuse's light
                    // samples, unshifted, each point an equal share of its power
                    const RenderAreaLight &al = s_.area_lights[l - s_.light_position.size()];
                    for (int j = 0; j < points; ++j) {
                        double s1, s2;
                        light_lattice(j, points, 0.0, 0.0, s1, s2);
                        SplatEmitter e;
                        al.sample(s1, s2, e.y, e.n);
                        for (int k = 0; k < 3; ++k) e.I[k] = al.radiance[static_cast<std::size_t>(k)] * al.area() / points;
                        e.oriented = true;
                        emitters.push_back(e);
                    }
                }
                auto sp = std::make_unique<CausticSplat>(
                    splat_chain(s_, bvh_, scale_, chain, emitters, cfg.splat.samples, threads, cancel));
                if (!sp->complete) {  // cancelled: not kept, nothing rendered
                    spt.cancelled = true;
                    return spt;
                }
                traced += sp->samples;
                it = splat_cache_.emplace(key, std::move(sp)).first;
            }
            spt.splats.push_back(it->second.get());
        }
    return spt;
}

bool Renderer::visible(const Vec3 &a, const Vec3 &b, RenderStats &st) const {
    ++st.shadow_rays;
    const Vec3 d = b - a;
    const double eps = segment_offset(scale_, d);
    if (eps >= 0.5) return true;
    const ScopedTimer timer(st.ray_seconds);
    return bvh_.intersect(a, d, eps, 1.0 - eps, true).face < 0;
}

void Renderer::shade_diffuse(const Vec3 &x, const Vec3 &ng_in, const Vec3 &wo, const RenderMaterial &m,
                             const RenderConfig &cfg, const BeamTable &bt, std::uint64_t key, const std::uint8_t *skip,
                             double out[3], RenderStats &st) const {
    ++st.shading_points;
    const Vec3 ng = dot(ng_in, wo) >= 0.0 ? ng_in : -ng_in;
    double e[3] = {0, 0, 0};  // irradiance
    thread_local std::vector<Emitter> emitters;  // reused: no allocation per call
    emitters.clear();
    for (std::size_t li = 0; li < s_.light_position.size(); ++li) {
        const auto &I = s_.light_intensity[li];
        emitters.push_back({s_.light_position[li], Vec3{}, {I[0], I[1], I[2]}, false, static_cast<int>(li)});
    }
    for (std::size_t li = 0; li < s_.area_lights.size(); ++li) {
        const RenderAreaLight &al = s_.area_lights[li];
        const double w = al.area() / cfg.light_samples;
        // The points: a rank-1 lattice (the Fibonacci lattice, ((j + 1/2) / N, j / phi) mod 1)
        // shifted by one random offset per pixel sample and light (Cranley-Patterson rotation),
        // the same for every shading point of this pixel sample (seeded, thread-independent).
        // Every point is uniform on the light (unbiased), and together they are stratified: the
        // variance of a smooth integrand falls faster than 1 / N.
        const std::uint64_t h = mix(key ^ mix(0x632be59bd9b4e019ULL * (li + 1)));
        const double r1 = unit(h), r2 = unit(mix(h));
        for (int j = 0; j < cfg.light_samples; ++j) {
            double s1, s2;
            light_lattice(j, cfg.light_samples, r1, r2, s1, s2);
            Emitter em;
            al.sample(s1, s2, em.y, em.n);
            for (int k = 0; k < 3; ++k) em.I[k] = al.radiance[k] * w;
            em.oriented = true;
            em.light = static_cast<int>(s_.light_position.size() + li);
            em.cell = bt.cell(em.light, s1, s2);
            emitters.push_back(em);
        }
    }
    for (const Emitter &em : emitters) {
        const Vec3 &L = em.y;
        const double *I = em.I;
        // direct light
        const Vec3 l = L - x;
        const double r2 = dot(l, l), c = dot(l, ng) / std::sqrt(r2);
        const double cy = em.oriented ? -dot(l, em.n) / std::sqrt(r2) : 1.0;  // the emitter's cosine towards x
        if (c > 0.0 && cy > 0.0) {
            if (visible(x, L, st))
                for (int k = 0; k < 3; ++k) e[k] += I[k] * cy * c / r2;
        }
        // caustics: every specular chain to the light
        for (std::size_t ci = 0; ci < cfg.chains.size(); ++ci) {
            if (skip && skip[ci * (s_.light_position.size() + s_.area_lights.size()) + static_cast<std::size_t>(em.light)])
                continue;  // the pixel takes this chain's splat from this light
            const std::string &chain = cfg.chains[ci];
            const int kv = static_cast<int>(chain.size());
            auto faces_for = [&](char t) -> const std::vector<std::int64_t> & {
                return t == 'R' ? reflective_faces_ : dielectric_faces_;
            };
            auto tree_for = [&](char t) -> const SpecularHierarchy & { return t == 'R' ? reflective_tree_ : dielectric_tree_; };
            // What the node tests know of a vertex: R, or T with the dielectrics' one index
            // (0 when they differ: no node test).
            auto law_for = [&](char t) { return t == 'R' ? VertexLaw{true, 1.0} : VertexLaw{false, dielectric_eta_}; };
            auto triangle = [&](std::int64_t f) {
                Triangle t;
                for (int j = 0; j < 3; ++j) {
                    t.p[j] = s_.positions[static_cast<std::size_t>(s_.faces[static_cast<std::size_t>(f)][j])];
                    t.n[j] = s_.normals[static_cast<std::size_t>(s_.faces[static_cast<std::size_t>(f)][j])];
                }
                const RenderMaterial &mm = s_.materials[static_cast<std::size_t>(s_.face_material[static_cast<std::size_t>(f)])];
                t.eta = mm.type == 2 ? mm.eta : 1.0;
                return t;
            };
            // the weight of one path through faces fs (counted from x) with vertices xs
            auto add_path = [&](const std::int64_t *fs, const Vec3 *xs) {
                if (!(dot(xs[0] - x, ng) > 0.0)) return;  // the path must arrive from the lit side
                Vec3 prev = x;
                for (int i = 0; i < kv; ++i) {
                    if (!visible(prev, xs[i], st)) return;
                    prev = xs[i];
                }
                if (!visible(prev, L, st)) return;
                TraceVertex tv[8];
                for (int i = 0; i < kv; ++i) {  // trace order: from the light
                    const Triangle t = triangle(fs[kv - 1 - i]);
                    tv[i] = {t.p[0], t.p[1] - t.p[0], t.p[2] - t.p[0], t.n[0], t.n[1] - t.n[0], t.n[2] - t.n[0], t.eta,
                             chain[static_cast<std::size_t>(kv - 1 - i)] == 'R'};
                    // the path's neighbours of this vertex, in trace order
                    const Vec3 &from = i == 0 ? L : xs[kv - i], &to = i == kv - 1 ? x : xs[kv - 2 - i];
                    tv[i].mirrored = !tv[i].reflect && refraction_mirrored(tv[i], from, xs[kv - 1 - i], to);
                }
                const Vec3 w0 = normalize(xs[kv - 1] - L);  // the path's direction leaving the light
                const double cy = em.oriented ? dot(em.n, w0) : 1.0;
                if (!(cy > 0.0)) return;
                const LightJacobian J = light_jacobian(L, w0, tv, kv, x, ng);
                if (!J.valid || !(J.area > 0.0) || norm(J.landing - x) > kLandingTolerance * scale_) return;
                double T[3] = {1, 1, 1};
                for (int i = 0; i < kv; ++i) {
                    const std::int64_t f = fs[kv - 1 - i];
                    const RenderMaterial &mm = s_.materials[static_cast<std::size_t>(s_.face_material[static_cast<std::size_t>(f)])];
                    if (tv[i].reflect && mm.type == 2) {
                        // a dielectric's reflection: Fresnel from the side the path lies on (its
                        // geometric side, METHOD.md section 2), into the other
                        const Vec3 from = i == 0 ? L : xs[kv - i];
                        const bool outside = dot(from - tv[i].p0, oriented_normal(tv[i])) > 0.0;
                        const double F = outside ? fresnel_dielectric(J.cos_in[i], 1.0, mm.eta)
                                                 : fresnel_dielectric(J.cos_in[i], mm.eta, 1.0);
                        for (double &t : T) t *= F;
                        continue;
                    }
                    for (int k = 0; k < 3; ++k) {
                        if (tv[i].reflect)
                            T[k] *= fresnel_conductor(J.cos_in[i], mm.eta3[k], mm.k3[k]) * mm.specular[k];
                        else  // a refraction, on either root of its law (TraceVertex::mirrored): the
                              // transmittance by |cos| against the shading normal and the indices
                              // of the geometric sides, in [0, 1] (a path exists, so no total
                              // internal reflection: never NaN, never negative)
                            T[k] *= 1.0 - fresnel_dielectric(J.cos_in[i], J.eta_i[i], J.eta_t[i]);
                    }
                }
                ++st.paths;
                ++st.chain_paths[ci];
                for (int k = 0; k < 3; ++k) e[k] += I[k] * cy * T[k] / J.area;
            };
            if (kv == 1) {
                VertexSolution sols[kMaxVertexSolutions];
                auto solve_face = [&](std::int64_t f) {
                    ++st.candidates;
                    int n;
                    {
                        const ScopedTimer timer(st.solve_seconds);
                        n = solve_vertex(chain[0], triangle(f), x, L, cfg.solver, sols, &st.solver);
                    }
                    for (int j = 0; j < n; ++j) add_path(&f, &sols[j].x);
                };
                if (cfg.pruning != Pruning::exhaustive) {
                    // solve the surviving faces in face order, so that the sum of the paths'
                    // contributions rounds exactly as in exhaustive enumeration
                    thread_local std::vector<std::int64_t> found;  // reused: no allocation per call
                    found.clear();
                    {
                        const ScopedTimer timer(st.prune_seconds);
                        if (const LightBeams *lb = bt.at(ci, em.light, em.cell))
                            st.nodes += lb->query(x, [&](std::int64_t f, std::int64_t) { found.push_back(f); });
                        else
                            st.nodes += tree_for(chain[0]).visit(x, L, law_for(chain[0]), [&](std::int64_t f) { found.push_back(f); });
                        std::sort(found.begin(), found.end());
                        found.erase(std::unique(found.begin(), found.end()), found.end());
                    }
                    for (std::int64_t f : found) solve_face(f);
                } else {
                    for (std::int64_t f : faces_for(chain[0])) solve_face(f);
                }
            } else if (kv == 2) {
                ChainSolution sols[kMaxChainSolutions];
                auto solve_pair = [&](std::int64_t f0, std::int64_t f1) {
                    ++st.candidates;
                    const Triangle tris[2] = {triangle(f0), triangle(f1)};
                    int n;
                    {
                        const ScopedTimer timer(st.solve_seconds);
                        n = solve_two_vertex(chain.data(), tris, x, L, cfg.solver, sols, &st.solver);
                    }
                    const std::int64_t fs[2] = {f0, f1};
                    for (int j = 0; j < n; ++j) add_path(fs, sols[j].x);
                };
                if (cfg.pruning != Pruning::exhaustive) {
                    thread_local std::vector<std::array<std::int64_t, 2>> found;  // reused
                    found.clear();
                    {
                        const ScopedTimer timer(st.prune_seconds);
                        if (const LightBeams *lb = bt.at(ci, em.light, em.cell))
                            st.nodes += lb->query(x, [&](std::int64_t a, std::int64_t b) { found.push_back({a, b}); });
                        else
                            st.nodes += SpecularHierarchy::visit_pairs(tree_for(chain[0]), tree_for(chain[1]), x, L, law_for(chain[0]),
                                                                       law_for(chain[1]),
                                                                       [&](std::int64_t a, std::int64_t b) { found.push_back({a, b}); });
                        std::sort(found.begin(), found.end());  // the exhaustive order: same sums
                        found.erase(std::unique(found.begin(), found.end()), found.end());
                    }
                    for (const auto &pr : found) solve_pair(pr[0], pr[1]);
                } else {
                    for (std::int64_t f0 : faces_for(chain[0]))
                        for (std::int64_t f1 : faces_for(chain[1]))
                            if (f0 != f1) solve_pair(f0, f1);
                }
            }
        }
    }
    for (int k = 0; k < 3; ++k) out[k] += m.albedo[k] / kPi * e[k];
}

void Renderer::radiance(const Vec3 &o, const Vec3 &d, int depth, const double weight[3], const RenderConfig &cfg,
                        const BeamTable &bt, std::uint64_t key, const std::uint8_t *skip, double out[3],
                        RenderStats &st) const {
    const double t_min = ray_t_min(scale_, d);
    Hit h;
    {
        const ScopedTimer timer(st.ray_seconds);
        h = bvh_.intersect(o, d, t_min, std::numeric_limits<double>::infinity());
    }
    // an area light in front of the surface: its radiance
    double t_light = h.face >= 0 ? h.t : std::numeric_limits<double>::infinity();
    const RenderAreaLight *seen = nullptr;
    for (const RenderAreaLight &al : s_.area_lights) {
        const double t = al.intersect(o, d, t_min, t_light);
        if (t >= 0.0) {
            t_light = t;
            seen = &al;
        }
    }
    if (seen) {
        for (int k = 0; k < 3; ++k) out[k] += weight[k] * seen->radiance[k];
        return;
    }
    if (h.face < 0) return;
    const auto &fc = s_.faces[static_cast<std::size_t>(h.face)];
    const Vec3 &p0 = s_.positions[static_cast<std::size_t>(fc[0])], &p1 = s_.positions[static_cast<std::size_t>(fc[1])],
               &p2 = s_.positions[static_cast<std::size_t>(fc[2])];
    const Vec3 x = o + h.t * d;
    Vec3 ng = normalize(cross(p1 - p0, p2 - p0));
    const Vec3 ns = normalize((1.0 - h.u - h.v) * s_.normals[static_cast<std::size_t>(fc[0])] +
                              h.u * s_.normals[static_cast<std::size_t>(fc[1])] + h.v * s_.normals[static_cast<std::size_t>(fc[2])]);
    if (dot(ng, ns) < 0.0) ng = -ng;  // orient like the normals (outside)
    const RenderMaterial &m = s_.materials[static_cast<std::size_t>(s_.face_material[static_cast<std::size_t>(h.face)])];
    const Vec3 wd = normalize(d);
    if (m.type == 0) {
        double c[3] = {0, 0, 0};
        shade_diffuse(x, ng, -wd, m, cfg, bt, key, depth == 0 ? skip : nullptr, c, st);
        for (int k = 0; k < 3; ++k) out[k] += weight[k] * c[k];
        return;
    }
    if (depth >= cfg.max_delta) return;
    const double cos_i = -dot(wd, ns);
    const Vec3 refl = wd + (2.0 * cos_i) * ns;
    if (m.type == 1) {
        double w[3];
        for (int k = 0; k < 3; ++k) w[k] = weight[k] * fresnel_conductor(cos_i, m.eta3[k], m.k3[k]) * m.specular[k];
        radiance(x, refl, depth + 1, w, cfg, bt, key, nullptr, out, st);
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
    radiance(x, wd + (2.0 * c) * n, depth + 1, wr, cfg, bt, key, nullptr, out, st);
    const double r = eta_i / eta_t, k2 = 1.0 - r * r * (1.0 - c * c);
    if (k2 >= 0.0 && F < 1.0) {
        const Vec3 t = r * wd + (r * c - std::sqrt(k2)) * n;
        double wt[3];
        for (int k = 0; k < 3; ++k) wt[k] = weight[k] * (1.0 - F) * r * r;
        radiance(x, t, depth + 1, wt, cfg, bt, key, nullptr, out, st);
    }
}

void check_render_config(const RenderConfig &cfg) {
    auto fail = [](const std::string &what) { throw std::invalid_argument(what); };
    if (cfg.spp < 1) fail("spp: must be at least 1");
    if (cfg.light_samples < 1) fail("light_samples: must be at least 1");
    if (cfg.max_delta < 0 || cfg.max_delta > 16) fail("max_delta: must be in 0..16");
    if (cfg.chains.size() > static_cast<std::size_t>(kMaxRenderChains)) fail("chains: at most 6 (R, T, RR, RT, TR, TT)");
    for (std::size_t i = 0; i < cfg.chains.size(); ++i) {
        check_chain_letters(cfg.chains[i], 2, "chains");
        for (std::size_t j = 0; j < i; ++j)
            if (cfg.chains[j] == cfg.chains[i]) fail("chains: '" + cfg.chains[i] + "' given twice");
    }
    if (!(cfg.beams.target_half > 0.0) || !std::isfinite(cfg.beams.target_half))
        fail("beam_target: must be a positive angle in radians");
    if (cfg.beams.max_depth < 0 || cfg.beams.max_depth > 20) fail("beam_max_depth: must be in 0..20");
    if (cfg.beams.max_pieces < 1) fail("beam_max_pieces: must be at least 1");
    if (cfg.beams.light_grid < 0 || cfg.beams.light_grid > 64) fail("beam_light_grid: must be in 0..64 (0: automatic)");
    if (cfg.splat.samples < 0 || cfg.splat.samples > kMaxSplatSamples) fail("splat_samples: must be in 0..2^30 (0: off)");
    if (cfg.splat.min_count < 1) fail("splat_min_count: must be at least 1");
    if (cfg.splat.light_points < 1 || cfg.splat.light_points > kMaxSplatLightPoints)
        fail("splat_light_points: must be in 1..65536");
    check_config(cfg.solver, 2);
}

std::vector<double> Renderer::render_region(int x0, int y0, int x1, int y1, const RenderConfig &cfg, int threads,
                                            RenderStats *stats, const std::atomic<bool> *cancel,
                                            std::vector<std::uint8_t> *rows_done) const {
    check_render_config(cfg);
    const RenderCamera &cam = s_.camera;
    x0 = std::clamp(x0, 0, cam.width);
    x1 = std::clamp(x1, x0, cam.width);
    y0 = std::clamp(y0, 0, cam.height);
    y1 = std::clamp(y1, y0, cam.height);
    const int w = x1 - x0, h = y1 - y0;
    std::vector<double> img(static_cast<std::size_t>(w) * h * 3, 0.0);
    const CameraFrame frame(cam);
    threads = resolve_threads(threads);
    if (cfg.pruning == Pruning::hierarchy) {
        // built on first use: beams (the default) and exhaustive enumeration do without
        const std::lock_guard<std::mutex> lock(pairs_mutex_);
        if (!trees_ready_) {
            auto point = [&](std::int64_t f, int k) { return s_.positions[static_cast<std::size_t>(s_.faces[static_cast<std::size_t>(f)][k])]; };
            auto normal = [&](std::int64_t f, int k) { return s_.normals[static_cast<std::size_t>(s_.faces[static_cast<std::size_t>(f)][k])]; };
            reflective_tree_ = SpecularHierarchy(reflective_faces_, point, normal);
            dielectric_tree_ = SpecularHierarchy(dielectric_faces_, point, normal);
            trees_ready_ = true;
        }
        for (const std::string &c : cfg.chains)
            if (c.size() == 2)
                for (char t : c) (t == 'R' ? reflective_tree_ : dielectric_tree_).prepare_pairs();
    }
    const auto beams0 = std::chrono::steady_clock::now();
    const BeamTable bt = prepare_beams(cfg, threads, cancel);
    const double beam_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - beams0).count();
    const auto splats0 = std::chrono::steady_clock::now();
    std::uint64_t splat_traced = 0;
    const SplatTable spt = bt.cancelled ? SplatTable{} : prepare_splats(cfg, threads, cancel, splat_traced);
    const double splat_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - splats0).count();
    threads = std::max(1, std::min(threads, h));
    std::vector<RenderStats> per(static_cast<std::size_t>(threads));
    // every row unfinished until its thread completes it; each thread writes only its own rows' bytes
    if (rows_done) rows_done->assign(static_cast<std::size_t>(h), 0);
    if (bt.cancelled || spt.cancelled) return img;  // stopped while building the beams or splats: no row finished
    // rows interleaved over the threads (row y to thread y mod threads): neighbouring rows cost
    // alike, so each thread gets a share of every region of the image
    run_workers(threads, [&](int t) {
        RenderStats &st = per[static_cast<std::size_t>(t)];
        const auto wall0 = std::chrono::steady_clock::now();
        const std::uint64_t tick0 = ticks();
        // relaxed: the flag only asks to stop; the caller's join publishes what was written
        bool stopped = false;
        std::vector<std::uint8_t> skip(spt.splats.size(), 0);
        for (int y = y0 + t; y < y1 && !stopped; y += threads) {
            for (int x = x0; x < x1; ++x) {
                double acc[3] = {0, 0, 0};
                const std::size_t pixel = static_cast<std::size_t>(y) * static_cast<std::size_t>(cam.width) + static_cast<std::size_t>(x);
                bool any_splat = false;
                for (std::size_t i = 0; i < spt.splats.size(); ++i) {
                    skip[i] = spt.splats[i] && spt.splats[i]->count[pixel] >= static_cast<std::uint64_t>(cfg.splat.min_count);
                    any_splat = any_splat || skip[i];
                }
                for (int s = 0; s < cfg.spp; ++s) {
                    if (cancel && cancel->load(std::memory_order_relaxed)) {
                        stopped = true;  // this pixel is left unwritten
                        break;
                    }
                    double jx = 0.5, jy = 0.5;
                    const std::uint64_t key = mix(cfg.seed ^ mix((static_cast<std::uint64_t>(y) << 32) ^ static_cast<std::uint64_t>(x)) ^
                                                  mix(static_cast<std::uint64_t>(s)));
                    if (cfg.spp > 1) {
                        jx = unit(key);
                        jy = unit(mix(key));
                    }
                    const double one[3] = {1, 1, 1};
                    ++st.camera_rays;
                    radiance(cam.origin, frame.direction(cam, x + jx, y + jy), 0, one, cfg, bt, key,
                             any_splat ? skip.data() : nullptr, acc, st);
                }
                if (stopped) break;
                double *px = img.data() + (static_cast<std::size_t>(y - y0) * w + (x - x0)) * 3;
                for (int k = 0; k < 3; ++k) px[k] = acc[k] / cfg.spp;
                for (std::size_t i = 0; i < spt.splats.size(); ++i)
                    if (skip[i]) {
                        ++st.splat_pixels;
                        for (int k = 0; k < 3; ++k) px[k] += spt.splats[i]->rgb[3 * pixel + static_cast<std::size_t>(k)];
                    }
            }
            if (!stopped && rows_done) (*rows_done)[static_cast<std::size_t>(y - y0)] = 1;
        }
        // the parts' ticks to seconds, by this thread's ratio
        st.total_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
        const double per_tick = st.total_seconds / std::max(1.0, static_cast<double>(ticks() - tick0));
        st.prune_seconds *= per_tick;
        st.solve_seconds *= per_tick;
        st.ray_seconds *= per_tick;
    });
    if (stats) {
        for (const auto &p : per) *stats += p;
        for (const auto &cells : bt.beams)
            for (std::size_t i = 0; i < cells.size(); ++i)
                if (cells[i] && (i == 0 || cells[i] != cells[0])) {  // a cell shared by every sample counts once
                    const LightBeams *lb = cells[i];
                    stats->beams += lb->size();
                    stats->beam_candidates += lb->stats().candidates;
                    stats->beam_unbounded += lb->stats().unbounded;
                    stats->beam_budget_hits += lb->stats().budget_hits;
                }
        stats->beam_seconds += beam_seconds;
        stats->splat_samples += splat_traced;
        stats->splat_seconds += splat_seconds;
    }
    return img;
}

}  // namespace specpoly
