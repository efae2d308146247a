#include "specpoly/solver/chain.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "specpoly/math/double_double.hpp"
#include "specpoly/solver/law.hpp"
#include "specpoly/solver/seeds.hpp"

namespace specpoly {

bool make_chain_query(std::span<const char> types, std::span<const Triangle> tris, const Vec3 &a, const Vec3 &b,
                      ChainQuery &q) {
    const int k = static_cast<int>(types.size());
    if (k < 1 || k > 2 || static_cast<int>(tris.size()) != k) return false;
    q.k = k;
    double scale = 0.0;
    for (int i = 0; i < k; ++i) scale = std::max(scale, longest_edge(tris[i]));
    const double inv = 1.0 / scale;
    q.origin = tris[0].p[0];
    q.scale = scale;
    for (int i = 0; i < k; ++i) {
        const LocalTriangle l = to_local(tris[i], q.origin, inv);
        q.p0[i] = l.p0;
        q.e1[i] = l.e1;
        q.e2[i] = l.e2;
        q.n0[i] = l.n0;
        q.dn1[i] = l.dn1;
        q.dn2[i] = l.dn2;
        q.g[i] = l.g;
        q.reflect[i] = types[i] == 'R';
    }
    q.a = inv * (a - q.origin);
    q.b = inv * (b - q.origin);
    auto side_of = [&](int i, const Vec3 &x) {
        const Vec3 r = x - q.p0[i];
        const double s = dot(r, q.g[i]), tol = kSideTolerance * std::max(1.0, norm(r));
        return s > tol ? 1 : (s < -tol ? -1 : 0);
    };
    const int s0 = side_of(0, q.a), s1 = side_of(k - 1, q.b);
    if (s0 == 0 || s1 == 0) return false;
    q.side_prev[0] = s0;
    q.side_next[0] = q.reflect[0] ? s0 : -s0;
    q.side_next[k - 1] = s1;
    q.side_prev[k - 1] = q.reflect[k - 1] ? s1 : -s1;
    if (k == 1 && q.side_next[0] != s1) return false;
    for (int i = 0; i < k; ++i) {
        const double eta = tris[i].eta;
        q.eta_prev[i] = (q.reflect[i] || q.side_prev[i] > 0) ? 1.0 : eta;
        q.eta_next[i] = (q.reflect[i] || q.side_next[i] > 0) ? 1.0 : eta;
    }
    return true;
}

namespace {

// Positions x_0 .. x_{k+1} of a chain at uv.
void chain_points(const ChainQuery &q, const double (*uv)[2], Vec3 *x) {
    x[0] = q.a;
    for (int i = 0; i < q.k; ++i) x[i + 1] = q.position(i, uv[i][0], uv[i][1]);
    x[q.k + 1] = q.b;
}

}  // namespace

double chain_residual(const ChainQuery &q, const double (*uv)[2]) {
    Vec3 x[kMaxChain + 2];
    chain_points(q, uv, x);
    double worst = 0.0;
    for (int i = 0; i < q.k; ++i) {
        const Vec3 dp = x[i] - x[i + 1], dn = x[i + 2] - x[i + 1];
        const double lp = norm(dp), ln = norm(dn);
        const Vec3 h = (q.eta_prev[i] / lp) * dp + (q.eta_next[i] / ln) * dn;
        const Vec3 n = q.normal(i, uv[i][0], uv[i][1]);
        const double hl = norm(h), nl = norm(n);
        if (!(lp > 0.0) || !(ln > 0.0) || !(hl > 0.0) || !(nl > 0.0)) return std::numeric_limits<double>::infinity();
        worst = std::max(worst, norm(cross(h, n)) / (hl * nl));
    }
    return worst;
}

namespace {

// Newton's system for the exact law at uv: the Jacobian of the tangential components of h x n
// (in the bases (s1, s2) perpendicular to each vertex's normal) in the first m = 2k columns of
// J, -F in column m. False where a segment has zero length.
bool newton_system(const ChainQuery &q, const double (*uv)[2], const Vec3 *s1, const Vec3 *s2,
                   double (&J)[2 * kMaxChain][2 * kMaxChain + 1]) {
    const int k = q.k, m = 2 * k;
    Vec3 x[kMaxChain + 2];
    chain_points(q, uv, x);
    for (int r = 0; r < m; ++r)
        for (int c = 0; c <= m; ++c) J[r][c] = 0.0;
    for (int i = 0; i < k; ++i) {
        // h = eta_p w_p + eta_n w_n, w = normalize(neighbour - x_i). A neighbour moves with its
        // own barycentrics (vertex i-1 or i+1), x_i with vertex i's: d w = (I - w w^T) d(neighbour - x_i) / l.
        const Vec3 dp = x[i] - x[i + 1], dn = x[i + 2] - x[i + 1];
        const double lp = norm(dp), ln = norm(dn);
        if (!(lp > 0.0) || !(ln > 0.0)) return false;
        const Vec3 wp = (1.0 / lp) * dp, wn = (1.0 / ln) * dn;
        const Vec3 h = q.eta_prev[i] * wp + q.eta_next[i] * wn;
        const Vec3 n = q.normal(i, uv[i][0], uv[i][1]);
        const Vec3 c = cross(h, n);
        J[2 * i][m] = -dot(c, s1[i]);
        J[2 * i + 1][m] = -dot(c, s2[i]);
        auto dw = [](const Vec3 &w, double l, const Vec3 &dir) { return (1.0 / l) * (dir - dot(w, dir) * w); };
        for (int j = std::max(0, i - 1); j <= std::min(k - 1, i + 1); ++j) {
            for (int c2 = 0; c2 < 2; ++c2) {
                const Vec3 e = c2 == 0 ? q.e1[j] : q.e2[j];
                Vec3 dh;  // derivative of h with respect to coordinate c2 of vertex j
                if (j == i) {
                    dh = q.eta_prev[i] * dw(wp, lp, -e) + q.eta_next[i] * dw(wn, ln, -e);
                } else if (j == i - 1) {
                    dh = q.eta_prev[i] * dw(wp, lp, e);
                } else {
                    dh = q.eta_next[i] * dw(wn, ln, e);
                }
                Vec3 dc = cross(dh, n);
                if (j == i) dc += cross(h, c2 == 0 ? q.dn1[i] : q.dn2[i]);
                J[2 * i][2 * j + c2] = dot(dc, s1[i]);
                J[2 * i + 1][2 * j + c2] = dot(dc, s2[i]);
            }
        }
    }
    return true;
}

// Solves the m x m system J step = J[., m] (Gaussian elimination with partial pivoting); false
// when it is singular or the step is not finite.
bool solve_system(int m, double (&J)[2 * kMaxChain][2 * kMaxChain + 1], double *step) {
    for (int col = 0; col < m; ++col) {
        int piv = col;
        for (int r = col + 1; r < m; ++r)
            if (std::fabs(J[r][col]) > std::fabs(J[piv][col])) piv = r;
        if (!(std::fabs(J[piv][col]) > 0.0)) return false;
        if (piv != col)
            for (int c = 0; c <= m; ++c) std::swap(J[piv][c], J[col][c]);
        for (int r = col + 1; r < m; ++r) {
            const double f = J[r][col] / J[col][col];
            for (int c = col; c <= m; ++c) J[r][c] -= f * J[col][c];
        }
    }
    for (int r = m - 1; r >= 0; --r) {
        double s = J[r][m];
        for (int c = r + 1; c < m; ++c) s -= J[r][c] * step[c];
        step[r] = s / J[r][r];
        if (!std::isfinite(step[r])) return false;
    }
    return true;
}

bool normal_bases(const ChainQuery &q, const double (*uv)[2], Vec3 *s1, Vec3 *s2) {
    for (int i = 0; i < q.k; ++i) {
        const Vec3 n = normalize(q.normal(i, uv[i][0], uv[i][1]));
        if (!(norm(n) > 0.0)) return false;
        orthonormal_basis(n, s1[i], s2[i]);
    }
    return true;
}

}  // namespace

bool chain_newton(const ChainQuery &q, double (*uv)[2], int iterations) {
    const int k = q.k, m = 2 * k;
    Vec3 s1[kMaxChain], s2[kMaxChain];
    if (!normal_bases(q, uv, s1, s2)) return false;
    for (int it = 0; it < iterations; ++it) {
        double J[2 * kMaxChain][2 * kMaxChain + 1];
        double step[2 * kMaxChain];
        if (!newton_system(q, uv, s1, s2, J) || !solve_system(m, J, step)) return false;
        double largest = 0.0;
        for (int i = 0; i < 2 * k; ++i) largest = std::max(largest, std::fabs(step[i]));
        for (int i = 0; i < k; ++i) {
            uv[i][0] += step[2 * i];
            uv[i][1] += step[2 * i + 1];
        }
        if (largest < 1e-15) break;
    }
    for (int i = 0; i < k; ++i)
        if (!std::isfinite(uv[i][0]) || !std::isfinite(uv[i][1])) return false;
    return true;
}

bool chain_refine(const ChainQuery &q, double (*uv)[2]) {
    const int k = q.k, m = 2 * k;
    Vec3 s1[kMaxChain], s2[kMaxChain];
    if (!normal_bases(q, uv, s1, s2)) return false;
    DD u[kMaxChain][2];
    for (int i = 0; i < k; ++i) {
        u[i][0] = uv[i][0];
        u[i][1] = uv[i][1];
    }
    for (int it = 0; it < kRefineIterations; ++it) {
        double J[2 * kMaxChain][2 * kMaxChain + 1];
        if (!newton_system(q, uv, s1, s2, J)) return false;
        // the law's residual in double-double: -F replaces newton_system's double one
        DVec3 x[kMaxChain + 2];
        x[0] = to_dd(q.a);
        for (int i = 0; i < k; ++i) x[i + 1] = to_dd(q.p0[i]) + u[i][0] * to_dd(q.e1[i]) + u[i][1] * to_dd(q.e2[i]);
        x[k + 1] = to_dd(q.b);
        for (int i = 0; i < k; ++i) {
            const DVec3 dp = x[i] - x[i + 1], dn = x[i + 2] - x[i + 1];
            const DD lp = sqrt(dot(dp, dp)), ln = sqrt(dot(dn, dn));
            if (!(lp.hi > 0.0) || !(ln.hi > 0.0)) return false;
            const DVec3 h = (DD(q.eta_prev[i]) / lp) * dp + (DD(q.eta_next[i]) / ln) * dn;
            const DVec3 n = to_dd(q.n0[i]) + u[i][0] * to_dd(q.dn1[i]) + u[i][1] * to_dd(q.dn2[i]);
            const DVec3 c = cross(h, n);
            J[2 * i][m] = -dot(c, to_dd(s1[i])).hi;
            J[2 * i + 1][m] = -dot(c, to_dd(s2[i])).hi;
        }
        double step[2 * kMaxChain];
        if (!solve_system(m, J, step)) return false;
        for (int i = 0; i < k; ++i) {
            u[i][0] = u[i][0] + DD(step[2 * i]);
            u[i][1] = u[i][1] + DD(step[2 * i + 1]);
            uv[i][0] = u[i][0].hi;
            uv[i][1] = u[i][1].hi;
        }
    }
    for (int i = 0; i < k; ++i)
        if (!std::isfinite(uv[i][0]) || !std::isfinite(uv[i][1])) return false;
    return true;
}

bool chain_admissible(const ChainQuery &q, const double (*uv)[2], const SolverConfig &cfg, double &residual) {
    const double tol = cfg.inside_tolerance;
    for (int i = 0; i < q.k; ++i) {
        const double u = uv[i][0], v = uv[i][1];
        if (!(u >= -tol && v >= -tol && u + v <= 1.0 + tol)) return false;
    }
    Vec3 x[kMaxChain + 2];
    chain_points(q, uv, x);
    for (int i = 0; i < q.k; ++i) {
        // each neighbour on its required side of vertex i's geometric plane (beyond kSideTolerance)
        const Vec3 rp = x[i] - q.p0[i], rn = x[i + 2] - q.p0[i];
        const double sp = dot(rp, q.g[i]), sn = dot(rn, q.g[i]);
        if (!(sp * q.side_prev[i] > kSideTolerance * std::max(1.0, norm(rp))) ||
            !(sn * q.side_next[i] > kSideTolerance * std::max(1.0, norm(rn))))
            return false;
    }
    residual = chain_residual(q, uv);
    return residual <= cfg.residual_tolerance;
}

bool chain_excluded(const ChainQuery &q) {
    if (q.k != 2) return false;
    Vec3 v1[3], v2[3];
    for (int j = 0; j < 3; ++j) {
        v1[j] = q.p0[0] + (j == 1 ? q.e1[0] : (j == 2 ? q.e2[0] : Vec3{}));
        v2[j] = q.p0[1] + (j == 1 ? q.e1[1] : (j == 2 ? q.e2[1] : Vec3{}));
    }
    // Sides first: every admissible vertex 2 (triangle 2 grown by the inside tolerance) must lie
    // beyond kSideTolerance on vertex 1's required side, and vice versa. The side is affine over
    // a triangle, so its corners bound it; coplanar neighbours (on the plane to rounding) and
    // neighbours folded the wrong way go here, where subdivision could not tell them apart.
    auto beyond = [](const Vec3 (&t)[3], const Vec3 &p0, const Vec3 &g, int side) {
        double best = -std::numeric_limits<double>::infinity(), size = 0.0;
        for (int j = 0; j < 3; ++j) {
            best = std::max(best, side * dot(t[j] - p0, g));
            size = std::max(size, norm(t[j] - t[(j + 1) % 3]) + norm(t[j] - p0));
        }
        return best > kSideTolerance - 4e-12 * size - 1e-15 * size;
    };
    if (!beyond(v2, q.p0[0], q.g[0], q.side_next[0]) || !beyond(v1, q.p0[1], q.g[1], q.side_prev[1])) return true;
    Vec3 to_start[3], to_end[3], forward[9], backward[9];
    for (int j = 0; j < 3; ++j) {
        to_start[j] = normalize(q.a - v1[j]);
        to_end[j] = normalize(q.b - v2[j]);
        for (int i = 0; i < 3; ++i) {
            const Vec3 d = v2[i] - v1[j];
            if (!(norm(d) > 0.0)) return false;  // the triangles touch: no claim
            forward[3 * j + i] = normalize(d);
            backward[3 * j + i] = -forward[3 * j + i];
        }
    }
    const Vec3 n1[3] = {q.n0[0], q.n0[0] + q.dn1[0], q.n0[0] + q.dn2[0]};
    const Vec3 n2[3] = {q.n0[1], q.n0[1] + q.dn1[1], q.n0[1] + q.dn2[1]};
    return cone_excludes_directions(to_start, 3, forward, 9, q.eta_prev[0], q.eta_next[0], n1) ||
           cone_excludes_directions(backward, 9, to_end, 3, q.eta_prev[1], q.eta_next[1], n2);
}

bool add_chain_solution(int k, const double (*uv)[2], double residual, double duplicate_distance,
                        std::span<ChainSolution> out, int &count) {
    for (int s = 0; s < count; ++s) {
        double d = 0.0;
        for (int i = 0; i < k; ++i)
            d = std::max(d, std::max(std::fabs(out[s].uv[i][0] - uv[i][0]), std::fabs(out[s].uv[i][1] - uv[i][1])));
        if (d <= duplicate_distance) {
            if (residual < out[s].residual) {
                for (int i = 0; i < k; ++i) {
                    out[s].uv[i][0] = uv[i][0];
                    out[s].uv[i][1] = uv[i][1];
                }
                out[s].residual = residual;
            }
            return true;
        }
    }
    if (count >= static_cast<int>(out.size())) return false;
    ChainSolution &sol = out[count++];
    for (int i = 0; i < k; ++i) {
        sol.uv[i][0] = uv[i][0];
        sol.uv[i][1] = uv[i][1];
    }
    sol.residual = residual;
    return true;
}

namespace {

// Below this ratio of the law Jacobian's smallest singular value (estimated) to its Frobenius
// norm, a chain solution is near a fold and is given a twin search.
constexpr double kChainFoldSingularity = 0.02;

// The determinant of the m x m Jacobian at uv (in the bases s1, s2), by elimination.
bool jacobian_det(const ChainQuery &q, const double (*uv)[2], const Vec3 *s1, const Vec3 *s2, double &det) {
    const int m = 2 * q.k;
    double J[2 * kMaxChain][2 * kMaxChain + 1];
    if (!newton_system(q, uv, s1, s2, J)) return false;
    det = 1.0;
    for (int col = 0; col < m; ++col) {
        int piv = col;
        for (int r = col + 1; r < m; ++r)
            if (std::fabs(J[r][col]) > std::fabs(J[piv][col])) piv = r;
        if (piv != col) {
            for (int c = 0; c < m; ++c) std::swap(J[piv][c], J[col][c]);
            det = -det;
        }
        det *= J[col][col];
        if (!(std::fabs(J[col][col]) > 0.0)) return true;
        for (int r = col + 1; r < m; ++r) {
            const double f = J[r][col] / J[col][col];
            for (int c = col; c < m; ++c) J[r][c] -= f * J[col][c];
        }
    }
    return std::isfinite(det);
}

}  // namespace

int chain_fold_twins(const ChainQuery &q, const SolverConfig &cfg, std::span<ChainSolution> out, int count, SolveStats &st) {
    const int k = q.k, m = 2 * k, found = count;
    for (int s = 0; s < found; ++s) {
        double uv0[kMaxChain][2];
        for (int i = 0; i < k; ++i) uv0[i][0] = out[s].uv[i][0], uv0[i][1] = out[s].uv[i][1];
        Vec3 s1[kMaxChain], s2[kMaxChain];
        if (!normal_bases(q, uv0, s1, s2)) continue;
        // the near-null direction e by inverse iteration (three solves of J e' = e)
        double J[2 * kMaxChain][2 * kMaxChain + 1];
        if (!newton_system(q, uv0, s1, s2, J)) continue;
        double frob = 0.0;
        for (int r = 0; r < m; ++r)
            for (int c = 0; c < m; ++c) frob += J[r][c] * J[r][c];
        frob = std::sqrt(frob);
        double e[2 * kMaxChain];
        for (int c = 0; c < m; ++c) e[c] = 1.0 / std::sqrt(static_cast<double>(m)) * (c % 2 == 0 ? 1.0 : -1.0);
        double sigma = 0.0;
        bool ok = true;
        for (int it = 0; it < 3 && ok; ++it) {
            double A[2 * kMaxChain][2 * kMaxChain + 1], x[2 * kMaxChain];
            for (int r = 0; r < m; ++r) {
                for (int c = 0; c < m; ++c) A[r][c] = J[r][c];
                A[r][m] = e[r];
            }
            ok = solve_system(m, A, x);
            double l = 0.0;
            for (int c = 0; c < m; ++c) l += x[c] * x[c];
            l = std::sqrt(l);
            ok = ok && l > 0.0 && std::isfinite(l);
            if (!ok) break;
            sigma = 1.0 / l;  // |e| = 1: the smallest singular value, from above
            for (int c = 0; c < m; ++c) e[c] = x[c] / l;
        }
        if (!ok || !(sigma < kChainFoldSingularity * frob)) continue;
        // the fold's middle along e: det J(uv0 + t e) = 0, one secant step
        auto shifted = [&](double t, double (*uv)[2]) {
            for (int i = 0; i < k; ++i) uv[i][0] = uv0[i][0] + t * e[2 * i], uv[i][1] = uv0[i][1] + t * e[2 * i + 1];
        };
        constexpr double h = 1e-6;
        double up[kMaxChain][2], um[kMaxChain][2], d0, dp, dm;
        shifted(h, up);
        shifted(-h, um);
        if (!jacobian_det(q, uv0, s1, s2, d0) || !jacobian_det(q, up, s1, s2, dp) || !jacobian_det(q, um, s1, s2, dm) ||
            !(std::fabs(dp - dm) > 0.0))
            continue;
        const double tm = -d0 * 2.0 * h / (dp - dm);
        if (!std::isfinite(tm) || std::fabs(tm) > 0.1) continue;
        for (const double f : {2.0, 1.5, 3.0}) {
            double uv[kMaxChain][2];
            shifted(f * tm, uv);
            if (!chain_newton(q, uv, cfg.polish_iterations) || !chain_refine(q, uv)) continue;
            double res;
            if (!chain_admissible(q, uv, cfg, res)) continue;
            if (!add_chain_solution(k, uv, res, cfg.duplicate_distance, out, count)) ++st.dropped;
        }
    }
    return count;
}

void sort_chain_solutions(std::span<ChainSolution> out, int count) {
    std::sort(out.begin(), out.begin() + count, [](const ChainSolution &x, const ChainSolution &y) {
        return x.uv[0][1] < y.uv[0][1] || (x.uv[0][1] == y.uv[0][1] && x.uv[0][0] < y.uv[0][0]);
    });
}

void finish_chain_solutions(const ChainQuery &q, std::span<ChainSolution> out, int count) {
    for (int s = 0; s < count; ++s)
        for (int i = 0; i < q.k; ++i) out[s].x[i] = q.origin + q.scale * q.position(i, out[s].uv[i][0], out[s].uv[i][1]);
    sort_chain_solutions(out, count);
}

int solve_chain_newton(const ChainQuery &q, const SolverConfig &cfg, std::span<ChainSolution> out, SolveStats *stats) {
    SolveStats local;
    SolveStats &st = stats ? *stats : local;
    ++st.queries;
    if (cfg.exclusion_test && chain_excluded(q)) {
        ++st.excluded;
        return 0;
    }
    // every k-tuple of per-triangle seeds, computed as needed (no buffer: the boundary bounds
    // newton_seeds^k by kMaxNewtonSeedTuples, so the count fits in 64 bits)
    const SeedGrid seeds(cfg.newton_seeds);
    const std::int64_t ns = seeds.size();
    std::int64_t combos = 1;
    for (int i = 0; i < q.k; ++i) combos *= ns;
    int count = 0;
    for (std::int64_t c = 0; c < combos; ++c) {
        double uv[kMaxChain][2];
        std::int64_t rest = c;
        for (int i = 0; i < q.k; ++i, rest /= ns) seeds.seed(rest % ns, uv[i][0], uv[i][1]);
        ++st.candidates;
        if (!chain_newton(q, uv, cfg.newton_iterations)) continue;
        double res;
        if (!chain_admissible(q, uv, cfg, res)) continue;
        if (!add_chain_solution(q.k, uv, res, cfg.duplicate_distance, out, count)) ++st.dropped;
    }
    finish_chain_solutions(q, out, count);
    st.accepted += count;
    return count;
}

}  // namespace specpoly
