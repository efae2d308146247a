#include "specpoly/render/splat.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "specpoly/math/parallel.hpp"
#include "specpoly/render/contribution.hpp"
#include "specpoly/render/ray_offsets.hpp"
#include "specpoly/render/receiver_bsdf.hpp"

namespace specpoly {

namespace {

// What one sample leaves in one pixel (kept per chunk, then added in chunk order: the sums do
// not depend on the thread count).
struct Deposit {
    std::int64_t pixel;
    double rgb[3];
    bool lands = false;  // the pixel the sample lands in (counted), else one its footprint overlaps
};

// Samples per chunk: chunks (runs of an emitter's samples, across its triangles) are the unit of
// parallel work and of the ordered merge. With at most (kMaxFootprint + 1)^2 deposits of 40
// bytes per sample and branch, a chunk holds at most ~8 MiB of them (typically ~0.5 MiB).
constexpr std::int64_t kChunkSamples = std::int64_t{1} << 12;

// Light-side triangle counts per group of emitters whose lattice prefix sums are held at once
// (8 bytes each): the group's chunks form one pool of parallel work.
constexpr std::int64_t kMaxGroupEntries = std::int64_t{1} << 24;

// The widest footprint a sample spreads over, in pixels: a sample wider than this stands for a
// region with under 1/16 sample per pixel, where no pixel takes the splat unless min_count is 1,
// so its shape there hardly matters; the bound keeps a sample's deposits to at most
// (kMaxFootprint + 1)^2.
constexpr double kMaxFootprint = 4.0;

// Vertices a chain may have: light_jacobian's limit.
constexpr int kMaxSplatVertices = 8;

bool matches(char letter, MaterialType type) {
    return letter == 'R' ? is_specular(type) : type == MaterialType::dielectric;
}

// One sample's path while it is traced: its vertices so far (trace order) for the Jacobian at
// the landing point, its first vertex and its solid angle at the light.
struct Walk {
    TraceVertex tv[kMaxSplatVertices];
    Vec3 first;
    double domega = 0.0;
};

class Tracer {
  public:
    Tracer(const RenderScene &s, const Bvh &bvh, double scale, const std::string &trace_order, const SplatEmitter &e)
        : s_(s), bvh_(bvh), scale_(scale), letters_(trace_order), frame_(s.camera), emitter_(e), light_(e.y) {
        pixel_area_ = (2.0 * frame_.tx / s.camera.width) * (2.0 * frame_.ty / s.camera.height);
    }

    [[nodiscard]] const Vec3 &light() const { return light_; }
    [[nodiscard]] Vec3 point(std::int64_t f, int k) const {
        return s_.positions[static_cast<std::size_t>(s_.faces[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)])];
    }

    // The sample at barycentrics (u, v) of light-side face f, standing for `area` of it.
    void sample(std::int64_t f, double u, double v, double area, std::vector<Deposit> &out) const {
        const Vec3 p0 = point(f, 0), p1 = point(f, 1), p2 = point(f, 2);
        const Vec3 y = (1.0 - u - v) * p0 + u * p1 + v * p2;
        const Vec3 l = y - light_;
        const double r2 = dot(l, l);
        const Vec3 g = normalize(cross(p1 - p0, p2 - p0));
        const double domega = area * std::fabs(dot(g, l)) / (r2 * std::sqrt(r2));
        // the emitter's cosine, or a spot's falloff
        const double cy = emitter_.oriented ? dot(emitter_.n, l) / std::sqrt(r2) : emitter_.point ? emitter_.point->falloff(l) : 1.0;
        if (!(domega > 0.0) || !(cy > 0.0) || !visible(light_, y)) return;
        double w[3];
        for (int k = 0; k < 3; ++k) w[k] = emitter_.I[k] * cy * domega;
        Walk walk;
        walk.first = y;
        walk.domega = domega;
        vertex(0, f, u, v, light_, y, w, walk, out);
    }

  private:
    [[nodiscard]] bool visible(const Vec3 &a, const Vec3 &b) const {  // as RenderContext::visible
        const Vec3 d = b - a;
        const double eps = segment_offset(scale_, d);
        return eps >= 0.5 || bvh_.intersect(a, d, eps, 1.0 - eps, true).face < 0;
    }

