#include "specpoly/render/splat.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "specpoly/math/parallel.hpp"
#include "specpoly/render/contribution.hpp"

namespace specpoly {

namespace {

// What one sample leaves in one pixel (kept per chunk, then added in chunk order: the sums do
// not depend on the thread count).
struct Deposit {
    std::int64_t pixel;
    double rgb[3];
};

// Samples per chunk of light-side triangles: chunks are the unit of parallel work and of the
// ordered merge; 2^14 samples of 32 bytes keep a chunk's deposits within half a MiB.
constexpr std::int64_t kChunkSamples = std::int64_t{1} << 14;

bool matches(char letter, int type) { return letter == 'R' ? (type == 1 || type == 2) : type == 2; }

class Tracer {
  public:
    Tracer(const RenderScene &s, const Bvh &bvh, double scale, const std::string &trace_order, int light)
        : s_(s), bvh_(bvh), scale_(scale), letters_(trace_order), frame_(s.camera), light_(s.light_position[static_cast<std::size_t>(light)]) {
        const auto &I = s.light_intensity[static_cast<std::size_t>(light)];
        for (int k = 0; k < 3; ++k) intensity_[k] = I[static_cast<std::size_t>(k)];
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
        if (!(domega > 0.0) || !visible(light_, y)) return;
        double w[3];
        for (int k = 0; k < 3; ++k) w[k] = intensity_[k] * domega;
        vertex(0, f, u, v, light_, y, w, out);
    }

  private:
    [[nodiscard]] bool visible(const Vec3 &a, const Vec3 &b) const {  // as Renderer::visible
        const Vec3 d = b - a;
        const double eps = 1e-7 * scale_ / std::max(norm(d), 1e-300) + 1e-9;
        return eps >= 0.5 || bvh_.intersect(a, d, eps, 1.0 - eps, true).face < 0;
    }

    // Vertex i of the chain (trace order) at barycentrics (u, v) of face f, point y, reached
    // from o with weight w (flux per channel).
    void vertex(int i, std::int64_t f, double u, double v, const Vec3 &o, const Vec3 &y, const double w[3],
                std::vector<Deposit> &out) const {
        const auto &fc = s_.faces[static_cast<std::size_t>(f)];
        const Vec3 &p0 = s_.positions[static_cast<std::size_t>(fc[0])];
        const Vec3 n = normalize((1.0 - u - v) * s_.normals[static_cast<std::size_t>(fc[0])] +
                                 u * s_.normals[static_cast<std::size_t>(fc[1])] + v * s_.normals[static_cast<std::size_t>(fc[2])]);
        Vec3 g = cross(point(f, 1) - p0, point(f, 2) - p0);
        if (dot(g, s_.normals[static_cast<std::size_t>(fc[0])] + s_.normals[static_cast<std::size_t>(fc[1])] +
                       s_.normals[static_cast<std::size_t>(fc[2])]) < 0.0)
            g = -g;  // oriented like the vertex normals (METHOD.md section 2)
        const RenderMaterial &m = s_.materials[static_cast<std::size_t>(s_.face_material[static_cast<std::size_t>(f)])];
        const Vec3 d = normalize(y - o);
        const bool outside = dot(o - p0, g) > 0.0;
        const double c = -dot(d, n);
        double wn[3];
        if (letters_[static_cast<std::size_t>(i)] == 'R') {
            const Vec3 d_out = d + (2.0 * c) * n;
            if ((dot(d_out, g) > 0.0) != outside || dot(d_out, g) == 0.0) return;  // both neighbours on one side
            for (int k = 0; k < 3; ++k)
                wn[k] = w[k] * (m.type == 2 ? fresnel_dielectric(c, outside ? 1.0 : m.eta, outside ? m.eta : 1.0)
                                            : fresnel_conductor(c, m.eta3[k], m.k3[k]) * m.specular[k]);
            next(i, y, d_out, wn, out);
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
            if (side != 0.0 && (side > 0.0) != outside) next(i, y, d_out, wn, out);
        }
    }

