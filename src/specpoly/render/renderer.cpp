#include "specpoly/render/renderer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#if defined(__unix__) || defined(__APPLE__)
#include <unistd.h>
#endif

#include "specpoly/math/parallel.hpp"
#include "specpoly/render/caustics_integrator.hpp"
#include "specpoly/render/film.hpp"
#include "specpoly/render/sampling.hpp"
#include "specpoly/render/timer.hpp"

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

// The receiver and light boxes hold what rounding may move out of them: they grow by kBoxPad of
// their size (10^7 roundings of a corner, far below any feature of a scene), and a light's box
// also by kBoxPadUlps of its centre's distance from the origin (a few roundings of the centre,
// where the size is small against it).
constexpr double kBoxPad = 1e-9;
constexpr double kBoxPadUlps = 1e-15;
// The scene's size, used as the ray offsets' scale, is at least this (a scene of one point).
constexpr double kMinScale = 1e-300;

}  // namespace

double RenderAreaLight::area() const {
    return shape == AreaShape::sphere ? 4.0 * kPi * radius * radius : 4.0 * norm(cross(u, v));
}

Vec3 RenderAreaLight::normal() const { return normalize(cross(u, v)); }

void RenderAreaLight::sample(double s1, double s2, Vec3 &y, Vec3 &n) const {
    if (shape == AreaShape::sphere) {  // uniform on the sphere (Archimedes: z uniform in [-1, 1])
        const double z = 1.0 - 2.0 * s1, r = std::sqrt(std::max(0.0, 1.0 - z * z)), phi = 2.0 * kPi * s2;
        n = Vec3{r * std::cos(phi), r * std::sin(phi), z};
        y = center + radius * n;
    } else {
        y = center + (2.0 * s1 - 1.0) * u + (2.0 * s2 - 1.0) * v;
        n = normal();
    }
}

