// Bindings of the render layer: the path-contribution kernels (render/contribution.hpp), the BVH,
// the scene's parts as structs with fields (render/scene.hpp) and the Renderer. Shapes and values
// are validated in Python (specpoly/contribution.py, specpoly/scene.py); sizes are re-checked
// here and values by the Renderer.
#include <nanobind/stl/array.h>
#include <nanobind/stl/string.h>

#include <atomic>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

#include "common.hpp"
#include "signals.hpp"
#include "specpoly/geometry/bvh.hpp"
#include "specpoly/render/contribution.hpp"
#include "specpoly/render/film.hpp"
#include "specpoly/render/receiver_bsdf.hpp"
#include "specpoly/render/renderer.hpp"

#include <nanobind/stl/vector.h>

namespace specpoly::bindings {

namespace {

// A Vec3 field bound as a property that reads a tuple and takes any sequence of three numbers.
template <class C>
void vec3_field(nb::class_<C> &cls, const char *name, Vec3 C::*f, const char *doc) {
    cls.def_prop_rw(
        name, [f](const C &c) { const Vec3 &v = c.*f; return std::array<double, 3>{v.x, v.y, v.z}; },
        [f](C &c, const std::array<double, 3> &a) { c.*f = Vec3{a[0], a[1], a[2]}; }, doc);
}

// A per-channel double[3] field, likewise.
template <class C>
void rgb_field(nb::class_<C> &cls, const char *name, double (C::*f)[3], const char *doc) {
    cls.def_prop_rw(
        name, [f](const C &c) { const double *v = c.*f; return std::array<double, 3>{v[0], v[1], v[2]}; },
        [f](C &c, const std::array<double, 3> &a) {
            for (int k = 0; k < 3; ++k) (c.*f)[k] = a[static_cast<std::size_t>(k)];
        },
        doc);
}

}  // namespace

void def_render(nb::module_ &m) {
    m.def(
        "light_jacobian",
        [](const std::string &chain, const InArray &light, const InArray &dir, const InArray &positions,
           const InArray &normals, const InArray &eta, const InArray &receiver, const InArray &receiver_normal,
           const InArray &points) {
            constexpr int kMaxVertices = 8;  // the trace below holds this many vertices
            check_chain_letters(chain, kMaxVertices);
            const size_t k = chain.size();
            if (light.size() != 3 || dir.size() != 3 || receiver.size() != 3 || receiver_normal.size() != 3)
                throw std::invalid_argument("light, dir, receiver, receiver_normal: expected 3 values each");
            if (positions.size() != 9 * k || normals.size() != 9 * k || eta.size() != k || points.size() != 3 * k)
                throw std::invalid_argument("positions, normals, eta, points: expected (k, 3, 3), (k, 3, 3), (k,), (k, 3)");
            TraceVertex tv[kMaxVertices];
            auto v3 = [](const double *p) { return Vec3{p[0], p[1], p[2]}; };
            for (size_t i = 0; i < k; ++i) {
                const double *p = positions.data() + 9 * i, *n = normals.data() + 9 * i;
                tv[i].p0 = v3(p);
                tv[i].e1 = v3(p + 3) - v3(p);
                tv[i].e2 = v3(p + 6) - v3(p);
                tv[i].n0 = v3(n);
                tv[i].dn1 = v3(n + 3) - v3(n);
                tv[i].dn2 = v3(n + 6) - v3(n);
                tv[i].eta = eta.data()[i];
                tv[i].reflect = chain[i] == 'R';
            }
            // each refraction on the root of its law the path takes (its neighbours: the light,
            // the path's points in trace order, the receiver)
            for (size_t i = 0; i < k; ++i) {
                const Vec3 from = i == 0 ? v3(light.data()) : v3(points.data() + 3 * (i - 1));
                const Vec3 to = i + 1 == k ? v3(receiver.data()) : v3(points.data() + 3 * (i + 1));
                tv[i].mirrored = !tv[i].reflect && refraction_mirrored(tv[i], from, v3(points.data() + 3 * i), to);
            }
            const LightJacobian J = light_jacobian(v3(light.data()), normalize(v3(dir.data())), tv, static_cast<int>(k),
                                                   v3(receiver.data()), normalize(v3(receiver_normal.data())));
            nb::dict out;
            out["valid"] = J.valid;
            out["landing"] = nb::make_tuple(J.landing.x, J.landing.y, J.landing.z);
            out["area"] = J.area;
            nb::list cosines;
            for (size_t i = 0; i < k; ++i) cosines.append(J.cos_in[i]);
            out["cos_in"] = cosines;
            return out;
        },
        nb::arg("chain"), nb::arg("light"), nb::arg("dir"), nb::arg("positions"), nb::arg("normals"), nb::arg("eta"),
        nb::arg("receiver"), nb::arg("receiver_normal"), nb::arg("points"),
        "|dA/domega| of the chain (vertices and the path's points in trace order, the light's side first): see "
        "contribution.hpp.");
    using IndexArray = nb::ndarray<const std::int64_t, nb::c_contig, nb::device::cpu>;
    nb::class_<Bvh>(m, "Bvh", "A BVH over triangles (binned SAH); see geometry/bvh.hpp.")
        .def(
            "__init__",
            [](Bvh *self, const InArray &positions, const IndexArray &faces) {
                if (positions.size() % 3 != 0 || faces.size() % 3 != 0)
                    throw std::invalid_argument("positions, faces: expected (V, 3) and (F, 3)");
                const std::int64_t nv = static_cast<std::int64_t>(positions.size() / 3);
                for (size_t i = 0; i < faces.size(); ++i)
                    if (faces.data()[i] < 0 || faces.data()[i] >= nv)
                        throw std::invalid_argument("faces: index " + std::to_string(faces.data()[i]) + " out of range");
                new (self) Bvh(positions.data(), nv, faces.data(), static_cast<std::int64_t>(faces.size() / 3));
            },
            nb::arg("positions"), nb::arg("faces"))
        .def("node_count", &Bvh::node_count)
        .def(
            "intersect",
            [](const Bvh &bvh, const InArray &origins, const InArray &dirs, double t_min, double t_max, bool any) {
                if (origins.size() % 3 != 0 || dirs.size() != origins.size())
                    throw std::invalid_argument("origins, dirs: expected two (N, 3) arrays");
                const size_t n = origins.size() / 3;
                std::vector<double> t(n), uv(2 * n);
                std::vector<std::int64_t> face(n);
                {
                    nb::gil_scoped_release release;
                    for (size_t i = 0; i < n; ++i) {
                        const double *o = origins.data() + 3 * i, *d = dirs.data() + 3 * i;
                        const Hit h = bvh.intersect({o[0], o[1], o[2]}, {d[0], d[1], d[2]}, t_min, t_max, any);
                        t[i] = h.t;
                        face[i] = h.face;
                        uv[2 * i] = h.u;
                        uv[2 * i + 1] = h.v;
                    }
                }
                return nb::make_tuple(to_numpy(std::move(t), {n}), to_numpy(std::move(face), {n}),
                                      to_numpy(std::move(uv), {n, 2}));
            },
            nb::arg("origins"), nb::arg("dirs"), nb::arg("t_min") = 0.0,
            nb::arg("t_max") = std::numeric_limits<double>::infinity(), nb::arg("any") = false,
            "Nearest hits (t, face, uv) per ray, t = inf and face = -1 for a miss; `any`: some hit (shadow rays).");
    // The scene's parts as bound structs with fields (scene.hpp); the Renderer checks their
    // values when it is built.
    nb::enum_<MaterialType>(m, "MaterialType", "A diffuse receiver, a smooth conductor or a smooth dielectric.")
        .value("diffuse", MaterialType::diffuse)
        .value("conductor", MaterialType::conductor)
        .value("dielectric", MaterialType::dielectric)
        .value("rough_conductor", MaterialType::rough_conductor)
        .value("plastic", MaterialType::plastic)
        .value("rough_plastic", MaterialType::rough_plastic);
    nb::class_<RenderMaterial> material(m, "Material", "A material as the renderer holds it (render/scene.hpp).");
    material.def(nb::init<>())
        .def_rw("type", &RenderMaterial::type)
        .def_rw("twosided", &RenderMaterial::twosided,
                "a diffuse or conductor material scatters on both sides (false: only where its shading normal faces)")
        .def_rw("eta", &RenderMaterial::eta, "a dielectric's index of refraction inside")
        .def_rw("texture", &RenderMaterial::texture, "a diffuse reflectance texture (an index into the textures), or -1")
        .def_rw("alpha", &RenderMaterial::alpha, "a rough conductor's or rough plastic's roughness")
        .def_rw("ggx", &RenderMaterial::ggx, "a rough conductor's or rough plastic's microfacets: GGX (true) or Beckmann")
        .def_rw("nonlinear", &RenderMaterial::nonlinear, "a plastic's nonlinear internal scattering (Mitsuba's flag)")
        .def(
            "receiver_weight",
            [](RenderMaterial mat, const std::array<double, 3> &n, const std::vector<std::array<double, 3>> &wo,
               const std::vector<std::array<double, 3>> &wi) {
                if (mat.type != MaterialType::rough_conductor && mat.type != MaterialType::plastic &&
                    mat.type != MaterialType::rough_plastic)
                    throw std::invalid_argument("receiver_weight: a rough conductor, a plastic or a rough plastic");
                if (const char *why = material_error(mat)) throw std::invalid_argument(std::string("receiver_weight: ") + why);
                if (mat.texture >= 0) throw std::invalid_argument("receiver_weight: not with a texture");
                if (wo.size() != wi.size()) throw std::invalid_argument("receiver_weight: wo and wi, one pair per row");
                prepare_material(mat);
                ReceiverBsdf b;
                b.lambertian = false;
                b.m = &mat;
                for (int k = 0; k < 3; ++k) b.albedo[k] = mat.albedo[k];
                b.n = b.ng = normalize(Vec3{n[0], n[1], n[2]});
                std::vector<std::array<double, 3>> out(wo.size());
                for (std::size_t i = 0; i < wo.size(); ++i) {
                    b.wo = normalize(Vec3{wo[i][0], wo[i][1], wo[i][2]});
                    b.weight(normalize(Vec3{wi[i][0], wi[i][1], wi[i][2]}), out[i].data());
                }
                return out;
            },
            nb::arg("n"), nb::arg("wo"), nb::arg("wi"),
            "A rough conductor's, plastic's or rough plastic's f(wi, wo) on a flat receiver of normal n "
            "(receiver_bsdf.hpp): the radiance towards wo per irradiance from wi, per row of the (k, 3) unit "
            "directions wo and wi (a rough plastic's tables are computed once per call).");
    rgb_field(material, "albedo", &RenderMaterial::albedo, "a diffuse material's reflectance");
    rgb_field(material, "eta3", &RenderMaterial::eta3, "a conductor's index of refraction per channel");
    rgb_field(material, "k3", &RenderMaterial::k3, "a conductor's extinction coefficient per channel");
    rgb_field(material, "specular", &RenderMaterial::specular, "a conductor's specular reflectance factor");
    nb::enum_<TextureType>(m, "TextureType", "A reflectance texture's kind (Mitsuba's checkerboard or bitmap).")
        .value("checkerboard", TextureType::checkerboard)
        .value("bitmap", TextureType::bitmap);
    nb::enum_<WrapMode>(m, "WrapMode", "How a bitmap's texel index outside the image comes back in.")
        .value("repeat", WrapMode::repeat)
        .value("mirror", WrapMode::mirror)
        .value("clamp", WrapMode::clamp);
    nb::class_<RenderTexture> texture(m, "Texture", "A diffuse reflectance texture (render/texture.hpp).");
    texture.def(nb::init<>())
        .def_rw("type", &RenderTexture::type)
        .def_rw("bilinear", &RenderTexture::bilinear, "a bitmap's filter: bilinear (true) or the nearest texel")
        .def_rw("wrap", &RenderTexture::wrap)
        .def_prop_rw(
            "to_uv", [](const RenderTexture &t) { return std::array<double, 6>{t.to_uv[0], t.to_uv[1], t.to_uv[2], t.to_uv[3], t.to_uv[4], t.to_uv[5]}; },
            [](RenderTexture &t, const std::array<double, 6> &a) { std::copy(a.begin(), a.end(), t.to_uv); },
            "the two rows of the affine map applied to (u, v, 1) before the lookup")
        .def(
            "set_bitmap",
            [](RenderTexture &t, const InArray &texels) {
                if (texels.ndim() != 3 || texels.shape(2) != 3 || texels.shape(0) < 1 || texels.shape(1) < 1 ||
                    texels.shape(0) > (1u << 16) || texels.shape(1) > (1u << 16))
                    throw std::invalid_argument("texels: expected (height, width, 3) with sides in 1..65536");
                t.height = static_cast<int>(texels.shape(0));
                t.width = static_cast<int>(texels.shape(1));
                t.texels.assign(texels.data(), texels.data() + texels.size());
            },
            nb::arg("texels"), "Makes it a bitmap of these (height, width, 3) linear RGB texels, row 0 at v = 0.")
        .def_ro("width", &RenderTexture::width)
        .def_ro("height", &RenderTexture::height)
        .def(
            "eval",
            [](const RenderTexture &t, const InArray &uv) {
                if (uv.ndim() != 2 || uv.shape(1) != 2) throw std::invalid_argument("uv: expected (N, 2)");
                if (t.type == TextureType::bitmap && t.texels.size() != 3 * static_cast<std::size_t>(t.width) * static_cast<std::size_t>(t.height))
                    throw std::invalid_argument("texture: a bitmap without its texels");
                const std::size_t n = uv.shape(0);
                std::vector<double> out(3 * n);
                for (std::size_t i = 0; i < n; ++i) t.eval(uv.data()[2 * i], uv.data()[2 * i + 1], out.data() + 3 * i);
                return to_numpy(std::move(out), {n, 3});
            },
            nb::arg("uv"), "The texture's values (N, 3) at texture coordinates uv (N, 2).");
    rgb_field(texture, "color0", &RenderTexture::color0, "a checkerboard's first colour");
    rgb_field(texture, "color1", &RenderTexture::color1, "a checkerboard's second colour");
    nb::class_<RenderEnvironment> env(m, "Environment", "Light from infinity: constant and an envmap (render/environment.hpp).");
    env.def(nb::init<>())
        .def_rw("radiance", &RenderEnvironment::radiance, "a constant emitter's radiance")
        .def_rw("scale", &RenderEnvironment::scale, "the envmap's scale")
        .def_prop_rw(
            "to_local", [](const RenderEnvironment &e) { std::array<double, 9> a; std::copy(e.to_local, e.to_local + 9, a.begin()); return a; },
            [](RenderEnvironment &e, const std::array<double, 9> &a) { std::copy(a.begin(), a.end(), e.to_local); },
            "world directions into the envmap's frame (row-major 3 x 3)")
        .def(
            "set_map",
            [](RenderEnvironment &e, const InArray &texels) {
                if (texels.ndim() != 3 || texels.shape(2) != 3 || texels.shape(0) < 2 || texels.shape(1) < 3 ||
                    texels.shape(0) > (1u << 16) || texels.shape(1) > (1u << 16) + 2)
                    throw std::invalid_argument("texels: expected (height >= 2, width + 2 >= 3, 3), Mitsuba's padded map");
                e.height = static_cast<int>(texels.shape(0));
                e.width = static_cast<int>(texels.shape(1)) - 2;
                e.texels.assign(texels.data(), texels.data() + texels.size());
            },
            nb::arg("texels"), "Makes it an envmap of Mitsuba's padded texels (height, width + 2, 3).")
        .def(
            "eval",
            [](const RenderEnvironment &e, const InArray &d) {
                if (d.ndim() != 2 || d.shape(1) != 3) throw std::invalid_argument("d: expected (N, 3)");
                const std::size_t n = d.shape(0);
                std::vector<double> out(3 * n);
                for (std::size_t i = 0; i < n; ++i) {
                    const double *p = d.data() + 3 * i;
                    e.eval(Vec3{p[0], p[1], p[2]}, out.data() + 3 * i);
                }
                return to_numpy(std::move(out), {n, 3});
            },
            nb::arg("d"), "The radiance (N, 3) arriving from directions d (N, 3).");
    nb::class_<RenderPointLight> point(m, "PointLight", "A point light (render/scene.hpp).");
    point.def(nb::init<>())
        .def_rw("intensity", &RenderPointLight::intensity, "radiant intensity, W / sr per channel")
        .def_rw("spot", &RenderPointLight::spot, "a spot light: intensity falling off away from its axis")
        .def_rw("cutoff", &RenderPointLight::cutoff, "a spot's cutoff angle, radians: no light beyond it")
        .def_rw("beam_width", &RenderPointLight::beam_width, "a spot's angle of full intensity, radians")
        .def(
            "falloff", [](const RenderPointLight &l, const std::array<double, 3> &d) { return l.falloff(Vec3{d[0], d[1], d[2]}); },
            nb::arg("d"), "the fraction of the intensity sent along d");
    vec3_field(point, "position", &RenderPointLight::position, "where the light is");
    vec3_field(point, "axis", &RenderPointLight::axis, "a spot's direction (unit)");
    nb::enum_<AreaShape>(m, "AreaShape", "An area light's shape.")
        .value("sphere", AreaShape::sphere)
        .value("parallelogram", AreaShape::parallelogram);
    nb::class_<RenderAreaLight> area(m, "AreaLight",
                                     "An area light of uniform radiance emitting from one side: a sphere (outwards) or "
                                     "a parallelogram center + s u + t v, s, t in [-1, 1] (along u x v).");
    area.def(nb::init<>())
        .def_rw("shape", &RenderAreaLight::shape)
        .def_rw("radius", &RenderAreaLight::radius)
        .def_rw("radiance", &RenderAreaLight::radiance, "W / m^2 / sr per channel");
    vec3_field(area, "center", &RenderAreaLight::center, "the sphere's or parallelogram's centre");
    vec3_field(area, "u", &RenderAreaLight::u, "the parallelogram's first half-edge");
    vec3_field(area, "v", &RenderAreaLight::v, "the parallelogram's second half-edge");
    nb::class_<RenderCamera> camera(m, "Camera", "A pinhole camera (render/scene.hpp).");
    camera.def(nb::init<>())
        .def_rw("fov", &RenderCamera::fov, "horizontal field of view, degrees")
        .def_rw("width", &RenderCamera::width)
        .def_rw("height", &RenderCamera::height)
        .def_rw("mirror", &RenderCamera::mirror, "the film's x runs against forward x up (a mirroring camera transform)");
    vec3_field(camera, "origin", &RenderCamera::origin, "the pinhole");
    vec3_field(camera, "forward", &RenderCamera::forward, "the viewing direction (any length)");
    vec3_field(camera, "up", &RenderCamera::up, "the up direction (any length, not along forward)");
    // The render config as structs with fields (render_config.hpp, beams.hpp, splat.hpp); the
    // solver's is specpoly._core.solver.SolverConfig. render_region checks every field.
    nb::enum_<Pruning>(m, "Pruning", "How a shading point finds its candidate triangles and pairs (the same image).")
        .value("exhaustive", Pruning::exhaustive)
        .value("hierarchy", Pruning::hierarchy)
        .value("beams", Pruning::beams);
    nb::class_<BeamConfig>(m, "BeamConfig", "The light-side beams' refinement (render/beams.hpp).")
        .def(nb::init<>())
        .def_rw("target_half", &BeamConfig::target_half, "widest direction cone of a beam, radians (0.02)")
        .def_rw("max_depth", &BeamConfig::max_depth, "deepest refinement, 4^-max_depth of a triangle (6)")
        .def_rw("max_pieces", &BeamConfig::max_pieces, "pieces per triangle or pair (1024)")
        .def_rw("light_grid", &BeamConfig::light_grid, "an area light's beams per cell of a grid x grid grid (0: automatic)")
        .def_rw("max_memory_mb", &BeamConfig::max_memory_mb,
                "most MiB the beams of a render may hold; coarser beams beyond, then an error (0: half the "
                "machine's memory)");
    nb::class_<SplatConfig>(m, "SplatConfig", "Light-side pixel integration of focused caustics (render/splat.hpp).")
        .def(nb::init<>())
        .def_rw("samples", &SplatConfig::samples, "light-side samples per chain and point light (0: off)")
        .def_rw("min_count", &SplatConfig::min_count, "samples a pixel needs to take the splat (16)")
        .def_rw("light_points", &SplatConfig::light_points, "an area light's quadrature points (64)");
    nb::enum_<CausticMethod>(m, "CausticMethod", "How a diffuse point's chains are estimated (render/manifold_config.hpp).")
        .value("solver", CausticMethod::solver)
        .value("path_tracing", CausticMethod::path_tracing)
        .value("mnee", CausticMethod::mnee)
        .value("sms", CausticMethod::sms)
        .value("sms_biased", CausticMethod::sms_biased);
    nb::enum_<WalkConstraint>(m, "WalkConstraint", "The constraints of a manifold walk (render/manifold_walk.hpp).")
        .value("half_vector", WalkConstraint::half_vector)
        .value("angle_difference", WalkConstraint::angle_difference);
    nb::class_<WalkParams>(m, "WalkParams", "One manifold walk's parameters (render/manifold_config.hpp).")
        .def(nb::init<>())
        .def_rw("constraint", &WalkParams::constraint)
        .def_rw("iterations", &WalkParams::iterations, "steps tried, failed ones included")
        .def_rw("threshold", &WalkParams::threshold, "converged when every constraint is below this")
        .def_rw("step", &WalkParams::step, "the first step's beta")
        .def_rw("min_step", &WalkParams::min_step, "a walk whose beta falls below this fails");
    nb::class_<ManifoldConfig>(m, "ManifoldConfig", "The MNEE and SMS baselines (render/manifold_config.hpp).")
        .def(nb::init<>())
        .def_rw("mnee", &ManifoldConfig::mnee, "MNEE's walk (half-vector, 64 iterations, threshold 1e-3, step 0.1)")
        .def_rw("sms", &ManifoldConfig::sms, "SMS's walk (angle difference, 20 iterations, threshold 1e-5, step 1)")
        .def_rw("uniqueness", &ManifoldConfig::uniqueness, "SMS: solutions closer than this x the scene's size are one (1e-4)")
        .def_rw("max_trials", &ManifoldConfig::max_trials, "unbiased SMS: Bernoulli trials per solution at most (1000)")
        .def_rw("biased_seeds", &ManifoldConfig::biased_seeds, "biased SMS: seeds per point, chain and emitter (16)");
    nb::class_<RenderConfig>(m, "RenderConfig", "What a render is asked to do (render/render_config.hpp).")
        .def(nb::init<>())
        .def_rw("spp", &RenderConfig::spp, "samples per pixel (1: the pixel centre)")
        .def_rw("light_samples", &RenderConfig::light_samples, "points on each area light per pixel sample")
        .def_rw("max_delta", &RenderConfig::max_delta, "camera-side delta bounces before a diffuse point (4)")
        .def_rw("chains", &RenderConfig::chains, "the chains gathered at diffuse points, letters from the receiver")
        .def_rw("glint_chains", &RenderConfig::glint_chains,
                "the chains from the camera's centre to point lights (R, RR; Renderer.find_glints)")
        .def_rw("pruning", &RenderConfig::pruning)
        .def_rw("closed_bodies", &RenderConfig::closed_bodies,
                "skip candidates through which a path would cross a closed dielectric body's surface (occluded paths)")
        .def_rw("cull_one_sided", &RenderConfig::cull_one_sided,
                "skip candidates with the receiver or light behind every shading normal of a one-sided conductor vertex "
                "(tests: False solves them; the same image)")
        .def_rw("beams", &RenderConfig::beams)
        .def_rw("splat", &RenderConfig::splat)
        .def_rw("seed", &RenderConfig::seed)
        .def_rw("jitter", &RenderConfig::jitter, "pixel positions jittered even at spp 1")
        .def_rw("caustics", &RenderConfig::caustics, "the solver, or a sampling baseline")
        .def_rw("manifold", &RenderConfig::manifold)
        .def_rw("solver", &RenderConfig::solver);
    nb::class_<Renderer>(m, "Renderer", "The caustics renderer (render/renderer.hpp); built by specpoly.render.")
        .def(
            "__init__",
            [](Renderer *self, const InArray &positions, const InArray &normals, const IndexArray &faces,
               const IndexArray &face_material, const std::vector<RenderMaterial> &materials,
               const std::vector<RenderPointLight> &point_lights, const std::vector<RenderAreaLight> &area_lights,
               const RenderCamera &camera, const std::vector<RenderTexture> &textures, const InArray &face_uv,
               const RenderEnvironment &environment) {
                RenderScene sc;
                const size_t nv = positions.size() / 3, nf = faces.size() / 3;
                if (positions.size() != 3 * nv || normals.size() != positions.size() || faces.size() != 3 * nf ||
                    face_material.size() != nf)
                    throw std::invalid_argument("positions, normals, faces, face_material: expected (V, 3), (V, 3), (F, 3), (F,)");
                for (size_t i = 0; i < nv; ++i) {
                    const double *p = positions.data() + 3 * i, *n = normals.data() + 3 * i;
                    sc.positions.push_back({p[0], p[1], p[2]});
                    sc.normals.push_back({n[0], n[1], n[2]});
                }
                for (size_t f = 0; f < nf; ++f) {
                    const std::int64_t *t = faces.data() + 3 * f;
                    for (int k = 0; k < 3; ++k)
                        if (t[k] < 0 || t[k] >= static_cast<std::int64_t>(nv)) throw std::invalid_argument("faces: index out of range");
                    sc.faces.push_back({t[0], t[1], t[2]});
                    sc.face_material.push_back(static_cast<int>(face_material.data()[f]));
                }
                sc.materials = materials;
                sc.textures = textures;
                if (face_uv.size() != 0) {
                    if (face_uv.size() != 6 * nf) throw std::invalid_argument("face_uv: expected (F, 6) or empty");
                    for (size_t f = 0; f < nf; ++f) {
                        std::array<double, 6> c;
                        std::copy(face_uv.data() + 6 * f, face_uv.data() + 6 * f + 6, c.begin());
                        sc.face_uv.push_back(c);
                    }
                }
                sc.point_lights = point_lights;
                sc.environment = environment;
                sc.area_lights = area_lights;
                sc.camera = camera;
                new (self) Renderer(std::move(sc));
            },
            nb::arg("positions"), nb::arg("normals"), nb::arg("faces"), nb::arg("face_material"), nb::arg("materials"),
            nb::arg("point_lights"), nb::arg("area_lights"), nb::arg("camera"), nb::arg("textures"), nb::arg("face_uv"),
            nb::arg("environment"))
        .def(
            "render_region",
            [](const Renderer &r, int x0, int y0, int x1, int y1, const RenderConfig &cfg, int threads) {
                const std::vector<std::string> &chains = cfg.chains;
                RenderStats st;
                std::vector<double> img;
                std::vector<std::uint8_t> rows_done;
                std::atomic<bool> cancel{false};
                // Ctrl-C stops the render within one pixel sample; the finished rows are
                // returned, with stats["interrupted"] set (Python decides what follows). Another
                // signal handler's exception propagates.
                std::optional<nb::python_error> signal_error = run_answering_signals(
                    [&] { img = r.render_region(x0, y0, x1, y1, cfg, threads, &st, &cancel, &rows_done); }, cancel);
                const bool interrupted = signal_error && signal_error->matches(PyExc_KeyboardInterrupt);
                if (signal_error && !interrupted) throw std::move(*signal_error);
                nb::dict stats;
                stats["camera_rays"] = st.camera_rays;
                stats["shading_points"] = st.shading_points;
                stats["candidates"] = st.candidates;
                stats["body_occluded"] = st.body_occluded;
                stats["behind_one_sided"] = st.behind_one_sided;
                stats["paths"] = st.paths;
                stats["shadow_rays"] = st.shadow_rays;
                stats["nodes"] = st.nodes;
                nb::dict per_chain;
                for (size_t i = 0; i < chains.size(); ++i) per_chain[chains[i].c_str()] = st.chain_paths[i];
                stats["chain_paths"] = per_chain;
                stats["total_seconds"] = st.total_seconds;
                stats["prune_seconds"] = st.prune_seconds;
                stats["solve_seconds"] = st.solve_seconds;
                stats["ray_seconds"] = st.ray_seconds;
                stats["shading_seconds"] = st.shading_seconds();
                nb::list solve_times;  // queries per [2^b, 2^(b+1)) ns
                for (std::uint64_t n : st.solve_times.count) solve_times.append(n);
                stats["solve_times"] = solve_times;
                stats["beams"] = st.beams;
                stats["beam_candidates"] = st.beam_candidates;
                stats["beam_unbounded"] = st.beam_unbounded;
                stats["beam_budget_hits"] = st.beam_budget_hits;
                stats["beam_memory_mb"] = static_cast<double>(st.beam_memory) / 1048576.0;
                stats["beam_coarsened"] = st.beam_coarsened;
                stats["beam_seconds"] = st.beam_seconds;
                stats["splat_samples"] = st.splat_samples;
                stats["splat_pixels"] = st.splat_pixels;
                stats["splat_seconds"] = st.splat_seconds;
                stats["solver_truncated"] = st.solver.truncated;
                stats["solver_pieces"] = st.solver.pieces;
                stats["solver_dropped"] = st.solver.dropped;
                stats["walks"] = st.walks;
                stats["walks_converged"] = st.walks_converged;
                stats["sms_trials"] = st.sms_trials;
                stats["sms_capped"] = st.sms_capped;
                stats["interrupted"] = interrupted;
                // the region as render_region clamped it to the film
                const size_t h = rows_done.size(), w = h ? img.size() / (3 * h) : 0;
                bool *row_flags = new bool[h];
                for (size_t i = 0; i < h; ++i) row_flags[i] = rows_done[i] != 0;
                nb::capsule owner(row_flags, [](void *p) noexcept { delete[] static_cast<bool *>(p); });
                return nb::make_tuple(to_numpy(std::move(img), {h, w, 3}), stats,
                                      nb::ndarray<nb::numpy, bool>(row_flags, {h}, owner));
            },
            nb::arg("x0"), nb::arg("y0"), nb::arg("x1"), nb::arg("y1"), nb::arg("config"), nb::arg("threads"),
            "Renders pixels [x0, x1) x [y0, y1) (clamped to the film): (image (h, w, 3), stats, rows_done (h,) "
            "bool). A KeyboardInterrupt (Ctrl-C) during the render stops it within one pixel sample and is not "
            "raised: stats['interrupted'] is True, the rows flagged in rows_done are complete, the others may "
            "be partial (unfinished pixels 0). Another exception from a signal handler is raised once the "
            "render has stopped.")
        .def(
        "walk",
        [](const Renderer &r, const std::string &chain, const std::array<double, 3> &x, const std::array<double, 3> &y,
           const std::vector<std::int64_t> &faces, const std::vector<std::array<double, 2>> &uv, const WalkParams &p,
           const RenderConfig &cfg) {
            if (chain.empty() || chain.size() > static_cast<std::size_t>(kMaxRenderVertices) || faces.size() != chain.size() ||
                uv.size() != chain.size())
                throw std::invalid_argument("walk: chain of 1 or 2 letters, with one seed face and (u, v) per letter");
            WalkVertex vs[kMaxRenderVertices];
            for (std::size_t i = 0; i < chain.size(); ++i) vs[i] = {faces[i], uv[i][0], uv[i][1]};
            WalkPath out;
            const bool ok = r.walk(chain, {x[0], x[1], x[2]}, {y[0], y[1], y[2]}, p, cfg, vs, out);
            nb::list fs, xs, end;
            for (std::size_t i = 0; i < chain.size(); ++i) {
                fs.append(out.faces[i]);
                xs.append(nb::make_tuple(out.x[i].x, out.x[i].y, out.x[i].z));
                end.append(nb::make_tuple(vs[i].face, vs[i].u, vs[i].v));
            }
            return nb::make_tuple(ok, fs, xs, end);
        },
        nb::arg("chain"), nb::arg("x"), nb::arg("y"), nb::arg("faces"), nb::arg("uv"), nb::arg("params"), nb::arg("config"),
        "One manifold walk of `chain` (letters from x) from seed faces and barycentrics towards a specular path from "
        "x to y (render/manifold_walk.hpp): (converged, faces, vertices, where the walk ended as (face, u, v) per "
        "vertex).")
        .def(
            "closed_bodies", [](const Renderer &r) { return to_numpy(std::vector<int>(r.bodies().body), {r.bodies().body.size()}); },
            "Per face: its closed dielectric body (render/closed_bodies.hpp), or -1.")
        .def(
            "body_media",
            [](const Renderer &r, const InArray &points) {
                const size_t n = points.size() / 3, nb_ = static_cast<size_t>(r.bodies().count());
                if (points.size() != 3 * n) throw std::invalid_argument("points: expected shape (N, 3)");
                for (size_t i = 0; i < points.size(); ++i)
                    if (!std::isfinite(points.data()[i])) throw std::invalid_argument("points: must be finite");
                std::vector<std::int8_t> out(n * nb_);
                std::vector<Medium> m(nb_);
                for (size_t i = 0; i < n; ++i) {
                    const double *p = points.data() + 3 * i;
                    body_media(r.bodies(), r.scene(), r.bvh(), r.scale(), {p[0], p[1], p[2]}, m.data());
                    for (size_t b = 0; b < nb_; ++b) out[i * nb_ + b] = static_cast<std::int8_t>(m[b]);
                }
                return to_numpy(std::move(out), {n, nb_});
            },
            nb::arg("points"), "Per point and body: 1 inside, 0 outside, -1 unknown (render/closed_bodies.hpp).")
        .def(
            "find_glints",
            [](const Renderer &r, const RenderConfig &cfg, int threads) {
                GlintTable t;
                std::atomic<bool> cancel{false};
                std::optional<nb::python_error> signal_error =
                    run_answering_signals([&] { t = r.find_glints(cfg, threads, &cancel); }, cancel);
                const bool interrupted = signal_error && signal_error->matches(PyExc_KeyboardInterrupt);
                if (signal_error && !interrupted) throw std::move(*signal_error);
                const RenderCamera &cam = r.camera();
                // the film: each glint added to the pixel its direction crosses (box filter), in
                // the table's order
                Film film(0, 0, cam.width, cam.height);
                const size_t n = t.glints.size();
                std::vector<double> pos(2 * n), value(3 * n), x(6 * n);
                std::vector<std::int64_t> faces(2 * n), light(n), chain(n);
                for (size_t i = 0; i < n; ++i) {
                    const Glint &g = t.glints[i];
                    film.add(static_cast<int>(g.px), static_cast<int>(g.py), g.value);
                    pos[2 * i] = g.px;
                    pos[2 * i + 1] = g.py;
                    for (int k = 0; k < 3; ++k) value[3 * i + static_cast<size_t>(k)] = g.value[k];
                    for (int k = 0; k < 2; ++k) {
                        faces[2 * i + static_cast<size_t>(k)] = g.faces[k];
                        const Vec3 &v = g.x[k];
                        x[6 * i + 3 * static_cast<size_t>(k)] = v.x;
                        x[6 * i + 3 * static_cast<size_t>(k) + 1] = v.y;
                        x[6 * i + 3 * static_cast<size_t>(k) + 2] = v.z;
                    }
                    light[i] = g.light;
                    chain[i] = g.chain;
                }
                nb::dict glints;
                glints["position"] = to_numpy(std::move(pos), {n, 2});
                glints["value"] = to_numpy(std::move(value), {n, 3});
                glints["faces"] = to_numpy(std::move(faces), {n, 2});
                glints["vertices"] = to_numpy(std::move(x), {n, 2, 3});
                glints["light"] = to_numpy(std::move(light), {n});
                glints["chain"] = to_numpy(std::move(chain), {n});
                nb::dict stats;
                stats["candidates"] = t.stats.candidates;
                stats["behind_one_sided"] = t.stats.behind_one_sided;
                stats["paths"] = t.stats.paths;
                stats["outside"] = t.stats.outside;
                stats["nodes"] = t.stats.nodes;
                stats["shadow_rays"] = t.stats.shadow_rays;
                stats["seconds"] = t.stats.seconds;
                stats["prune_seconds"] = t.stats.prune_seconds;
                stats["solve_seconds"] = t.stats.solve_seconds;
                stats["ray_seconds"] = t.stats.ray_seconds;
                stats["solver_truncated"] = t.stats.solver.truncated;
                stats["solver_pieces"] = t.stats.solver.pieces;
                stats["solver_dropped"] = t.stats.solver.dropped;
                stats["interrupted"] = interrupted || !t.complete;
                const size_t h = static_cast<size_t>(cam.height), w = static_cast<size_t>(cam.width);
                return nb::make_tuple(to_numpy(std::move(film).take(), {h, w, 3}), glints, stats);
            },
            nb::arg("config"), nb::arg("threads"),
            "Every glint of config.glint_chains (render/glints.hpp): (image (h, w, 3) of what they add to the "
            "pixels, the glints as arrays (position (n, 2) on the film, value (n, 3), faces (n, 2) and vertices "
            "(n, 2, 3) counted from the camera, -1 and 0 for a one-vertex chain's second, light (n,), chain (n,) "
            "into glint_chains), stats). A KeyboardInterrupt stops the search and is not raised: "
            "stats['interrupted'] is True and the image and glints are empty.");
    m.def("fresnel_dielectric", &fresnel_dielectric, nb::arg("cos_i"), nb::arg("eta_i"), nb::arg("eta_t"));
    m.def("fresnel_conductor", &fresnel_conductor, nb::arg("cos_i"), nb::arg("eta"), nb::arg("k"));
}

}  // namespace specpoly::bindings