    // The ray leaving vertex i at y along d: the next vertex, or the receiver.
    void next(int i, const Vec3 &y, const Vec3 &d, const double w[3], std::vector<Deposit> &out) const {
        const Hit h = bvh_.intersect(y, d, 1e-9 * scale_ / std::max(norm(d), 1e-300), std::numeric_limits<double>::infinity());
        if (h.face < 0) return;
        const Vec3 x = y + h.t * d;
        const int type = s_.materials[static_cast<std::size_t>(s_.face_material[static_cast<std::size_t>(h.face)])].type;
        if (i + 1 < static_cast<int>(letters_.size())) {
            if (matches(letters_[static_cast<std::size_t>(i + 1)], type)) vertex(i + 1, h.face, h.u, h.v, y, x, w, out);
            return;
        }
        if (type == 0) land(y, x, h.face, w, out);
    }

    // The sample lands at x on diffuse face f, arriving from o: its pixel, if the camera sees x
    // directly and x is lit on the side the camera sees.
    void land(const Vec3 &o, const Vec3 &x, std::int64_t f, const double w[3], std::vector<Deposit> &out) const {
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
        const double r = norm(v), eps = 1e-7 * scale_ / std::max(r, 1e-300) + 1e-9;
        if (bvh_.intersect(cam.origin, v, eps, 1.0 - eps, true).face >= 0) return;
        for (const RenderAreaLight &al : s_.area_lights)
            if (al.intersect(cam.origin, v, 0.0, 1.0) >= 0.0) return;  // the camera sees the light there
        // |d(image plane) / d(area)| at x: the image plane at distance 1 gives ds = domega / cos^3
        // of the camera angle, and domega = cos(x) dA / r^2
        const double cos_c = a / r, cos_x = std::fabs(dot(v, ng)) / r;
        const double scale = cos_x / (r * r * cos_c * cos_c * cos_c) / pixel_area_;
        const RenderMaterial &m = s_.materials[static_cast<std::size_t>(s_.face_material[static_cast<std::size_t>(f)])];
        Deposit dep{static_cast<std::int64_t>(std::floor(py)) * cam.width + static_cast<std::int64_t>(std::floor(px)), {}};
        for (int k = 0; k < 3; ++k) dep.rgb[k] = m.albedo[k] / kPi * w[k] * scale;
        out.push_back(dep);
    }