double RenderAreaLight::intersect(const Vec3 &o, const Vec3 &d, double t_min, double t_max) const {
    if (shape == AreaShape::sphere) {  // the outside of the sphere: the nearer root, from outside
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
    auto finite3 = [](const double *v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); };
    for (std::size_t i = 0; i < s_.materials.size(); ++i) {
        const RenderMaterial &m = s_.materials[i];
        const std::string at = "materials[" + std::to_string(i) + "]: ";
        if (const char *why = material_error(m)) throw std::invalid_argument(at + why);
        if (m.texture < -1 || m.texture >= static_cast<int>(s_.textures.size()))
            throw std::invalid_argument(at + "texture: no such texture");
    }
    for (RenderMaterial &m : s_.materials) prepare_material(m);
    for (std::size_t i = 0; i < s_.textures.size(); ++i) {
        const RenderTexture &t = s_.textures[i];
        const std::string at = "textures[" + std::to_string(i) + "]: ";
        if (t.type != TextureType::checkerboard && t.type != TextureType::bitmap) throw std::invalid_argument(at + "unknown type");
        if (t.wrap != WrapMode::repeat && t.wrap != WrapMode::mirror && t.wrap != WrapMode::clamp)
            throw std::invalid_argument(at + "unknown wrap mode");
        bool finite = std::all_of(std::begin(t.to_uv), std::end(t.to_uv), [](double x) { return std::isfinite(x); }) &&
                      finite3(t.color0) && finite3(t.color1);
        for (const double x : t.texels) finite = finite && std::isfinite(x);
        if (!finite) throw std::invalid_argument(at + "values must be finite");
        if (t.type == TextureType::bitmap &&
            (t.width < 1 || t.height < 1 || t.texels.size() != 3 * static_cast<std::size_t>(t.width) * static_cast<std::size_t>(t.height)))
            throw std::invalid_argument(at + "a bitmap needs width x height x 3 texels");
    }
    if (!s_.face_uv.empty() && s_.face_uv.size() != s_.faces.size()) throw std::invalid_argument("face_uv: one per face, or none");
    for (const auto &c : s_.face_uv)
        if (!std::all_of(c.begin(), c.end(), [](double x) { return std::isfinite(x); }))
            throw std::invalid_argument("face_uv: values must be finite");
    for (const RenderPointLight &l : s_.point_lights) {
        if (!is_finite(l.position) || !finite3(l.intensity.data())) throw std::invalid_argument("point lights: values must be finite");
        if (l.spot && !(is_finite(l.axis) && std::fabs(norm(l.axis) - 1.0) < 1e-9 && l.beam_width > 0.0 &&
                        l.beam_width <= l.cutoff && l.cutoff < kPi))
            throw std::invalid_argument("point lights: a spot needs a unit axis and 0 < beam_width <= cutoff < pi");
    }
    for (const RenderAreaLight &l : s_.area_lights) {
        if (!is_finite(l.center) || !is_finite(l.u) || !is_finite(l.v) || !std::isfinite(l.radius) || !finite3(l.radiance.data()))
            throw std::invalid_argument("area lights: values must be finite");
        if (l.shape != AreaShape::sphere && l.shape != AreaShape::parallelogram)
            throw std::invalid_argument("area lights: shape must be a sphere or a parallelogram");
        if (!(l.area() > 0.0) || !std::isfinite(l.area())) throw std::invalid_argument("area lights: zero or non-finite area");
    }
    {
        const RenderEnvironment &env = s_.environment;
        bool ok = finite3(env.radiance.data()) && env.radiance[0] >= 0.0 && env.radiance[1] >= 0.0 && env.radiance[2] >= 0.0 &&
                  std::isfinite(env.scale) && env.scale >= 0.0 &&
                  std::all_of(std::begin(env.to_local), std::end(env.to_local), [](double x) { return std::isfinite(x); });
        for (const double x : env.texels) ok = ok && std::isfinite(x) && x >= 0.0;
        if (!ok) throw std::invalid_argument("environment: radiance, scale, transform and texels must be finite (and >= 0)");
        if (env.width < 0 || env.height < 0 || (env.width > 0 && env.height < 2) ||
            env.texels.size() != 3 * static_cast<std::size_t>(env.width > 0 ? env.width + 2 : 0) * static_cast<std::size_t>(env.height))
            throw std::invalid_argument("environment: a map needs height >= 2 rows of width + 2 texels");
    }
    const RenderCamera &cam = s_.camera;
    if (!is_finite(cam.origin) || !is_finite(cam.forward) || !is_finite(cam.up) || !(norm(cam.forward) > 0.0) ||
        !(norm(cross(cam.forward, cam.up)) > 0.0))
        throw std::invalid_argument("camera: origin, forward and up must be finite, forward and up not parallel");
    if (!(cam.fov > 0.0 && cam.fov < 180.0)) throw std::invalid_argument("camera: fov must be in (0, 180) degrees");
    if (cam.width < 1 || cam.height < 1) throw std::invalid_argument("camera: width and height must be at least 1");
    Box box;
    for (const Vec3 &p : s_.positions) box.grow(p);
    for (const RenderPointLight &l : s_.point_lights) box.grow(l.position);
    for (const RenderAreaLight &l : s_.area_lights) box.grow(l.center);
    box.grow(s_.camera.origin);
    scale_ = std::max(kMinScale, norm(box.hi - box.lo));
    for (std::size_t f = 0; f < s_.faces.size(); ++f) {
        const int m = s_.face_material[f];
        if (m < 0 || m >= static_cast<int>(s_.materials.size())) throw std::invalid_argument("face_material: out of range");
        const MaterialType type = s_.materials[static_cast<std::size_t>(m)].type;
        if (is_specular(type)) reflective_faces_.push_back(static_cast<std::int64_t>(f));
        if (type == MaterialType::dielectric) dielectric_faces_.push_back(static_cast<std::int64_t>(f));
    }
    auto point = [&](std::int64_t f, int k) { return corner(f, k); };
    auto normal = [&](std::int64_t f, int k) { return corner_normal(f, k); };
    auto area_cdf = [&](const std::vector<std::int64_t> &faces) {
        std::vector<double> cdf;
        cdf.reserve(faces.size());
        double sum = 0.0;
        for (std::int64_t f : faces) cdf.push_back(sum += 0.5 * norm(cross(point(f, 1) - point(f, 0), point(f, 2) - point(f, 0))));
        return cdf;
    };
    reflective_area_cdf_ = area_cdf(reflective_faces_);
    dielectric_area_cdf_ = area_cdf(dielectric_faces_);
    for (std::size_t i = 0; i < dielectric_faces_.size(); ++i) {
        const double eta = s_.materials[static_cast<std::size_t>(s_.face_material[static_cast<std::size_t>(dielectric_faces_[i])])].eta;
        if (i == 0) dielectric_eta_ = eta;
        if (eta != dielectric_eta_) dielectric_eta_ = 0.0;
    }
    bodies_ = find_closed_bodies(s_);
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
            t.eta = mm.type == MaterialType::dielectric ? mm.eta : 1.0;
            t.one_sided = mm.type == MaterialType::conductor && !mm.twosided;
            t.front_leaning = dot(t.n[0], t.g) >= 0.0 && dot(t.n[1], t.g) >= 0.0 && dot(t.n[2], t.g) >= 0.0;
            t.body = bodies_.of(f);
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
        if (is_receiver(s_.materials[static_cast<std::size_t>(s_.face_material[f])].type)) diffuse.push_back(static_cast<std::int64_t>(f));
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
            const double pad = kBoxPad * (std::fabs(e.x) + std::fabs(e.y) + std::fabs(e.z) + scale_);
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
    const std::size_t np = s_.point_lights.size();
    if (static_cast<std::size_t>(light) < np) {
        b.grow(s_.point_lights[static_cast<std::size_t>(light)].position);
        return b;
    }
    const RenderAreaLight &al = s_.area_lights[static_cast<std::size_t>(light) - np];
    // the cell's sample parameters: s1 in [a0, a1], s2 in [c0, c1]
    const double a0 = static_cast<double>(cell / grid) / grid, a1 = static_cast<double>(cell / grid + 1) / grid;
    const double c0 = static_cast<double>(cell % grid) / grid, c1 = static_cast<double>(cell % grid + 1) / grid;
    double margin;  // RenderAreaLight::sample rounds its points: the box holds them with room to spare
    if (al.shape == AreaShape::sphere) {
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
        margin = kBoxPad * al.radius;
    } else {
        for (double a : {a0, a1})
            for (double c : {c0, c1}) b.grow(al.center + (2.0 * a - 1.0) * al.u + (2.0 * c - 1.0) * al.v);
        margin = kBoxPad * (norm(al.u) + norm(al.v));
    }
    margin += kBoxPadUlps * (std::fabs(al.center.x) + std::fabs(al.center.y) + std::fabs(al.center.z));
    b.lo = b.lo - Vec3{margin, margin, margin};
    b.hi = b.hi + Vec3{margin, margin, margin};
    return b;
}