    // Vertex i of the chain (trace order) at barycentrics (u, v) of face f, point y, reached
    // from o with weight w (flux per channel).
    void vertex(int i, std::int64_t f, double u, double v, const Vec3 &o, const Vec3 &y, const double w[3], Walk &walk,
                std::vector<Deposit> &out) const {
        const auto &fc = s_.faces[static_cast<std::size_t>(f)];
        const Vec3 &p0 = s_.positions[static_cast<std::size_t>(fc[0])];
        const Vec3 n = shading_normal(s_, f, u, v);
        const RenderMaterial &m = s_.materials[static_cast<std::size_t>(s_.face_material[static_cast<std::size_t>(f)])];
        const bool reflect = letters_[static_cast<std::size_t>(i)] == 'R';
        const Vec3 &n0 = s_.normals[static_cast<std::size_t>(fc[0])];
        walk.tv[i] = {p0, point(f, 1) - p0, point(f, 2) - p0, n0, s_.normals[static_cast<std::size_t>(fc[1])] - n0,
                      s_.normals[static_cast<std::size_t>(fc[2])] - n0, m.type == MaterialType::dielectric ? m.eta : 1.0, reflect};
        const Vec3 g = oriented_normal(walk.tv[i]);  // oriented like the vertex normals (METHOD.md section 2)
        const Vec3 d = normalize(y - o);
        const bool outside = dot(o - p0, g) > 0.0;
        const double c = -dot(d, n);
        double wn[3];
        if (reflect) {
            // a one-sided conductor reflects only light arriving in front of its shading normal
            if (m.type == MaterialType::conductor && !m.twosided && !(c > 0.0)) return;
            const Vec3 d_out = d + (2.0 * c) * n;
            if ((dot(d_out, g) > 0.0) != outside || dot(d_out, g) == 0.0) return;  // both neighbours on one side
            for (int k = 0; k < 3; ++k)
                wn[k] = w[k] * (m.type == MaterialType::dielectric ? fresnel_dielectric(c, outside ? 1.0 : m.eta, outside ? m.eta : 1.0)
                                            : fresnel_conductor(c, m.eta3[k], m.k3[k]) * m.specular[k]);
            next(i, y, d_out, wn, walk, out);
            return;
        }
        const double eta_i = outside ? 1.0 : m.eta, eta_t = outside ? m.eta : 1.0, r = eta_i / eta_t;
        const Vec3 nn = c < 0.0 ? -n : n;  // towards the incoming side
        const double cc = std::fabs(c), k2 = 1.0 - r * r * (1.0 - cc * cc);
        if (!(k2 >= 0.0)) return;  // total internal reflection: no refraction
        const double t = 1.0 - fresnel_dielectric(cc, eta_i, eta_t);
        for (int k = 0; k < 3; ++k) wn[k] = w[k] * t;
        // The law fixes the tangential part; both signs of the normal part satisfy it (the second
        // returns to the incoming side of the shading plane), and each is a path where it leaves
        // to the other geometric side.
        for (const double sign : {-1.0, 1.0}) {
            const Vec3 d_out = r * d + (r * cc + sign * std::sqrt(k2)) * nn;
            const double side = dot(d_out, g);
            walk.tv[i].mirrored = sign > 0.0;
            if (side != 0.0 && (side > 0.0) != outside) next(i, y, d_out, wn, walk, out);
        }
    }

    // The ray leaving vertex i at y along d: the next vertex, or the receiver.
    void next(int i, const Vec3 &y, const Vec3 &d, const double w[3], Walk &walk, std::vector<Deposit> &out) const {
        const Hit h = bvh_.intersect(y, d, ray_t_min(scale_, d), std::numeric_limits<double>::infinity());
        if (h.face < 0) return;
        const Vec3 x = y + h.t * d;
        const MaterialType type = s_.materials[static_cast<std::size_t>(s_.face_material[static_cast<std::size_t>(h.face)])].type;
        if (i + 1 < static_cast<int>(letters_.size())) {
            if (matches(letters_[static_cast<std::size_t>(i + 1)], type)) vertex(i + 1, h.face, h.u, h.v, y, x, w, walk, out);
            return;
        }
        if (is_receiver(type)) land(y, x, h.face, h.u, h.v, w, walk, out);
    }

