// Chain gathering: every specular path of one chain from one emitter to a diffuse shading point,
// and its irradiance there (METHOD.md section 5: E = I T / |dA/domega|).
//
// Candidates are the faces (one vertex) or ordered face pairs (two) of matching materials that
// the render's pruning keeps: the light-side beams that hold the point (render/beams.hpp), the
// specular hierarchy's node tests (render/hierarchy.hpp), or every tuple (RenderConfig::pruning);
// all give the same paths, solved in face order so that their sum rounds alike. A path counts
// when it arrives from the point's lit side, every segment is unoccluded, it leaves an area
// light on its emitting side, and the chain traced forwards from the light lands at the point.
#pragma once

#include <cstddef>

#include "specpoly/render/receiver_bsdf.hpp"
#include "specpoly/render/render_context.hpp"

namespace specpoly {

// Adds the irradiance at x (geometric normal ng, facing the viewer) of every path of chain
// ctx.chains[ci] from em to e (per channel), each weighted by a glossy receiver's BSDF
// (ReceiverBsdf::weight, for the path's incident direction) where `glossy` is given; counts
// candidates, paths and rays in st.
void gather_chain(const RenderContext &ctx, std::size_t ci, const Emitter &em, const Vec3 &x, const Vec3 &ng,
                  const ReceiverBsdf *glossy, RenderStats &st, double e[3]);

}  // namespace specpoly
