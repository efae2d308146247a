#include "specpoly/render/render_context.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "specpoly/render/ray_offsets.hpp"
#include "specpoly/render/timer.hpp"

namespace specpoly {

bool RenderContext::one_plane(std::int64_t a, std::int64_t b) const {
    const Triangle ta = triangle(a), tb = triangle(b);
    return specpoly::one_plane(ta.p, tb.p);
}

bool RenderContext::visible(const Vec3 &a, const Vec3 &b, RenderStats &st) const {
    ++st.shadow_rays;
    const Vec3 d = b - a;
    const double eps = segment_offset(scale, d);
    if (eps >= 0.5) return true;
    const ScopedTimer timer(st.ray_seconds);
    return bvh.intersect(a, d, eps, 1.0 - eps, true).face < 0;
}

bool RenderContext::escapes(const Vec3 &a, const Vec3 &d, RenderStats &st) const {
    ++st.shadow_rays;
    const ScopedTimer timer(st.ray_seconds);
    return bvh.intersect(a, d, ray_t_min(scale, d), std::numeric_limits<double>::infinity(), true).face < 0;
}

const RenderAreaLight *RenderContext::trace(const Vec3 &o, const Vec3 &d, Hit &h, RenderStats &st) const {
    const double t_min = ray_t_min(scale, d);
    {
        const ScopedTimer timer(st.ray_seconds);
        h = bvh.intersect(o, d, t_min, std::numeric_limits<double>::infinity());
    }
    double t_light = h.face >= 0 ? h.t : std::numeric_limits<double>::infinity();
    const RenderAreaLight *seen = nullptr;
    for (const RenderAreaLight &al : scene.area_lights) {
        const double t = al.intersect(o, d, t_min, t_light);
        if (t >= 0.0) {
            t_light = t;
            seen = &al;
        }
    }
    return seen;
}

}  // namespace specpoly
