// The emitters that light a shading point in one pixel sample.
#pragma once

#include <cstdint>
#include <vector>

#include "specpoly/render/render_context.hpp"

namespace specpoly {

// Every point light, then cfg.light_samples points of each area light (in the scene's order),
// into out (cleared first). An area light's points are a rank-1 lattice shifted by one random
// offset per pixel sample (key) and light: the same for every shading point of the sample.
void sample_emitters(const RenderContext &ctx, std::uint64_t key, std::vector<Emitter> &out);

}  // namespace specpoly
