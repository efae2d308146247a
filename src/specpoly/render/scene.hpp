// The scene as the renderer holds it: triangles with vertex normals and a material each, point
// and area lights, and a pinhole camera. Plain aggregates; the Renderer validates them.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "specpoly/math/constants.hpp"
#include "specpoly/math/vec3.hpp"
#include "specpoly/render/environment.hpp"
#include "specpoly/render/microfacet.hpp"
#include "specpoly/render/texture.hpp"

namespace specpoly {

// A diffuse receiver, a smooth conductor (R vertices), a smooth dielectric (R and T vertices),
// a rough conductor, a plastic or a rough plastic (glossy receivers: receiver_bsdf.hpp).
enum class MaterialType : int { diffuse = 0, conductor = 1, dielectric = 2, rough_conductor = 3, plastic = 4, rough_plastic = 5 };

// Receivers gather light at shading points; specular materials are the chains' vertices.
[[nodiscard]] inline bool is_receiver(MaterialType t) {
    return t == MaterialType::diffuse || t == MaterialType::rough_conductor || t == MaterialType::plastic ||
           t == MaterialType::rough_plastic;
}
[[nodiscard]] inline bool is_specular(MaterialType t) { return t == MaterialType::conductor || t == MaterialType::dielectric; }

// Sidedness is Mitsuba 3's (METHOD.md section 6): a diffuse surface scatters, and a conductor
// reflects, only light arriving on the side its shading normal faces, unless `twosided`; a
// dielectric scatters on both sides whatever the flag.
struct RenderMaterial {
    MaterialType type = MaterialType::diffuse;
    bool twosided = false;
    double albedo[3] = {0.8, 0.8, 0.8};
    int texture = -1;  // a diffuse reflectance texture (RenderScene::textures), or -1: albedo (plastic: its diffuse
                       // reflectance)
    double eta3[3] = {1, 1, 1}, k3[3] = {0, 0, 0}, specular[3] = {1, 1, 1};  // conductor (smooth or rough)
    double alpha = 0.1;  // rough conductor or rough plastic: the microfacets' roughness
    bool ggx = true;     // rough conductor or rough plastic: GGX (true) or Beckmann microfacets
    double eta = 1.5;        // dielectric inside; plastic: its coating's index (int_ior / ext_ior)
    bool nonlinear = false;  // plastic: Mitsuba's `nonlinear` (internal scattering shifts its colour)
    // rough plastic: its coating's tables, derived from alpha, ggx and eta (the Renderer fills
    // them: prepare_material)
    RoughTransmittance rough;
};

// Fills what a material derives from its parameters (a rough plastic's tables).
inline void prepare_material(RenderMaterial &m) {
    if (m.type == MaterialType::rough_plastic) m.rough = rough_transmittance(m.alpha, m.eta, m.ggx);
}

struct RenderCamera {
    Vec3 origin, forward, up;
    double fov = 40.0;  // horizontal, degrees
    int width = 64, height = 64;
    // A camera transform with a reflection (Mitsuba's to_world with a negative determinant, as
    // `<scale x="-1"/>` gives): the film's x runs against forward x up instead of along it.
    bool mirror = false;
};

// A small area light of uniform radiance (W / m^2 / sr per channel), emitting from one side:
// a sphere (outwards) or a parallelogram center + s u + t v, s, t in [-1, 1] (along u x v).
// Lights are not geometry: they do not cast shadows; camera rays that meet one see its radiance.
// A point light of radiant intensity `intensity` (W / sr per channel), the same in every
// direction, or a spot (Mitsuba's `spot`): full intensity within beam_width of its axis, none
// beyond cutoff (angles in radians), and in between falling linearly in the angle.
struct RenderPointLight {
    Vec3 position;
    std::array<double, 3> intensity{1, 1, 1};
    bool spot = false;
    Vec3 axis{0, 0, 1};  // unit
    double cutoff = 0.0, beam_width = 0.0;
    // The fraction of `intensity` sent along d (any length, away from the light).
    [[nodiscard]] double falloff(const Vec3 &d) const {
        if (!spot) return 1.0;
        const double c = dot(d, axis) / norm(d);
        if (!(c > std::cos(cutoff))) return 0.0;
        if (c >= std::cos(beam_width)) return 1.0;
        return (cutoff - std::acos(std::min(1.0, c))) / (cutoff - beam_width);
    }
};

enum class AreaShape : int { sphere = 0, parallelogram = 1 };

struct RenderAreaLight {
    AreaShape shape = AreaShape::sphere;
    Vec3 center, u, v;
    double radius = 0.0;
    std::array<double, 3> radiance{1, 1, 1};
    [[nodiscard]] double area() const;
    [[nodiscard]] Vec3 normal() const;  // parallelogram: unit u x v
    // The point of parameters (s1, s2) in [0, 1)^2, uniform in area, and its unit normal.
    void sample(double s1, double s2, Vec3 &y, Vec3 &n) const;
    // The ray parameter (in [t_min, t_max)) where o + t d meets the emitting side, or -1.
    [[nodiscard]] double intersect(const Vec3 &o, const Vec3 &d, double t_min, double t_max) const;
};

struct RenderScene {
    std::vector<Vec3> positions, normals;            // per vertex (unit normals)
    std::vector<std::array<std::int64_t, 3>> faces;  // vertex indices
    std::vector<int> face_material;
    std::vector<RenderMaterial> materials;
    std::vector<RenderTexture> textures;
    // texture coordinates at each face's three corners (u0 v0 u1 v1 u2 v2); empty: every face's
    // barycentrics (Mitsuba's uv on a mesh without texture coordinates)
    std::vector<std::array<double, 6>> face_uv;
    std::vector<RenderPointLight> point_lights;
    std::vector<RenderAreaLight> area_lights;
    RenderEnvironment environment;  // light from infinity (environment.hpp), or none
    RenderCamera camera;
};

// The unit shading normal of face f at barycentrics (u, v): its vertex normals interpolated.
[[nodiscard]] inline Vec3 shading_normal(const RenderScene &s, std::int64_t f, double u, double v) {
    const auto &fc = s.faces[static_cast<std::size_t>(f)];
    return normalize((1.0 - u - v) * s.normals[static_cast<std::size_t>(fc[0])] +
                     u * s.normals[static_cast<std::size_t>(fc[1])] + v * s.normals[static_cast<std::size_t>(fc[2])]);
}

// The diffuse reflectance of material m at barycentrics (u, v) of face f: its albedo, or its
// texture at the point's texture coordinates.
inline void diffuse_albedo(const RenderScene &s, const RenderMaterial &m, std::int64_t f, double u, double v, double out[3]) {
    if (m.texture < 0) {
        for (int k = 0; k < 3; ++k) out[k] = m.albedo[k];
        return;
    }
    double tu = u, tv = v;
    if (!s.face_uv.empty()) {
        const auto &c = s.face_uv[static_cast<std::size_t>(f)];
        tu = (1.0 - u - v) * c[0] + u * c[2] + v * c[4];
        tv = (1.0 - u - v) * c[1] + u * c[3] + v * c[5];
    }
    s.textures[static_cast<std::size_t>(m.texture)].eval(tu, tv, out);
}

// The camera's image plane at distance 1 along `forward`: the ray through film point (px, py)
// (pixels, y down, (0, 0) the top-left corner) is forward + sx right + sy up with
// sx = (2 px / width - 1) tx and sy = (1 - 2 py / height) ty; right is forward x up, or its
// opposite for a mirroring camera. The renderer shoots its camera rays and the splat (splat.hpp)
// projects landing points through the same frame.
struct CameraFrame {
    Vec3 forward, right, up;
    double tx = 1.0, ty = 1.0;  // half-extents of the image plane
    explicit CameraFrame(const RenderCamera &c)
        : forward(normalize(c.forward)), right(normalize(cross(forward, c.up))), up(cross(right, forward)),
          tx(std::tan(0.5 * c.fov * kPi / 180.0)), ty(tx * c.height / c.width) {
        if (c.mirror) right = -right;
    }
    [[nodiscard]] Vec3 direction(const RenderCamera &c, double px, double py) const {
        return forward + ((2.0 * px / c.width - 1.0) * tx) * right + ((1.0 - 2.0 * py / c.height) * ty) * up;
    }
};

}  // namespace specpoly