    // The sample lands at x (barycentrics u, v) on diffuse face f, arriving from o: its pixel, if
    // the camera sees x directly, x is lit on the side the camera sees, and that side is the
    // front of a one-sided material.
    void land(const Vec3 &o, const Vec3 &x, std::int64_t f, double u, double v_, const double w[3], const Walk &walk,
              std::vector<Deposit> &out) const {
        const RenderCamera &cam = s_.camera;
        const Vec3 v = x - cam.origin;
        const double a = dot(v, frame_.forward);
        if (!(a > 0.0)) return;
        const double px = (dot(v, frame_.right) / a / frame_.tx + 1.0) * 0.5 * cam.width;
        const double py = (1.0 - dot(v, frame_.up) / a / frame_.ty) * 0.5 * cam.height;
        if (!(px >= 0.0 && px < cam.width && py >= 0.0 && py < cam.height)) return;
        const Vec3 p0 = point(f, 0);
        const Vec3 ng = normalize(cross(point(f, 1) - p0, point(f, 2) - p0));
        if (!(dot(o - x, ng) * dot(cam.origin - x, ng) > 0.0)) return;  // lit from the side the camera sees
        const RenderMaterial &m = s_.materials[static_cast<std::size_t>(s_.face_material[static_cast<std::size_t>(f)])];
        if (!m.twosided && !(dot(cam.origin - x, shading_normal(s_, f, u, v_)) > 0.0)) return;
        const double r = norm(v), eps = segment_offset(scale_, v);
        if (bvh_.intersect(cam.origin, v, eps, 1.0 - eps, true).face >= 0) return;
        for (const RenderAreaLight &al : s_.area_lights)
            if (al.intersect(cam.origin, v, 0.0, 1.0) >= 0.0) return;  // the camera sees the light there
        // |d(image plane) / d(area)| at x: the image plane at distance 1 gives ds = domega / cos^3
        // of the camera angle, and domega = cos(x) dA / r^2
        const double cos_c = a / r, cos_x = std::fabs(dot(v, ng)) / r;
        const double scale = cos_x / (r * r * cos_c * cos_c * cos_c) / pixel_area_;
        double rgb[3];
        const Vec3 ns = shading_normal(s_, f, u, v_), ngo = dot(ng, ns) >= 0.0 ? ng : -ng;
        const ReceiverBsdf b = receiver_bsdf(s_, m, f, u, v_, ns, ngo, normalize(cam.origin - x));
        double fw[3];
        if (b.lambertian)
            for (int k = 0; k < 3; ++k) fw[k] = b.albedo[k] / kPi;
        else
            b.weight(normalize(o - x), fw);
        for (int k = 0; k < 3; ++k) rgb[k] = fw[k] * w[k] * scale;
        // The sample's footprint: the area its solid angle covers on the receiver (the chain's
        // exact Jacobian, contribution.hpp) as a square of that area in the image, spread over
        // the pixels it overlaps. Where samples tile the receiver, their squares tile the image
        // about as the light does, so a pixel's share does not jump by a whole sample as a
        // lattice row crosses its edge (on a flat mirror's caustic, tests/render/test_splat.py:
        // mean relative error per pixel 1.45e-3 and 6.0e-4 at 2^20 and 2^22 samples, against
        // 6.6e-3 and 3.4e-3 when each sample goes to its landing pixel alone).
        double side = 0.0;
        const LightJacobian J = light_jacobian(light_, normalize(walk.first - light_), walk.tv,
                                               static_cast<int>(letters_.size()), x, ng);
        if (J.valid && norm(J.landing - x) <= kLandingTolerance * scale_) side = std::min(kMaxFootprint, std::sqrt(J.area * walk.domega * scale));
        const auto ix = static_cast<std::int64_t>(std::floor(px)), iy = static_cast<std::int64_t>(std::floor(py));
        if (!(side > 0.0)) {
            out.push_back({iy * cam.width + ix, {rgb[0], rgb[1], rgb[2]}, true});
            return;
        }
        const double h = 0.5 * side, inv = 1.0 / (side * side);
        const double x0 = std::max(0.0, px - h), x1 = std::min<double>(cam.width, px + h);
        const double y0 = std::max(0.0, py - h), y1 = std::min<double>(cam.height, py + h);
        for (auto j = static_cast<std::int64_t>(std::floor(y0)); static_cast<double>(j) < y1; ++j) {
            const double oy = std::min(static_cast<double>(j + 1), y1) - std::max(static_cast<double>(j), y0);
            for (auto i = static_cast<std::int64_t>(std::floor(x0)); static_cast<double>(i) < x1; ++i) {
                const double a = oy * (std::min(static_cast<double>(i + 1), x1) - std::max(static_cast<double>(i), x0)) * inv;
                if (a > 0.0 || (i == ix && j == iy)) out.push_back({j * cam.width + i, {rgb[0] * a, rgb[1] * a, rgb[2] * a}, i == ix && j == iy});
            }
        }
    }