    const RenderScene &s_;
    const Bvh &bvh_;
    double scale_;
    std::string letters_;  // trace order: the light's side first
    CameraFrame frame_;
    Vec3 light_;
    double intensity_[3] = {0, 0, 0};
    double pixel_area_ = 1.0;
};

// The midpoint rule on m x m sub-triangles of the parameter triangle: the centroids of the
// m (m + 1) / 2 upward and m (m - 1) / 2 downward sub-triangles, each of area 1 / m^2 of the whole.
template <class F>
void triangle_lattice(std::int64_t m, F &&at) {
    const double inv = 1.0 / static_cast<double>(m);
    for (std::int64_t i = 0; i < m; ++i)
        for (std::int64_t j = 0; i + j < m; ++j) {
            at((static_cast<double>(i) + 1.0 / 3.0) * inv, (static_cast<double>(j) + 1.0 / 3.0) * inv);
            if (i + j + 1 < m) at((static_cast<double>(i) + 2.0 / 3.0) * inv, (static_cast<double>(j) + 2.0 / 3.0) * inv);
        }
}

}  // namespace

CausticSplat splat_chain(const RenderScene &s, const Bvh &bvh, double scale, const std::string &chain, int light,
                         std::int64_t samples, int threads, const std::atomic<bool> *cancel) {
    CausticSplat out;
    const RenderCamera &cam = s.camera;
    const std::size_t pixels = static_cast<std::size_t>(cam.width) * static_cast<std::size_t>(cam.height);
    out.rgb.assign(3 * pixels, 0.0);
    out.count.assign(pixels, 0);
    const std::string order(chain.rbegin(), chain.rend());
    const Tracer tracer(s, bvh, scale, order, light);
    // the light-side triangles and their lattice sizes: samples shared in proportion to the solid
    // angle each subtends at the light (at its centroid), so that samples are about equally dense
    // in the light's directions
    std::vector<std::int64_t> faces;
    std::vector<double> omega;
    double total = 0.0;
    for (std::size_t f = 0; f < s.faces.size(); ++f) {
        if (!matches(order[0], s.materials[static_cast<std::size_t>(s.face_material[f])].type)) continue;
        const auto fi = static_cast<std::int64_t>(f);
        const Vec3 p0 = tracer.point(fi, 0), p1 = tracer.point(fi, 1), p2 = tracer.point(fi, 2);
        const Vec3 l = (p0 + p1 + p2) * (1.0 / 3.0) - tracer.light();
        const double r2 = dot(l, l);
        const double w = 0.5 * std::fabs(dot(cross(p1 - p0, p2 - p0), l)) / (r2 * std::sqrt(r2));
        faces.push_back(fi);
        omega.push_back(std::isfinite(w) ? w : 0.0);
        total += omega.back();
    }
    std::vector<std::int64_t> side(faces.size(), 1);
    for (std::size_t i = 0; i < faces.size(); ++i)
        if (total > 0.0)  // sum m^2 <= sum (sqrt(samples w / total) + 1)^2 <= samples + 2 sqrt(samples F) + F
            side[i] = std::max<std::int64_t>(1, static_cast<std::int64_t>(std::ceil(std::sqrt(static_cast<double>(samples) * omega[i] / total))));
    // chunks of consecutive triangles of about kChunkSamples samples, processed a wave at a time
    std::vector<std::size_t> chunk_start{0};
    std::int64_t acc = 0;
    for (std::size_t i = 0; i < faces.size(); ++i) {
        acc += side[i] * side[i];
        if (acc >= kChunkSamples) {
            chunk_start.push_back(i + 1);
            acc = 0;
        }
    }
    if (chunk_start.back() != faces.size()) chunk_start.push_back(faces.size());
    const std::int64_t chunks = static_cast<std::int64_t>(chunk_start.size()) - 1;
    const std::int64_t wave = 4 * resolve_threads(threads);
    std::vector<std::vector<Deposit>> deposits(static_cast<std::size_t>(wave));
    for (std::int64_t c0 = 0; c0 < chunks; c0 += wave) {
        const std::int64_t n = std::min(wave, chunks - c0);
        parallel_for(
            n, threads,
            [&](std::int64_t j) {
                std::vector<Deposit> &dep = deposits[static_cast<std::size_t>(j)];
                dep.clear();
                const auto c = static_cast<std::size_t>(c0 + j);
                for (std::size_t i = chunk_start[c]; i < chunk_start[c + 1]; ++i) {
                    if (cancel && cancel->load(std::memory_order_relaxed)) return;
                    const std::int64_t f = faces[i];
                    const Vec3 p0 = tracer.point(f, 0);
                    const double area = 0.5 * norm(cross(tracer.point(f, 1) - p0, tracer.point(f, 2) - p0)) /
                                        static_cast<double>(side[i] * side[i]);
                    triangle_lattice(side[i], [&](double u, double v) { tracer.sample(f, u, v, area, dep); });
                }
            },
            cancel);
        if (cancel && cancel->load(std::memory_order_relaxed)) return out;
        for (std::int64_t j = 0; j < n; ++j)
            for (const Deposit &d : deposits[static_cast<std::size_t>(j)]) {
                const auto p = static_cast<std::size_t>(d.pixel);
                for (int k = 0; k < 3; ++k) out.rgb[3 * p + static_cast<std::size_t>(k)] += d.rgb[k];
                if (out.count[p] < UINT32_MAX) ++out.count[p];  // saturates (a sample may land twice)
            }
    }
    for (std::int64_t m : side) out.samples += static_cast<std::uint64_t>(m * m);
    out.complete = true;
    return out;
}

}  // namespace specpoly
