// Closed dielectric bodies, and which of their sides a point lies on.
//
// A dielectric surface that is closed (every edge shared by exactly two of its faces, wound
// against each other) and whose faces' oriented normals (METHOD.md section 2: the geometric
// normal turned to agree with the vertex normals) agree with that winding and point out of the
// volume it bounds is a *body*: its inside has the index eta, its outside 1, and a segment can go
// from one to the other only through the surface. So a path that arrives at a vertex on a body
// from the side whose medium is not the medium of the point it comes from (the shading point,
// the light, or its previous vertex, on the same body) must cross the surface somewhere else on
// the way: it is occluded, whatever the solver finds for it. The solver's side rule is local to
// each vertex (it must be: a triangle does not know its mesh) and admits such paths; the
// renderer then solves them and drops them at the visibility test, or, where the other crossing
// lies within its ray offset of a vertex (grazing paths beside an edge), keeps light Mitsuba
// would not. Measured on Spot as glass (R,TT, point light, 8x8 pixels): 99% of the solving time
// of the queries slower than 0.5 ms was spent on such candidates (the shading point or the light
// behind its triangle's plane), most of them grazing paths that used the solver's whole budget.
//
// Bodies are taken not to intersect themselves or one another (where they do, their inside is
// not one medium and a path's sides say nothing of its occlusion); this is not verified.
#pragma once

#include <cstdint>
#include <vector>

#include "specpoly/geometry/bvh.hpp"
#include "specpoly/math/vec3.hpp"
#include "specpoly/render/chain_spec.hpp"
#include "specpoly/render/scene.hpp"

namespace specpoly {

// A point's medium with respect to one body.
enum class Medium : std::int8_t { unknown = -1, outside = 0, inside = 1 };

struct ClosedBodies {
    std::vector<int> body;   // per scene face: its body, or -1 (not a dielectric, or not closed)
    std::vector<Box> boxes;  // per body: its bounding box
    [[nodiscard]] int count() const { return static_cast<int>(boxes.size()); }
    [[nodiscard]] int of(std::int64_t face) const { return body[static_cast<std::size_t>(face)]; }
};

// The bodies of a scene: its dielectric faces grouped into surfaces by shared edges (corners
// welded where their positions are equal), each kept when it is closed, consistently oriented,
// of one material, and encloses a positive volume on the back of its oriented normals.
[[nodiscard]] ClosedBodies find_closed_bodies(const RenderScene &s);

// out[i] = the medium of body i at p, for every body (out holds bodies.count()): outside when p
// lies outside its box, else by the signed count of the surface's crossings along rays from p
// (on fixed directions, until two that meet no edge and graze no face agree), unknown where p lies
// within 1e-9 of the scene's scale of the surface, or every ray is ambiguous. Never throws;
// allocates only the first time a thread needs more bodies than before.
void body_media(const ClosedBodies &bodies, const RenderScene &s, const Bvh &bvh, double scale, const Vec3 &p, Medium *out);

// The media of every point of box b (a light's cell): those of its centre where b lies outside
// a body's box, else unknown (a point light's box is its point: body_media).
void box_media(const ClosedBodies &bodies, const RenderScene &s, const Bvh &bvh, double scale, const Box &b, Medium *out);

// The side of face f's plane that p lies on: +1 along its oriented normal, -1 against it, 0
// within rounding of the plane.
[[nodiscard]] int face_side(const RenderScene &s, std::int64_t f, const Vec3 &p);

// Whether a path of `chain` through faces fs (counted from x, one per vertex) between x and the
// light point L, whose media are mx and mL, may be unoccluded as far as the bodies tell: at the
// first and last vertex the path arrives from the side of the endpoint's medium, and between two
// vertices on one body it leaves the first into the medium it arrives at the second from.
[[nodiscard]] bool bodies_allow(const RenderScene &s, const ClosedBodies &bodies, const ChainSpec &chain,
                                const std::int64_t *fs, const Vec3 &x, const Medium *mx, const Vec3 &L, const Medium *mL);

}  // namespace specpoly