int Renderer::light_grid(int light, const std::vector<BeamTriangle> &far, const BeamConfig &cfg) const {
    if (static_cast<std::size_t>(light) < s_.point_lights.size() || far.empty()) return 1;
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

// The memory this process may use in MiB: the machine's physical memory, or a container's
// limit where that is less (cgroup v2 memory.max, v1 memory.limit_in_bytes: a CI runner's
// container is often given a fraction of its host); 4096 where the system says neither.
static double physical_memory_mb() {
    double mb = 4096.0;
#if defined(_SC_PHYS_PAGES) && defined(_SC_PAGE_SIZE)
    const long pages = sysconf(_SC_PHYS_PAGES), size = sysconf(_SC_PAGE_SIZE);
    if (pages > 0 && size > 0) mb = static_cast<double>(pages) * static_cast<double>(size) / 1048576.0;
#endif
    for (const char *path : {"/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"}) {
        std::ifstream in(path);
        double bytes = 0.0;
        if (in >> bytes && bytes > 0.0) mb = std::min(mb, bytes / 1048576.0);  // "max" reads as no number
    }
    return mb;
}

std::unique_ptr<LightBeams> Renderer::build_within_memory(const ChainSpec &chain, std::size_t l, int g, int own,
                                                          const std::vector<BeamTriangle> &near, const std::vector<BeamTriangle> &far,
                                                          const RenderConfig &cfg, const BeamTable &bt, int threads,
                                                          const std::atomic<bool> *cancel) const {
    const double cap_mb = cfg.beams.max_memory_mb > 0.0 ? cfg.beams.max_memory_mb : physical_memory_mb() / 2.0;
    const std::size_t cap = static_cast<std::size_t>(std::min(cap_mb * 1048576.0, 0x1p62));
    auto held = [&] {
        std::size_t b = 0;
        for (const auto &kv : beam_cache_) b += kv.second->memory();
        return b;
    };
    BeamConfig bc = cfg.beams;
    bool evicted = false;
    const Box box = light_box(static_cast<int>(l), g, own);
    std::vector<Medium> media(static_cast<std::size_t>(bodies_.count()), Medium::unknown);
    if (cfg.closed_bodies) box_media(bodies_, s_, bvh_, scale_, box, media.data());
    for (int level = 0;;) {
        const std::size_t used = held();
        auto lb = std::make_unique<LightBeams>(chain.c_str(), chain.vertices, near, far, box, receiver_boxes_, bc, threads,
                                               cancel, used < cap ? cap - used : 0, cfg.closed_bodies ? media.data() : nullptr);
        if (lb->complete()) {
            lb->set_coarsened(level);
            return lb;
        }
        if (!lb->exceeded()) return nullptr;  // cancelled
        lb.reset();
        if (!evicted) {  // room first: the cached tables this render does not use
            evicted = true;
            bool any = false;
            for (auto it = beam_cache_.begin(); it != beam_cache_.end();) {
                const bool in_use = std::find(bt.held.begin(), bt.held.end(), it->second) != bt.held.end();
                if (in_use) {
                    ++it;
                } else {
                    it = beam_cache_.erase(it);
                    any = true;
                }
            }
            if (any) continue;
        }
        if (bc.max_pieces <= 1 && bc.max_depth <= 0)
            throw std::runtime_error("beams.max_memory_mb: the light-side beams of chain " + chain.name() + " for light " +
                                     std::to_string(l) + " need more than the " + std::to_string(static_cast<long long>((cap - std::min(cap, held())) >> 20)) +
                                     " MiB left of " + std::to_string(static_cast<long long>(cap_mb)) +
                                     " MiB, even unrefined: raise the cap (render's beams={'max_memory_mb': ...}, the command line's "
                                     "--beam-memory) or prune with the hierarchy");
        // each level about halves the beams: twice the target cone, half the pieces, and at
        // the end no refinement at all
        bc.target_half = std::min(kPi, 2.0 * bc.target_half);
        bc.max_pieces = std::max(1, bc.max_pieces / 2);
        if (bc.max_pieces == 1) bc.max_depth = 0;
        ++level;
    }
}

BeamTable Renderer::prepare_beams(const RenderConfig &cfg, const std::vector<ChainSpec> &chains, int threads,
                                  const std::atomic<bool> *cancel) const {
    BeamTable bt;
    bt.lights = s_.point_lights.size() + s_.area_lights.size();
    if (cfg.pruning != Pruning::beams || receiver_boxes_.empty()) return bt;
    bt.beams.assign(chains.size() * bt.lights, {});
    bt.grid.assign(bt.lights, 1);
    const std::lock_guard<std::mutex> lock(beams_mutex_);
    const auto &tris = [&](VertexType t) -> const std::vector<BeamTriangle> & {
        return t == VertexType::reflect ? reflective_beam_tris_ : dielectric_beam_tris_;
    };
    // one grid per light (the cell of a sample does not depend on the chain): the finest the
    // one-vertex chains ask for; two-vertex chains keep one cell unless light_grid says otherwise
    // (a pair's beams are many: ~221k on `ball` for one point light)
    for (std::size_t l = 0; l < bt.lights; ++l)
        for (const ChainSpec &chain : chains)
            if (chain.vertices == 1 || cfg.beams.light_grid > 0)
                bt.grid[l] = std::max(bt.grid[l], light_grid(static_cast<int>(l), tris(chain.last()), cfg.beams));
    for (std::size_t c = 0; c < chains.size(); ++c) {
        const ChainSpec &chain = chains[c];
        const int k = chain.vertices;
        const std::vector<BeamTriangle> &near = tris(chain.type(0)), &far = tris(chain.last());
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
                const auto key = std::make_tuple(chain.name(), static_cast<int>(l), g, own, cfg.beams.target_half, cfg.beams.max_depth,
                                                 cfg.beams.max_pieces, cfg.beams.max_memory_mb, cfg.closed_bodies);
                auto it = beam_cache_.find(key);
                if (it == beam_cache_.end()) {
                    std::unique_ptr<LightBeams> lb = build_within_memory(chain, l, g, own, near, far, cfg, bt, threads, cancel);
                    if (!lb) {  // cancelled: not kept, nothing rendered
                        bt.cancelled = true;
                        return bt;
                    }
                    it = beam_cache_.emplace(key, std::shared_ptr<const LightBeams>(std::move(lb))).first;
                }
                cells.push_back(it->second.get());
                bt.held.push_back(it->second);
            }
        }
    }
    return bt;
}