    const RenderScene &s_;
    const Bvh &bvh_;
    double scale_;
    std::string letters_;  // trace order: the light's side first
    CameraFrame frame_;
    SplatEmitter emitter_;
    Vec3 light_;
    double pixel_area_ = 1.0;
};

// The midpoint rule on m x m sub-triangles of the parameter triangle: the centroids of the
// m (m + 1) / 2 upward and m (m - 1) / 2 downward sub-triangles, each of area 1 / m^2 of the
// whole. Sub-triangle k in [0, m^2): row i (u in [i, i + 1) / m) holds 2 (m - i) - 1 of them,
// upward (r = 2 j) and downward (r = 2 j + 1) in turn, and the rows before it i (2 m - i).
void lattice_point(std::int64_t m, std::int64_t k, double &u, double &v) {
    auto i = static_cast<std::int64_t>(static_cast<double>(m) - std::sqrt(static_cast<double>(m) * static_cast<double>(m) - static_cast<double>(k)));
    i = std::clamp<std::int64_t>(i, 0, m - 1);
    while (i > 0 && i * (2 * m - i) > k) --i;  // the rounding of the square root, either way
    while (i + 1 < m && (i + 1) * (2 * m - i - 1) <= k) ++i;
    const std::int64_t r = k - i * (2 * m - i), j = r / 2;
    const double inv = 1.0 / static_cast<double>(m), off = r % 2 == 0 ? 1.0 / 3.0 : 2.0 / 3.0;
    u = (static_cast<double>(i) + off) * inv;
    v = (static_cast<double>(j) + off) * inv;
}

}  // namespace

