// What an integrator sees of one render: the scene and its BVH (visibility), the specular faces
// by vertex type with their hierarchies and the dielectrics' index (chain gathering), the
// render's light-side beams and parsed chains, and the emitters a shading point lights with.
// Plain views over what the Renderer owns and caches; built by render_region before its threads
// start and read-only while they run.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "specpoly/geometry/bvh.hpp"
#include "specpoly/geometry/triangle.hpp"
#include "specpoly/math/vec3.hpp"
#include "specpoly/render/beams.hpp"
#include "specpoly/render/chain_spec.hpp"
#include "specpoly/render/closed_bodies.hpp"
#include "specpoly/render/hierarchy.hpp"
#include "specpoly/render/render_config.hpp"
#include "specpoly/render/scene.hpp"

namespace specpoly {

// An emitter as a shading point sees it: a point light, or a point y sampled on an area light
// with unit normal n, whose radiant intensity towards direction w is I max(0, n . w)
// (I = radiance x area / samples: the estimator of METHOD.md section 5's E with density
// 1 / area).
struct Emitter {
    Vec3 y, n;
    double I[3];
    bool oriented;
    int light;     // point lights 0.., then area lights
    int cell = 0;  // an area light's sample: its cell of the light's beam grid
    const RenderPointLight *point = nullptr;  // a point light's profile (spots), or none
    // The fraction of I the emitter sends along d (away from it): a spot's falloff, else 1.
    [[nodiscard]] double falloff(const Vec3 &d) const { return point ? point->falloff(d) : 1.0; }
};

// The light-side beams of one render: per chain (in RenderConfig::chains order), per light.
// A light's beams are one set for a point light, and one per cell of a grid x grid grid over
// an area light's sample parameters (row-major in (s1, s2)).
struct BeamTable {
    std::vector<std::vector<const LightBeams *>> beams;  // per chain and light: the cells
    std::vector<std::shared_ptr<const LightBeams>> held;  // the tables `beams` points into, kept alive
    std::vector<int> grid;                                // per light
    std::size_t lights = 0;
    bool cancelled = false;  // the build was cancelled: nothing may be rendered
    [[nodiscard]] const LightBeams *at(std::size_t chain, int light, int cell) const {
        if (beams.empty()) return nullptr;
        const auto &cells = beams[chain * lights + static_cast<std::size_t>(light)];
        return cells.empty() ? nullptr : cells[static_cast<std::size_t>(cell)];
    }
    // the cell of sample parameters (s1, s2) in [0, 1)^2 of `light`
    [[nodiscard]] int cell(int light, double s1, double s2) const {
        if (grid.empty()) return 0;
        const int g = grid[static_cast<std::size_t>(light)];
        const int i = std::min(g - 1, static_cast<int>(s1 * g)), j = std::min(g - 1, static_cast<int>(s2 * g));
        return i * g + j;
    }
};

struct RenderContext {
    const RenderScene &scene;
    const Bvh &bvh;
    double scale;  // scene size, for ray offsets (ray_offsets.hpp)
    const RenderConfig &cfg;
    const std::vector<ChainSpec> &chains;  // cfg.chains, parsed
    const BeamTable &beams;
    // R vertices lie on conductors and dielectrics, T vertices on dielectrics
    const std::vector<std::int64_t> &reflective_faces, &dielectric_faces;
    const SpecularHierarchy &reflective_tree, &dielectric_tree;  // built when cfg.pruning is hierarchy
    double dielectric_eta;  // the dielectrics' one index, or 0 when they differ
    // cumulative areas of reflective_faces and dielectric_faces (seeds of specular manifold sampling)
    const std::vector<double> &reflective_area_cdf, &dielectric_area_cdf;
    const ClosedBodies &bodies;  // the closed dielectric bodies (closed_bodies.hpp)

    [[nodiscard]] std::size_t lights() const { return scene.point_lights.size() + scene.area_lights.size(); }
    [[nodiscard]] const RenderMaterial &material(std::int64_t face) const {
        return scene.materials[static_cast<std::size_t>(scene.face_material[static_cast<std::size_t>(face)])];
    }
    // Face f as the solver takes it: corners, vertex normals, and a dielectric's index (1 else).
    [[nodiscard]] Triangle triangle(std::int64_t f) const {
        Triangle t;
        for (int j = 0; j < 3; ++j) {
            t.p[j] = scene.positions[static_cast<std::size_t>(scene.faces[static_cast<std::size_t>(f)][j])];
            t.n[j] = scene.normals[static_cast<std::size_t>(scene.faces[static_cast<std::size_t>(f)][j])];
        }
        const RenderMaterial &mm = material(f);
        t.eta = mm.type == MaterialType::dielectric ? mm.eta : 1.0;
        return t;
    }
    // Whether faces a and b lie in one plane to the precision of stored coordinates
    // (geometry/triangle.hpp, one_plane). A two-vertex path between them
    // would run inside that plane, where its sides are rounding noise: it carries no light, as
    // for exactly coplanar faces (the solver's side rule), and Mitsuba, whose rays leave a
    // surface by an offset of ~5e-6 of the scene's scale, never traces it. Meshes arrive in
    // single precision (Mitsuba's PLY, OBJ and serialized shapes), so the planar quads of a
    // modelling tool, split in two, are coplanar only to ~1e-8: a UV sphere of 960 faces as glass
    // had 10 such TT queries in a 24x24 film, each truncated after ~0.6 s of subdivision (70% of
    // its solving time) to return one grazing path. Two-vertex chains skip these pairs under
    // every pruning (and the light-side beams build none for them).
    [[nodiscard]] bool one_plane(std::int64_t a, std::int64_t b) const;
    [[nodiscard]] const std::vector<std::int64_t> &faces(VertexType t) const {
        return t == VertexType::reflect ? reflective_faces : dielectric_faces;
    }
    [[nodiscard]] const std::vector<double> &area_cdf(VertexType t) const {
        return t == VertexType::reflect ? reflective_area_cdf : dielectric_area_cdf;
    }
    [[nodiscard]] const SpecularHierarchy &tree(VertexType t) const {
        return t == VertexType::reflect ? reflective_tree : dielectric_tree;
    }
    // What the node tests know of a vertex: R, or T with the dielectrics' one index (0 when they
    // differ: no node test).
    [[nodiscard]] VertexLaw law(VertexType t) const {
        return t == VertexType::reflect ? VertexLaw{true, 1.0} : VertexLaw{false, dielectric_eta};
    }
    // Whether the segment a -> b is unoccluded (its ends offset by ray_offsets.hpp's rule);
    // counts a shadow ray and its time in st.
    [[nodiscard]] bool visible(const Vec3 &a, const Vec3 &b, RenderStats &st) const;
    // What the ray from o along d (any length, beyond its offset) meets first: the surface hit h
    // (face -1: none), or the area light returned when one lies in front of it (else nullptr).
    // Counts its time in st.
    [[nodiscard]] const RenderAreaLight *trace(const Vec3 &o, const Vec3 &d, Hit &h, RenderStats &st) const;
    // Whether the ray from a along d (any length) leaves the scene unoccluded; counts likewise.
    [[nodiscard]] bool escapes(const Vec3 &a, const Vec3 &d, RenderStats &st) const;
};

}  // namespace specpoly