Renderer::SplatTable Renderer::prepare_splats(const RenderConfig &cfg, const std::vector<ChainSpec> &chains, int threads,
                                              const std::atomic<bool> *cancel, std::uint64_t &traced) const {
    SplatTable spt;
    spt.lights = s_.point_lights.size() + s_.area_lights.size();
    if (cfg.splat.samples == 0 || spt.lights == 0) return spt;
    const std::lock_guard<std::mutex> lock(beams_mutex_);
    for (const ChainSpec &spec : chains)
        for (std::size_t l = 0; l < spt.lights; ++l) {
            const std::string chain = spec.name();
            const bool area = l >= s_.point_lights.size();
            const int points = area ? cfg.splat.light_points : 1;
            const auto key = std::make_tuple(chain, static_cast<int>(l), cfg.splat.samples, points);
            auto it = splat_cache_.find(key);
            if (it == splat_cache_.end()) {
                std::vector<SplatEmitter> emitters;
                if (!area) {
                    const auto &I = s_.point_lights[l].intensity;
                    emitters.push_back({s_.point_lights[l].position, Vec3{}, {I[0], I[1], I[2]}, false, &s_.point_lights[l]});
                } else {
                    // the area light's quadrature: the rank-1 lattice of sample_emitters' light
                    // samples, unshifted, each point an equal share of its power
                    const RenderAreaLight &al = s_.area_lights[l - s_.point_lights.size()];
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

bool Renderer::prepare_trees(const std::vector<ChainSpec> &chains, const std::atomic<bool> *cancel, bool pairs) const {
    const std::lock_guard<std::mutex> lock(pairs_mutex_);
    if (!trees_ready_) {
        auto point = [&](std::int64_t f, int k) { return corner(f, k); };
        auto normal = [&](std::int64_t f, int k) { return corner_normal(f, k); };
        reflective_tree_ = SpecularHierarchy(reflective_faces_, point, normal);
        dielectric_tree_ = SpecularHierarchy(dielectric_faces_, point, normal);
        trees_ready_ = true;
    }
    for (const ChainSpec &c : chains)
        if (pairs && c.vertices == 2)
            for (int i = 0; i < 2; ++i)
                if (!(c.reflect(i) ? reflective_tree_ : dielectric_tree_).prepare_pairs(cancel)) return false;
    return true;
}

GlintTable Renderer::find_glints(const RenderConfig &cfg, int threads, const std::atomic<bool> *cancel) const {
    check_render_config(cfg);
    const std::vector<ChainSpec> chains = parse_chains(cfg.glint_chains);
    RenderConfig gcfg = cfg;
    if (gcfg.pruning == Pruning::beams) gcfg.pruning = Pruning::hierarchy;  // light-side beams cover receivers only
    // Without the pairs' bounds: they pay for a render's visit per shading point, not for the one
    // visit per light and chain here. Crushed foil RR (17k triangles): the bounds took 6.9 s and
    // removed 11 of 1.53M candidates (no glint), against 12.9 s for the visit itself.
    if (gcfg.pruning == Pruning::hierarchy && !prepare_trees(chains, cancel, false)) {
        GlintTable stopped;
        stopped.complete = false;
        return stopped;
    }
    const BeamTable none;
    const RenderContext ctx{s_, bvh_, scale_, gcfg, chains, none, reflective_faces_, dielectric_faces_, reflective_tree_,
                            dielectric_tree_, dielectric_eta_, reflective_area_cdf_, dielectric_area_cdf_, bodies_};
    return specpoly::find_glints(ctx, chains, resolve_threads(threads), cancel);
}

bool Renderer::walk(const std::string &chain, const Vec3 &x, const Vec3 &y, const WalkParams &p, const RenderConfig &cfg,
                    WalkVertex *vs, WalkPath &out) const {
    RenderConfig wcfg = cfg;
    wcfg.chains = {chain};
    wcfg.manifold.mnee = p;  // checked with the rest
    check_render_config(wcfg);
    const std::vector<ChainSpec> chains = parse_chains(wcfg.chains);
    if (!is_finite(x) || !is_finite(y)) throw std::invalid_argument("walk: x and y must be finite");
    for (int i = 0; i < chains[0].vertices; ++i) {
        const std::int64_t f = vs[i].face;
        if (f < 0 || f >= static_cast<std::int64_t>(s_.faces.size()) || !std::isfinite(vs[i].u) || !std::isfinite(vs[i].v))
            throw std::invalid_argument("walk: seed " + std::to_string(i) + " must be a face of the scene with finite barycentrics");
        const MaterialType m = s_.materials[static_cast<std::size_t>(s_.face_material[static_cast<std::size_t>(f)])].type;
        if (chains[0].reflect(i) ? !is_specular(m) : m != MaterialType::dielectric)
            throw std::invalid_argument("walk: seed " + std::to_string(i) + "'s face cannot hold a " + std::string(1, chain[static_cast<std::size_t>(i)]) + " vertex");
    }
    const BeamTable none;
    const RenderContext ctx{s_, bvh_, scale_, wcfg, chains, none, reflective_faces_, dielectric_faces_, reflective_tree_,
                            dielectric_tree_, dielectric_eta_, reflective_area_cdf_, dielectric_area_cdf_, bodies_};
    return manifold_walk(ctx, chains[0], x, y, p, vs, out);
}

std::vector<double> Renderer::render_region(int x0, int y0, int x1, int y1, const RenderConfig &cfg, int threads,
                                            RenderStats *stats, const std::atomic<bool> *cancel,
                                            std::vector<std::uint8_t> *rows_done) const {
    check_render_config(cfg);
    const std::vector<ChainSpec> chains = parse_chains(cfg.chains);
    const RenderCamera &cam = s_.camera;
    x0 = std::clamp(x0, 0, cam.width);
    x1 = std::clamp(x1, x0, cam.width);
    y0 = std::clamp(y0, 0, cam.height);
    y1 = std::clamp(y1, y0, cam.height);
    const int h = y1 - y0;
    Film film(x0, y0, x1, y1);
    const CameraFrame frame(cam);
    threads = resolve_threads(threads);
    // built on first use: beams (the default) and exhaustive enumeration do without
    if (cfg.pruning == Pruning::hierarchy && !prepare_trees(chains, cancel)) {
        if (rows_done) rows_done->assign(static_cast<std::size_t>(h), 0);
        return std::move(film).take();  // stopped while building the pairs' bounds: no row finished
    }
    const auto beams0 = std::chrono::steady_clock::now();
    const BeamTable bt = prepare_beams(cfg, chains, threads, cancel);
    const double beam_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - beams0).count();
    const auto splats0 = std::chrono::steady_clock::now();
    std::uint64_t splat_traced = 0;
    const SplatTable spt = bt.cancelled ? SplatTable{} : prepare_splats(cfg, chains, threads, cancel, splat_traced);
    const double splat_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - splats0).count();
    threads = std::max(1, std::min(threads, h));
    std::vector<RenderStats> per(static_cast<std::size_t>(threads));
    // every row unfinished until its thread completes it; each thread writes only its own rows' bytes
    if (rows_done) rows_done->assign(static_cast<std::size_t>(h), 0);
    if (bt.cancelled || spt.cancelled) return std::move(film).take();  // stopped while building the beams or splats: no row finished
    const RenderContext ctx{s_, bvh_, scale_, cfg, chains, bt, reflective_faces_, dielectric_faces_, reflective_tree_,
                            dielectric_tree_, dielectric_eta_, reflective_area_cdf_, dielectric_area_cdf_, bodies_};
    const CausticsIntegrator caustics(ctx);
    const Integrator &integrator = caustics;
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
                    const PixelSample ps = pixel_sample(cfg.seed, x, y, s, cfg.spp, cfg.jitter);
                    ++st.camera_rays;
                    integrator.camera_ray(cam.origin, frame.direction(cam, ps.px, ps.py), ps.key, any_splat ? skip.data() : nullptr,
                                          acc, st);
                }
                if (stopped) break;
                film.set_from_samples(x, y, acc, cfg.spp);
                for (std::size_t i = 0; i < spt.splats.size(); ++i)
                    if (skip[i]) {
                        ++st.splat_pixels;
                        film.add(x, y, &spt.splats[i]->rgb[3 * pixel]);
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
        st.solve_times = st.solve_times.in_ns(per_tick * 1e9);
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
                    stats->beam_memory += lb->memory();
                    stats->beam_coarsened += lb->stats().coarsened > 0 ? 1 : 0;
                }
        stats->beam_seconds += beam_seconds;
        stats->splat_samples += splat_traced;
        stats->splat_seconds += splat_seconds;
    }
    return std::move(film).take();
}

}  // namespace specpoly
