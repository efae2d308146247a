#include "specpoly/render/manifold_walk.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "specpoly/math/constants.hpp"
#include "specpoly/render/ray_offsets.hpp"
#include "specpoly/solver/chain.hpp"

namespace specpoly {

namespace {

// A vertex's geometry at barycentrics (u, v) of its face (extended beyond its edges): position,
// unit shading normal, the unit geometric normal oriented like the shading normals, and its
// dielectric's index (1 for a conductor).
struct VertexFrame {
    Vec3 p, n, g;
    double eta = 1.0;
};

VertexFrame frame_at(const RenderContext &ctx, const WalkVertex &w) {
    const Triangle t = ctx.triangle(w.face);
    VertexFrame f;
    const Vec3 e1 = t.p[1] - t.p[0], e2 = t.p[2] - t.p[0];
    f.p = t.p[0] + w.u * e1 + w.v * e2;
    f.n = normalize((1.0 - w.u - w.v) * t.n[0] + w.u * t.n[1] + w.v * t.n[2]);
    const Vec3 g = normalize(cross(e1, e2));
    f.g = dot(g, t.n[0] + t.n[1] + t.n[2]) >= 0.0 ? g : -g;
    f.eta = t.eta;
    return f;
}

// The shading frame's tangents: s along the projection of a fixed world axis (the one least
// aligned with n), so that they vary smoothly with n over a walk.
void tangents(const Vec3 &n, Vec3 &s, Vec3 &t) {
    const Vec3 a = std::fabs(n.x) < 0.6 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
    s = normalize(a - dot(a, n) * n);
    t = cross(n, s);
}

// Solves the n x n system A z = b (row-major A) by Gaussian elimination with partial pivoting;
// false when a pivot vanishes (or is NaN) relative to the matrix's largest entry.
bool solve_linear(int n, double *A, double *b) {
    double big = 0.0;
    for (int i = 0; i < n * n; ++i) big = std::max(big, std::fabs(A[i]));
    if (!(big > 0.0) || !std::isfinite(big)) return false;
    for (int c = 0; c < n; ++c) {
        int p = c;
        for (int r = c + 1; r < n; ++r)
            if (std::fabs(A[r * n + c]) > std::fabs(A[p * n + c])) p = r;
        if (!(std::fabs(A[p * n + c]) > 1e-14 * big)) return false;
        if (p != c) {
            for (int j = 0; j < n; ++j) std::swap(A[p * n + j], A[c * n + j]);
            std::swap(b[p], b[c]);
        }
        for (int r = c + 1; r < n; ++r) {
            const double f = A[r * n + c] / A[c * n + c];
            for (int j = c; j < n; ++j) A[r * n + j] -= f * A[c * n + j];
            b[r] -= f * b[c];
        }
    }
    for (int c = n - 1; c >= 0; --c) {
        double s = b[c];
        for (int j = c + 1; j < n; ++j) s -= A[c * n + j] * b[j];
        b[c] = s / A[c * n + c];
    }
    return true;
}

double norm2(const double *c, int n) {
    double s = 0.0;
    for (int i = 0; i < n; ++i) s += c[i] * c[i];
    return std::sqrt(s);
}

double max_abs(const double *c, int n) {
    double m = 0.0;
    for (int i = 0; i < n; ++i) m = std::max(m, std::fabs(c[i]));
    return m;
}

// Whether the constraints are all below the threshold (NaN: not).
bool converged(const double *c, int n, double threshold) {
    const double m = max_abs(c, n);
    return m == m && m < threshold;
}

double wrap_angle(double a) {
    while (a > kPi) a -= 2.0 * kPi;
    while (a < -kPi) a += 2.0 * kPi;
    return a;
}

// Central differences in barycentrics: small against a triangle (the walk's steps are of its
// size) and large against rounding (an error of ~1e-16 / 1e-7 = 1e-9 of the derivatives).
constexpr double kDiffStep = 1e-7;

}  // namespace

Vec3 walk_position(const RenderContext &ctx, const WalkVertex &w) { return frame_at(ctx, w).p; }

bool scatter_direction(const RenderContext &ctx, const WalkVertex &w, const Vec3 &d, bool reflect, Vec3 &out) {
    const VertexFrame f = frame_at(ctx, w);
    const double ci = -dot(d, f.n);
    const Vec3 nn = ci >= 0.0 ? f.n : -1.0 * f.n;  // towards the side d arrives from
    const double c = std::fabs(ci);
    if (reflect) {
        out = d + (2.0 * c) * nn;
        return true;
    }
    const bool outside = dot(d, f.g) < 0.0;
    const double r = outside ? 1.0 / f.eta : f.eta, k2 = 1.0 - r * r * (1.0 - c * c);
    if (!(k2 >= 0.0)) return false;
    out = r * d + (r * c - std::sqrt(k2)) * nn;
    return true;
}

bool walk_constraints(const RenderContext &ctx, const ChainSpec &chain, const Vec3 &x, const Vec3 &y, WalkConstraint kind,
                      const WalkVertex *vs, double *c) {
    const int k = chain.vertices;
    VertexFrame f[kMaxRenderVertices];
    for (int i = 0; i < k; ++i) f[i] = frame_at(ctx, vs[i]);
    for (int i = 0; i < k; ++i) {
        const Vec3 &prev = i == 0 ? x : f[i - 1].p, &next = i == k - 1 ? y : f[i + 1].p;
        const Vec3 dp = prev - f[i].p, dn = next - f[i].p;
        const double lp = norm(dp), ln = norm(dn);
        if (!(lp > 0.0 && ln > 0.0)) return false;
        const Vec3 wp = (1.0 / lp) * dp, wn = (1.0 / ln) * dn;
        const Vec3 &n = f[i].n;
        Vec3 s, t;
        tangents(n, s, t);
        if (kind == WalkConstraint::half_vector) {
            Vec3 h = wp + wn;
            if (!chain.reflect(i)) {
                const double ep = dot(dp, f[i].g) > 0.0 ? 1.0 : f[i].eta, en = dot(dn, f[i].g) > 0.0 ? 1.0 : f[i].eta;
                h = ep * wp + en * wn;
            }
            const double lh = norm(h);
            if (!(lh > 0.0)) return false;
            h = (1.0 / lh) * h;
            c[2 * i] = dot(h, s);
            c[2 * i + 1] = dot(h, t);
            continue;
        }
        // angle difference: the ideal scattering of the direction from the previous vertex
        const double ci = dot(wp, n);
        Vec3 ideal;
        if (chain.reflect(i)) {
            ideal = (2.0 * ci) * n - wp;
        } else {
            const double ep = dot(dp, f[i].g) > 0.0 ? 1.0 : f[i].eta, en = ep == 1.0 ? f[i].eta : 1.0;
            const Vec3 nn = ci >= 0.0 ? n : -1.0 * n;
            const double c0 = std::fabs(ci), r = ep / en, k2 = 1.0 - r * r * (1.0 - c0 * c0);
            if (!(k2 >= 0.0)) return false;  // total internal reflection
            ideal = (-r) * wp + (r * c0 - std::sqrt(k2)) * nn;
        }
        auto theta = [&](const Vec3 &w) { return std::acos(std::clamp(dot(w, n), -1.0, 1.0)); };
        auto phi = [&](const Vec3 &w) { return std::atan2(dot(w, t), dot(w, s)); };
        c[2 * i] = theta(wn) - theta(ideal);
        c[2 * i + 1] = wrap_angle(phi(wn) - phi(ideal));
    }
    for (int j = 0; j < 2 * k; ++j)
        if (!std::isfinite(c[j])) return false;
    return true;
}

bool project_vertex(const RenderContext &ctx, VertexType t, const Vec3 &o, const Vec3 &d, WalkVertex &out) {
    const Hit h = ctx.bvh.intersect(o, d, ray_t_min(ctx.scale, d), std::numeric_limits<double>::infinity());
    if (h.face < 0) return false;
    const MaterialType m = ctx.material(h.face).type;
    const bool ok = t == VertexType::reflect ? is_specular(m) : m == MaterialType::dielectric;
    if (!ok) return false;
    out = {h.face, h.u, h.v};
    return true;
}

bool manifold_walk(const RenderContext &ctx, const ChainSpec &chain, const Vec3 &x, const Vec3 &y, const WalkParams &p,
                   WalkVertex *vs, WalkPath &out) {
    const int k = chain.vertices, n = 2 * k;
    double c[2 * kMaxRenderVertices];
    if (!walk_constraints(ctx, chain, x, y, p.constraint, vs, c)) return false;
    double beta = p.step;
    bool done = converged(c, n, p.threshold);
    for (int it = 0; it < p.iterations && !done; ++it) {
        // the Jacobian in the 2k barycentrics, column j by central differences
        double J[4 * kMaxRenderVertices * kMaxRenderVertices], d[2 * kMaxRenderVertices];
        bool ok = true;
        for (int j = 0; j < n && ok; ++j) {
            WalkVertex a[kMaxRenderVertices], b[kMaxRenderVertices];
            for (int i = 0; i < k; ++i) a[i] = b[i] = vs[i];
            double &pa = j % 2 == 0 ? a[j / 2].u : a[j / 2].v, &pb = j % 2 == 0 ? b[j / 2].u : b[j / 2].v;
            pa += kDiffStep;
            pb -= kDiffStep;
            double ca[2 * kMaxRenderVertices], cb[2 * kMaxRenderVertices];
            ok = walk_constraints(ctx, chain, x, y, p.constraint, a, ca) && walk_constraints(ctx, chain, x, y, p.constraint, b, cb);
            for (int r = 0; r < n && ok; ++r) {
                double dc = ca[r] - cb[r];
                if (p.constraint == WalkConstraint::angle_difference && r % 2 == 1) dc = wrap_angle(dc);
                J[r * n + j] = dc / (2.0 * kDiffStep);
            }
        }
        for (int r = 0; r < n; ++r) d[r] = -c[r];
        if (!ok || !solve_linear(n, J, d)) return false;
        // the step: move on each triangle's plane, then project onto the scene from x outwards
        WalkVertex moved[kMaxRenderVertices];
        bool projected = true;
        Vec3 from = x;
        for (int i = 0; i < k && projected; ++i) {
            WalkVertex target = vs[i];
            target.u += beta * d[2 * i];
            target.v += beta * d[2 * i + 1];
            const Vec3 q = walk_position(ctx, target);
            projected = project_vertex(ctx, chain.type(i), from, q - from, moved[i]);
            if (projected) from = walk_position(ctx, moved[i]);
        }
        double cn[2 * kMaxRenderVertices];
        if (projected && walk_constraints(ctx, chain, x, y, p.constraint, moved, cn) && norm2(cn, n) < norm2(c, n)) {
            for (int i = 0; i < k; ++i) vs[i] = moved[i];
            for (int r = 0; r < n; ++r) c[r] = cn[r];
            beta = std::min(1.0, 2.0 * beta);
            done = converged(c, n, p.threshold);
        } else {
            beta *= 0.5;
            if (beta < p.min_step) return false;
        }
    }
    if (!done) return false;
    // the polish on the final triangles, and the solver's admissibility (METHOD.md section 2)
    Triangle tris[kMaxRenderVertices];
    for (int i = 0; i < k; ++i) tris[i] = ctx.triangle(vs[i].face);
    ChainQuery q;
    if (!make_chain_query(std::span<const char>(chain.c_str(), static_cast<std::size_t>(k)),
                          std::span<const Triangle>(tris, static_cast<std::size_t>(k)), x, y, q))
        return false;
    double uv[kMaxChain][2] = {};
    for (int i = 0; i < k; ++i) {
        uv[i][0] = vs[i].u;
        uv[i][1] = vs[i].v;
    }
    if (!chain_newton(q, uv, ctx.cfg.solver.polish_iterations)) return false;
    double residual = 0.0;
    if (!chain_admissible(q, uv, ctx.cfg.solver, residual)) return false;
    for (int i = 0; i < k; ++i) {
        out.faces[i] = vs[i].face;
        out.x[i] = q.origin + q.scale * q.position(i, uv[i][0], uv[i][1]);  // the query is in its own frame
    }
    return true;
}

}  // namespace specpoly