CausticSplat splat_chain(const RenderScene &s, const Bvh &bvh, double scale, const std::string &chain,
                         const std::vector<SplatEmitter> &emitters, std::int64_t samples, int threads,
                         const std::atomic<bool> *cancel) {
    CausticSplat out;
    const RenderCamera &cam = s.camera;
    const std::size_t pixels = static_cast<std::size_t>(cam.width) * static_cast<std::size_t>(cam.height);
    out.rgb.assign(3 * pixels, 0.0);
    out.count.assign(pixels, 0);
    if (chain.empty() || chain.size() > static_cast<std::size_t>(kMaxSplatVertices)) return out;  // no such chain
    const std::string order(chain.rbegin(), chain.rend());
    std::vector<std::int64_t> faces;
    for (std::size_t f = 0; f < s.faces.size(); ++f)
        if (matches(order[0], s.materials[static_cast<std::size_t>(s.face_material[f])].type)) faces.push_back(static_cast<std::int64_t>(f));
    const double per_emitter = static_cast<double>(samples) / static_cast<double>(std::max<std::size_t>(1, emitters.size()));
    const std::int64_t F = static_cast<std::int64_t>(faces.size()), E = static_cast<std::int64_t>(emitters.size());
    if (F == 0 || E == 0) {
        out.complete = true;
        return out;
    }
    // The solid angle a light-side triangle subtends at an emitter (at its centroid): each
    // emitter's samples are shared in proportion, so that they are about equally dense in its
    // directions; a triangle's lattice side is m = ceil(sqrt(samples w / total)) >= 1, and
    // sum m^2 <= samples + 2 sqrt(samples F) + F.
    auto omega = [&](const SplatEmitter &e, std::int64_t f) {
        const Vec3 &p0 = s.positions[static_cast<std::size_t>(s.faces[static_cast<std::size_t>(f)][0])];
        const Vec3 &p1 = s.positions[static_cast<std::size_t>(s.faces[static_cast<std::size_t>(f)][1])];
        const Vec3 &p2 = s.positions[static_cast<std::size_t>(s.faces[static_cast<std::size_t>(f)][2])];
        const Vec3 l = (p0 + p1 + p2) * (1.0 / 3.0) - e.y;
        const double r2 = dot(l, l);
        const double w = 0.5 * std::fabs(dot(cross(p1 - p0, p2 - p0), l)) / (r2 * std::sqrt(r2));
        return std::isfinite(w) ? w : 0.0;
    };
    std::vector<double> total(static_cast<std::size_t>(E), 0.0);
    parallel_for(E, threads, [&](std::int64_t e) {
        double t = 0.0;
        for (std::int64_t i = 0; i < F; ++i) t += omega(emitters[static_cast<std::size_t>(e)], faces[static_cast<std::size_t>(i)]);
        total[static_cast<std::size_t>(e)] = t;
    });
    // Emitters in groups: per emitter, the prefix sums of its triangles' lattice sizes m^2
    // (its samples, numbered triangle by triangle); the group's samples split into chunks of
    // kChunkSamples, processed a wave at a time (the deposits of a wave in memory at once), each
    // wave merged in chunk order.
    const std::int64_t group = std::clamp<std::int64_t>(kMaxGroupEntries / (F + 1), 1, E);
    const std::int64_t wave = 4 * resolve_threads(threads);
    std::vector<std::vector<Deposit>> deposits(static_cast<std::size_t>(wave));
    std::vector<std::int64_t> prefix;
    struct Chunk {
        std::int64_t emitter, first, last;  // samples [first, last) of the emitter
    };
    for (std::int64_t g0 = 0; g0 < E; g0 += group) {
        const std::int64_t ng = std::min(group, E - g0);
        prefix.assign(static_cast<std::size_t>(ng * (F + 1)), 0);
        parallel_for(ng, threads, [&](std::int64_t e) {
            const SplatEmitter &em = emitters[static_cast<std::size_t>(g0 + e)];
            const double t = total[static_cast<std::size_t>(g0 + e)];
            std::int64_t *pre = prefix.data() + e * (F + 1);
            for (std::int64_t i = 0; i < F; ++i) {
                const std::int64_t m = t > 0.0 ? std::max<std::int64_t>(1, static_cast<std::int64_t>(std::ceil(
                                                     std::sqrt(per_emitter * omega(em, faces[static_cast<std::size_t>(i)]) / t))))
                                               : 1;
                pre[i + 1] = pre[i] + m * m;
            }
        });
        std::vector<Chunk> chunks;
        for (std::int64_t e = 0; e < ng; ++e) {
            const std::int64_t n = prefix[static_cast<std::size_t>(e * (F + 1) + F)];
            out.samples += static_cast<std::uint64_t>(n);
            for (std::int64_t k = 0; k < n; k += kChunkSamples) chunks.push_back({e, k, std::min(n, k + kChunkSamples)});
        }
        const auto nc = static_cast<std::int64_t>(chunks.size());
        for (std::int64_t c0 = 0; c0 < nc; c0 += wave) {
            const std::int64_t n = std::min(wave, nc - c0);
            parallel_for(
                n, threads,
                [&](std::int64_t j) {
                    std::vector<Deposit> &dep = deposits[static_cast<std::size_t>(j)];
                    dep.clear();
                    const Chunk &ch = chunks[static_cast<std::size_t>(c0 + j)];
                    const Tracer tracer(s, bvh, scale, order, emitters[static_cast<std::size_t>(g0 + ch.emitter)]);
                    const std::int64_t *pre = prefix.data() + ch.emitter * (F + 1);
                    // the triangle holding sample `first`: the last prefix at or below it
                    std::int64_t i = std::upper_bound(pre, pre + F + 1, ch.first) - pre - 1;
                    for (std::int64_t k = ch.first; k < ch.last; ++k) {
                        while (pre[i + 1] <= k) ++i;
                        if ((k & 255) == 0 && cancel && cancel->load(std::memory_order_relaxed)) return;
                        const std::int64_t f = faces[static_cast<std::size_t>(i)], mm = pre[i + 1] - pre[i];
                        const auto m = static_cast<std::int64_t>(std::llround(std::sqrt(static_cast<double>(mm))));
                        const Vec3 p0 = tracer.point(f, 0);
                        const double area = 0.5 * norm(cross(tracer.point(f, 1) - p0, tracer.point(f, 2) - p0)) / static_cast<double>(mm);
                        double u, v;
                        lattice_point(m, k - pre[i], u, v);
                        tracer.sample(f, u, v, area, dep);
                    }
                },
                cancel);
            if (cancel && cancel->load(std::memory_order_relaxed)) return out;
            for (std::int64_t j = 0; j < n; ++j)
                for (const Deposit &d : deposits[static_cast<std::size_t>(j)]) {
                    const auto p = static_cast<std::size_t>(d.pixel);
                    for (int k = 0; k < 3; ++k) out.rgb[3 * p + static_cast<std::size_t>(k)] += d.rgb[k];
                    if (d.lands && out.count[p] < UINT32_MAX) ++out.count[p];  // saturates (a sample may land twice)
                }
        }
    }
    out.complete = true;
    return out;
}

}  // namespace specpoly
