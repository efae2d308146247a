#include "specpoly/solver/single.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "specpoly/polynomial/bezout.hpp"
#include "specpoly/polynomial/poly2.hpp"
#include "specpoly/polynomial/resultant.hpp"
#include "specpoly/polynomial/roots.hpp"
#include "specpoly/solver/law.hpp"
#include "specpoly/solver/seeds.hpp"

namespace specpoly {
namespace {

struct Candidate {
    double u, v;
};

// Candidates collected per solve (roots of r times roots in u, over all passes and
// sub-triangles). One elimination gives at most 12 roots v with at most 8 candidates u each, and
// a piece runs at most 4 (two normal models, two passes); near-endpoint splitting multiplies the
// pieces, so no bound holds in general: a full list sets SolveStats::truncated.
constexpr int kMaxCandidates = 256;

struct CandidateList {
    Candidate items[kMaxCandidates];
    int count = 0;
    bool overflow = false;
    void push(double u, double v) {
        if (count < kMaxCandidates)
            items[count++] = {u, v};
        else
            overflow = true;
    }
};

// The largest i such that the coefficient of u^i (a polynomial in v) has a term above tol.
template <int D>
int effective_u_degree(Poly2<D> &P, double tol) {
    int d = -1;
    for (int i = 0; i <= D; ++i)
        for (int j = 0; j <= D - i; ++j)
            if (std::fabs(P.c[i][j]) > tol) d = i;
    for (int i = d + 1; i <= D; ++i)
        for (int j = 0; j <= D - i; ++j) P.c[i][j] = 0.0;
    return d;
}

// Eliminates u from {A = 0, B = 0}, isolates the roots v of r(v) = det Bezout(A, B) on the
// triangle's v-range grown by `margin`, and for each root recovers u as a root of A(., v) that
// B(., v) shares (the lower-degree A gives the candidates, B confirms them: METHOD.md 3.6).
// Returns false when the resultant vanishes identically (the formulation is degenerate here).
template <int DA, int DB>
bool eliminate(Poly2<DA> A, Poly2<DB> B, double margin, int stop_after, CandidateList &cands, SolveStats &st) {
    static_assert(DA <= DB);
    constexpr int N = DB;                 // Bezout matrix size: the larger u-degree
    constexpr int kEntryCap = DA + DB;    // entry degree <= DA + DB - 1
    constexpr int kDetCap = bezout_capacity(DA, DB);
    constexpr int kDeg = DA * DB;         // degree bound of r(v)

    // Scale both polynomials to unit max coefficient so the resultant's size is predictable.
    const double ma = A.max_abs_coefficient(), mb = B.max_abs_coefficient();
    if (!(ma > 0.0) || !(mb > 0.0)) return false;
    A *= 1.0 / ma;
    B *= 1.0 / mb;
    // Effective u-degrees. If both polynomials fall short of their formal degree (a flat
    // mirror makes both linear in u) the formal Bezout matrix is singular for every v: the two
    // curves share roots at infinity. Terms below kNegligible (relative) are dropped; that moves
    // a solution by about that much, which the exact polish removes.
    constexpr double kNegligible = 1e-11;
    const int nA = effective_u_degree(A, kNegligible), nB = effective_u_degree(B, kNegligible);
    const int n = std::max(nA, nB);
    if (n < 1) return false;  // both independent of u: the solution set is not isolated

    Poly1<DB + 1> a[N + 1], b[N + 1];
    for (int i = 0; i <= n; ++i) {
        if (i <= nA) a[i] = A.template coefficient_in_u<DB + 1>(i);
        if (i <= nB) b[i] = B.template coefficient_in_u<DB + 1>(i);
    }
    // Route (METHOD.md 3.3, measured in benchmarks/RESULTS.md): coplanarity A is quadratic in u
    // with a constant leading coefficient, so Res_u(A, B) is formed by interpolation at Chebyshev
    // nodes from a cancellation-free formula (resultant.hpp): about 3x cheaper than the 6 x 6
    // hybrid Bezout determinant for T, and as accurate on the oracle set. Reduction of B modulo A
    // was cheaper still but divides by the leading coefficient, which is small whenever the
    // endpoints are far, and lost roots there. A linear A is substituted exactly. Anything else
    // (B of lower degree than A) takes the hybrid Bezout determinant, which needs no division.
    Poly1<kDetCap> r;
    double bound = 0.0;  // magnitude of the terms r was summed from, for the degeneracy check
    // One polynomial independent of u (A = a0(v)): its own roots are the resultant's (the
    // formal one is a0^nB, a multiple root that would lose most digits), and u comes from B.
    const bool a_free = nA == 0, b_free = nB == 0 && !a_free;
    if (a_free || b_free) {
        const Poly1<DB + 1> &only = a_free ? a[0] : b[0];
        r.deg = -1;
        add_product(r, 1.0, only, Poly1<1>::constant(1.0));
        bound = 1.0;
    } else if (DA == 2 && nA == 2 && nA <= nB) {
        const double ratio = resultant_quadratic_interpolated<kDetCap>(a, b, nB, kDeg, r);
        bound = ratio > 0.0 ? r.max_abs_coefficient() / ratio : 0.0;
    } else if (nA == 1 && nA <= nB) {
        resultant_linear<kDetCap>(a, b, nB, r);
        bound = 1.0;
    } else {
        // The hybrid matrix wants the lower-degree polynomial first (Res is symmetric up to sign).
        Poly1<kEntryCap> R[N][N];
        if (nA <= nB)
            bezout_matrix<N, kEntryCap>(a, b, n, R, nA);
        else
            bezout_matrix<N, kEntryCap>(b, a, n, R, nB);
        polynomial_determinant<N, kDetCap>(R, n, r);
        // |coefficients of det R| summed is at most the product of the rows' coefficient sums.
        bound = 1.0;
        for (int i = 0; i < n; ++i) {
            double row = 0.0;
            for (int j = 0; j < n; ++j)
                for (int l = 0; l <= R[i][j].deg; ++l) row += std::fabs(R[i][j].c[l]);
            bound *= row;
        }
    }
    r.deg = std::min(r.deg, kDeg);
    if (stop_after <= 2) {
        st.sink += r.c[0];
        return true;
    }
    // A resultant below 1e-12 of the size of its terms is zero to rounding: A and B (nearly)
    // share a component and this formulation cannot separate the roots. It is counted, and its
    // roots are still tried.
    double r_sum = 0.0;
    for (int l = 0; l <= r.deg; ++l) r_sum += std::fabs(r.c[l]);
    const bool degenerate = !(r_sum > 1e-12 * bound);

    double roots[kDeg];
    const RootStatus rs = find_real_roots<kDeg>(r.c.data(), r.deg, -margin, 1.0 + margin, roots, kDeg);
    if (rs.truncated) ++st.truncated;
    if (stop_after <= 3) {
        for (int i = 0; i < rs.count; ++i) st.sink += roots[i];
        return true;
    }
    // r(v) = 0 means A(., v) and B(., v) share a root u. The roots of the lower-degree A give
    // the candidates and B confirms them: every root where B vanishes to 1e-4 of the size of its
    // terms (a double solution keeps both). If none is confirmed, or A is small along the whole
    // line v = const (a plane of incidence that contains a triangle edge makes coplanarity hold
    // nearly everywhere on it, and several solutions can share the line), the roots of B are
    // tried too, with A as the judge. If still none, the
    // single best root is kept: near-tangent systems (grazing refraction near the critical
    // angle) put v off by ~1e-4, and the exact polish then recovers the path. All three cases
    // were measured to lose paths when handled otherwise (tests/solver).
    for (int k = 0; k < rs.count; ++k) {
        const double v = roots[k];
        const double u_hi = 1.0 - v + margin;
        int kept = 0;
        double best_u = 0.0, best_rel = std::numeric_limits<double>::infinity();
        auto judge = [&](const double *us, int nu, const auto &J) {
            for (int i = 0; i < nu; ++i) {
                const double rel = std::fabs(J(us[i], v)) / (J.abs_sum(us[i], v) + 1e-300);
                if (rel <= 1e-4) {
                    cands.push(us[i], v);
                    ++kept;
                } else if (rel < best_rel) {
                    best_rel = rel;
                    best_u = us[i];
                }
            }
        };
        double us[DB];
        bool a_small = a_free;
        if (!a_free) {
            const Poly1<DA + 1> au = A.template at_v<DA + 1>(v);
            // A small on the whole line (its coefficients are O(1) elsewhere): it holds nearly
            // everywhere there, so B's roots are needed even if one of A's is confirmed.
            a_small = au.max_abs_coefficient() < 1e-2;
            int nu;
            if constexpr (DA == 2) {
                nu = quadratic_roots(au.c.data(), -margin, u_hi, us);
            } else {
                const RootStatus ra = find_real_roots<DA>(au.c.data(), au.deg, -margin, u_hi, us, DB);
                if (ra.truncated) ++st.truncated;
                nu = ra.count;
            }
            judge(us, nu, B);
        }
        if (kept == 0 || a_small) {
            const Poly1<DB + 1> bu = B.template at_v<DB + 1>(v);
            // At most DB roots of a nonzero polynomial of degree DB fit; a noise-level B (more
            // reports than its degree, or the interval budget spent) is counted as truncated.
            const RootStatus rb = find_real_roots<DB>(bu.c.data(), bu.deg, -margin, u_hi, us, DB);
            if (rb.truncated) ++st.truncated;
            const int nu = rb.count;
            if (a_small) {
                // A (nearly) vanishes on this line, which is then (nearly) a component of the
                // coplanarity curve; its v is a multiple root of r, found only to ~eps^(1/n), so
                // A cannot judge. Every root of B on it is a candidate.
                for (int i = 0; i < nu; ++i) cands.push(us[i], v);
                kept += nu;
            } else {
                judge(us, nu, A);
            }
        }
        if (kept == 0 && best_rel < std::numeric_limits<double>::infinity()) cands.push(best_u, v);
    }
    return !degenerate;
}

// Below this ratio of the law Jacobian's singular values a solution is near a fold (a caustic
// of the light field) and is given a twin search (fold_twins).
constexpr double kFoldSingularity = 0.05;

// The smaller singular value's ratio to the larger and its right singular vector e (unit) of a
// 2x2 matrix.
double near_null(const double (&J)[2][2], double (&e)[2]) {
    const double a = J[0][0] * J[0][0] + J[1][0] * J[1][0], b = J[0][0] * J[0][1] + J[1][0] * J[1][1];
    const double c = J[0][1] * J[0][1] + J[1][1] * J[1][1];
    const double mid = 0.5 * (a + c), rad = std::hypot(0.5 * (a - c), b);
    const double lo = std::max(0.0, mid - rad), hi = mid + rad;
    // eigenvector of J^T J for lo: (b, lo - a) or (lo - c, b), the better conditioned
    double x = b, y = lo - a;
    if (std::hypot(x, y) < std::hypot(lo - c, b)) x = lo - c, y = b;
    const double l = std::hypot(x, y);
    if (!(l > 0.0)) x = 1.0, y = 0.0; else x /= l, y /= l;
    e[0] = x;
    e[1] = y;
    return hi > 0.0 ? std::sqrt(lo / hi) : 1.0;
}

// With `settle`, a polish goes on, up to kSlowPolishIterations more steps, until Newton's method
// settles (one more step moves it less than kSettled): near a fold it halves the error per step
// (measured: 8 steps left a T root 1e-5 off, its residual below 1e-9). Not 1e-15: at a root of a
// close pair the Jacobian's singular values differ by ~1e6, so rounding alone moves it ~1e-10.
constexpr int kSlowPolishIterations = 60;
constexpr double kSettled = 1e-9;
enum class Polish {
    plain,    // the given iterations (the Newton baseline)
    settle,   // and on until settled, kept either way (the polynomial solver's candidates)
    settled,  // and on until settled, kept only then (fold twins)
};

// Polishes candidate (u, v), validates it and adds it to out[0..count) unless a solution within
// cfg.duplicate_distance is there already (which then keeps the smaller residual). A new solution
// that finds out full is counted in st.dropped.
void offer(const LocalVertex &q, double u, double v, int iterations, const SolverConfig &cfg, VertexSolution *out,
           int max_out, int &count, SolveStats &st, Polish polish = Polish::plain) {
    ++st.candidates;
    if (!newton_refine(q, u, v, iterations)) return;
    auto settled = [&] {
        double u1 = u, v1 = v;
        return newton_refine(q, u1, v1, 1) && std::max(std::fabs(u1 - u), std::fabs(v1 - v)) < kSettled;
    };
    if (polish != Polish::plain && !settled()) {
        double u1 = u, v1 = v;
        if (newton_refine(q, u1, v1, kSlowPolishIterations)) u = u1, v = v1;
        if (polish == Polish::settled && !settled()) return;
    }
    double res;
    if (!admissible(q, u, v, cfg, res)) return;
    for (int j = 0; j < count; ++j) {
        if (std::max(std::fabs(out[j].u - u), std::fabs(out[j].v - v)) <= cfg.duplicate_distance) {
            if (res < out[j].residual) out[j] = {u, v, q.world_position(u, v), res};
            return;
        }
    }
    if (count < max_out)
        out[count++] = {u, v, q.world_position(u, v), res};
    else
        ++st.dropped;
}

// Near a fold two solutions lie close together, about along the direction e that the law's
// Jacobian nearly annihilates; their v are a near-double root of the resultant, which rounding
// merges or turns complex (measured: pairs 6e-6 to 4e-5 apart in (u, v) lost one of the two), so
// the candidates hold only one. For a solution x near a fold, the fold's middle along e is where
// det J(x + t e) vanishes (one secant step from x gives t_m), and the twin lies near x + 2 t_m e:
// Newton's method from there (and from 1.5 and 3 t_m, as the fold is curved) keeps a distinct
// admissible solution.
void fold_twins(const LocalVertex &q, int iterations, const SolverConfig &cfg, VertexSolution *out, int max_out,
                int &count, SolveStats &st) {
    const int found = count;
    for (int i = 0; i < found; ++i) {
        const double u0 = out[i].u, v0 = out[i].v;
        Vec3 s1, s2;
        const Vec3 n0 = normalize(q.normal(u0, v0));
        orthonormal_basis(n0, s1, s2);
        double f[2], J[2][2], e[2];
        if (!law_system(q, u0, v0, s1, s2, f, J) || !(near_null(J, e) < kFoldSingularity)) continue;
        auto det_at = [&](double t, double &d) {
            double ff[2], JJ[2][2];
            if (!law_system(q, u0 + t * e[0], v0 + t * e[1], s1, s2, ff, JJ)) return false;
            d = JJ[0][0] * JJ[1][1] - JJ[0][1] * JJ[1][0];
            return true;
        };
        constexpr double h = 1e-6;
        double d0, dp, dm;
        if (!det_at(0.0, d0) || !det_at(h, dp) || !det_at(-h, dm) || !(std::fabs(dp - dm) > 0.0)) continue;
        const double tm = -d0 * 2.0 * h / (dp - dm);
        if (!std::isfinite(tm) || std::fabs(tm) > 0.1) continue;
        for (const double k : {2.0, 1.5, 3.0})
            offer(q, u0 + k * tm * e[0], v0 + k * tm * e[1], iterations, cfg, out, max_out, count, st, Polish::settled);
    }
}

// Sorts out[0..count) by v, then u, and counts them as accepted.
int sort_solutions(VertexSolution *out, int count, SolveStats &st) {
    std::sort(out, out + count, [](const VertexSolution &x, const VertexSolution &y) {
        return x.v < y.v || (x.v == y.v && x.u < y.u);
    });
    st.accepted += count;
    return count;
}

// Polishes, validates and de-duplicates candidates into `out`, then looks for the twins of
// solutions near a fold.
int finish(const LocalVertex &q, const CandidateList &cands, int iterations, const SolverConfig &cfg,
           VertexSolution *out, int max_out, SolveStats &st) {
    int count = 0;
    for (int i = 0; i < cands.count; ++i)
        offer(q, cands.items[i].u, cands.items[i].v, iterations, cfg, out, max_out, count, st, Polish::settle);
    fold_twins(q, iterations, cfg, out, max_out, count, st);
    return sort_solutions(out, count, st);
}

// Barycentric coordinates of the point where line a + t d meets the triangle's plane.
bool line_plane_candidate(const LocalVertex &q, Candidate &c) {
    const double denom = dot(q.d, q.g);
    if (!(std::fabs(denom) > 0.0)) return false;
    const double t = -dot(q.a, q.g) / denom;
    const Vec3 x = q.a + t * q.d;
    // Solve x = u e1 + v e2 in the least-squares sense (x lies in the plane).
    const double e11 = dot(q.e1, q.e1), e12 = dot(q.e1, q.e2), e22 = dot(q.e2, q.e2);
    const double r1 = dot(x, q.e1), r2 = dot(x, q.e2);
    const double det = e11 * e22 - e12 * e12;
    c = {(e22 * r1 - e12 * r2) / det, (e11 * r2 - e12 * r1) / det};
    return std::isfinite(c.u) && std::isfinite(c.v);
}

// How the interpolated normal enters the polynomials (see choose_normal_models).
enum class NormalModel {
    exact,       // n(u, v) as given
    projective,  // exact direction, through a projective change of barycentrics
    unit,        // interpolated unit vertex normals: exact only for parallel normals
};

// Vertex normals of q, their lengths, and the largest distance between their unit directions.
struct NormalSummary {
    Vec3 n[3];
    double length[3];
    Vec3 unit[3];
    double spread, lmin, lmax;
};

NormalSummary summarize_normals(const LocalVertex &q) {
    NormalSummary s;
    s.n[0] = q.n0;
    s.n[1] = q.n0 + q.dn1;
    s.n[2] = q.n0 + q.dn2;
    const double l0 = dot(s.n[0], s.n[0]), l1 = dot(s.n[1], s.n[1]), l2 = dot(s.n[2], s.n[2]);
    if (std::max(l0, std::max(l1, l2)) <= std::min(l0, std::min(l1, l2)) * (1.0 + 1e-12)) {
        // Equal lengths (every mesh with unit normals): the exact model; nothing else is needed.
        s.spread = 0.0;
        s.lmin = s.lmax = 1.0;
        return s;
    }
    for (int i = 0; i < 3; ++i) {
        s.length[i] = norm(s.n[i]);
        s.unit[i] = (1.0 / s.length[i]) * s.n[i];
    }
    s.spread = std::max(norm(s.unit[1] - s.unit[0]), std::max(norm(s.unit[2] - s.unit[0]), norm(s.unit[2] - s.unit[1])));
    s.lmin = std::min(s.length[0], std::min(s.length[1], s.length[2]));
    s.lmax = std::max(s.length[0], std::max(s.length[1], s.length[2]));
    return s;
}

// Parallel normals of different lengths give n(u, v) = s(u, v) m with s linear: a factor shared
// by every constraint, so the resultant vanishes identically, and nearly so for nearly parallel
// normals. Equal lengths (the usual mesh) or clearly non-parallel normals: the exact model.
// Exactly parallel: unit normals, which is then exact. Nearly parallel with unequal lengths:
// both the projective model (exact, but for distant endpoints its position numerators are nearly
// a s'(u', v'), a shared factor of the same kind) and the unit model (no shared factor; its
// normal direction is off by about the spread, which the exact polish removes); the union of
// their candidates is taken.
int choose_normal_models(const NormalSummary &ns, NormalModel *models) {
    if (ns.lmax <= ns.lmin * (1.0 + 1e-12) || ns.spread >= 1e-3) {
        models[0] = NormalModel::exact;
        return 1;
    }
    if (ns.spread <= 1e-12) {
        models[0] = NormalModel::unit;
        return 1;
    }
    models[0] = NormalModel::projective;
    models[1] = NormalModel::unit;
    return 2;
}

// Appends to `cands` the (u, v) candidates of the polynomial system of q, in q's barycentrics.
void collect_candidates(const LocalVertex &q, const NormalSummary &ns, NormalModel model, const SolverConfig &cfg,
                        CandidateList &cands, SolveStats &st) {
    const Vec3 xc = q.position(1.0 / 3.0, 1.0 / 3.0);
    const double la = norm(q.a - xc), lb = norm(q.b - xc);
    const double ld = norm(q.d);
    const double margin = cfg.domain_margin;
    const int stage = cfg.stop_after_stage;

    // The projective change of barycentrics (u, v) -> (u', v') has beta' proportional to
    // diag(|n_i|) beta. It maps the triangle onto itself and the interpolated normal onto the one
    // interpolated from unit vertex normals m_i, up to a positive factor (the law needs only its
    // direction): sum n_i beta_i = sum m_i |n_i| beta_i ~ sum m_i beta'_i. Positions become
    // x = sum p_i w_i beta'_i / sum w_i beta'_i with w_i = 1/|n_i|; every constraint is homogeneous
    // in a - x and b - x, so their numerators (linear in u', v') serve.
    const bool projective = model == NormalModel::projective;
    const Vec3 *nv = ns.n;
    double w[3] = {1.0, 1.0, 1.0};
    Vec3 m[3] = {ns.n[0], ns.n[1], ns.n[2]};
    if (model != NormalModel::exact)
        for (int i = 0; i < 3; ++i) m[i] = ns.unit[i];
    if (projective)
        for (int i = 0; i < 3; ++i) w[i] = ns.lmin / ns.length[i];
    const VPoly2<1> Nv = VPoly2<1>::affine(m[0], m[1] - m[0], m[2] - m[0]);
    auto numerator = [&](const Vec3 &end, double scale) {
        // sum_i (end - p_i) w_i beta'_i, divided by a constant so that coefficients stay O(1)
        // whatever the endpoint distance.
        const Vec3 c0 = w[0] * end, c1 = w[1] * (end - q.e1), c2 = w[2] * (end - q.e2);
        VPoly2<1> d = VPoly2<1>::affine(c0, c1 - c0, c2 - c0);
        d *= 1.0 / scale;
        return d;
    };
    const VPoly2<1> dp = numerator(q.a, la), dn = numerator(q.b, lb);
    const int first = cands.count;

    if (q.reflect && ld <= 1e-7 * std::min(la, lb)) {
        // Coincident endpoints (a light at the camera): the plane of incidence is undefined and
        // coplanarity vanishes identically. Reflection back to the endpoint means n || (a - x),
        // i.e. ((a - x) x n) . s = 0 for the two directions s spanning the plane normal to a - x_c.
        Vec3 s1, s2;
        orthonormal_basis(normalize(q.a - xc), s1, s2);
        const VPoly2<2> c = cross(dp, Nv);
        const Poly2<2> q1 = dot(c, s1), q2 = dot(c, s2);
        // Both must vanish at a solution: a sign-definite one excludes the triangle.
        if (cfg.exclusion_test &&
            (sign_certain_on_triangle(q1, margin, 1.0) || sign_certain_on_triangle(q2, margin, 1.0) || cone_excludes(q))) {
            ++st.excluded;
            return;
        }
        if (stage <= 1) {
            st.sink += q1.c[0][0] + q2.c[0][0];
            return;
        }
        if (!eliminate(q1, q2, margin, stage, cands, st)) ++st.degenerate;
    } else {
        const Vec3 dhat = (1.0 / ld) * q.d;
        // All vertex normals parallel to b - a: every point is coplanar with a, b and its normal,
        // so coplanarity vanishes identically. The only solution is where line ab meets the plane
        // (normal incidence along the shared normal, for R and T alike).
        bool normals_along_d = true;
        for (int i = 0; i < 3; ++i) normals_along_d = normals_along_d && norm(cross(nv[i], dhat)) <= 1e-12 * norm(nv[i]);
        if (normals_along_d) {
            Candidate c;
            if (stage >= 4 && line_plane_candidate(q, c)) cands.push(c.u, c.v);
            return;  // already in q's own barycentrics
        }
        // Coplanarity, endpoint difference form: ((a - x) x (b - a)) . n = 0 (degree 2).
        const Poly2<2> C = dot(cross(dp, dhat), Nv);
        // Every admissible path is coplanar, so a coplanarity polynomial of one sign over the
        // (grown) triangle proves there is none: about ten flops more than building C, and it
        // ends most caustic queries before the expensive polynomial is formed. The cone test
        // (law.hpp) ends most of the remaining glint queries (tiny triangles, far endpoints).
        if (cfg.exclusion_test && (sign_certain_on_triangle(C, margin, 1.0) || cone_excludes(q))) {
            ++st.excluded;
            return;
        }
        if (q.reflect) {
            // Product form (degree 4) with tangent t = n x e. On the coplanarity curve it equals
            // (e . m(x)) times the in-plane law, where m(x) is the unit normal of the plane through
            // a, b and x; every m(x) is perpendicular to b - a. So e is taken as m at the centroid,
            // and when m swings too far over the triangle (|e . m| < 0.7 at a vertex, or line ab
            // pierces the triangle's projection) a second pass uses e2 = dhat x e, which makes
            // max(|e . m|, |e2 . m|) >= 1/sqrt(2) everywhere. The union of passes is complete.
            Vec3 e1 = cross(q.a - xc, dhat);
            bool two_pass = false;
            if (norm(e1) <= 1e-9 * la) {
                Vec3 t;
                orthonormal_basis(dhat, e1, t);
                two_pass = true;
            } else {
                e1 = normalize(e1);
                const Vec3 pv[3] = {Vec3{}, q.e1, q.e2};
                Vec3 s, t;
                orthonormal_basis(dhat, s, t);
                double px[3], py[3];
                for (int j = 0; j < 3; ++j) {
                    const Vec3 mj = cross(q.a - pv[j], dhat);
                    const double ml = norm(mj);
                    if (!(ml > 1e-9 * la) || std::fabs(dot(e1, mj)) < 0.7 * ml) two_pass = true;
                    px[j] = dot(pv[j] - q.a, s);
                    py[j] = dot(pv[j] - q.a, t);
                }
                // Does the projection of the triangle along b - a contain the line's trace?
                double wz[3];
                for (int j = 0; j < 3; ++j) {
                    const int k = (j + 1) % 3;
                    wz[j] = px[j] * py[k] - py[j] * px[k];
                }
                if ((wz[0] >= 0 && wz[1] >= 0 && wz[2] >= 0) || (wz[0] <= 0 && wz[1] <= 0 && wz[2] <= 0)) two_pass = true;
            }
            const int passes = two_pass ? 2 : 1;
            for (int pass = 0; pass < passes; ++pass) {
                const Vec3 e = pass == 0 ? e1 : normalize(cross(dhat, e1));
                const VPoly2<1> t = cross(Nv, e);
                const Poly2<4> P = dot(dp, Nv) * dot(dn, t) + dot(dp, t) * dot(dn, Nv);
                if (stage <= 1) {
                    st.sink += P.c[0][0] + C.c[0][0];
                    continue;
                }
                if (!eliminate(C, P, margin, stage, cands, st)) ++st.degenerate;
            }
        } else {
            // Square form summed over an orthonormal basis (METHOD.md 3.1, "combine choices"):
            // eta_a^2 |d_b|^2 |d_a x n|^2 - eta_b^2 |d_a|^2 |d_b x n|^2 = 0 (degree 6). Summing the
            // squared projections over all three axes makes it the squared Snell magnitude law,
            // which never vanishes for the wrong reason (a single projection b does whenever b
            // lies in the plane of incidence).
            const VPoly2<2> an = cross(dp, Nv), bn = cross(dn, Nv);
            const Poly2<6> S = (q.eta_a * q.eta_a) * (dot(dn, dn) * dot(an, an)) -
                               (q.eta_b * q.eta_b) * (dot(dp, dp) * dot(bn, bn));
            if (stage <= 1) {
                st.sink += S.c[0][0] + C.c[0][0];
                return;
            }
            if (!eliminate(C, S, margin, stage, cands, st)) ++st.degenerate;
        }
    }
    if (projective)
        for (int i = first; i < cands.count; ++i) {  // back to q's own barycentrics
            Candidate &c = cands.items[i];
            const double s = w[0] * (1.0 - c.u - c.v) + w[1] * c.u + w[2] * c.v;
            c = {w[1] * c.u / s, w[2] * c.v / s};
        }
}

// The same query restricted to the sub-triangle with corners c[0..2] (barycentrics of q). The
// interpolated normal field restricted to a sub-triangle is the one interpolated from its corner
// normals, so the sub-problem is exact; sides and indices are inherited, not recomputed.
LocalVertex sub_vertex(const LocalVertex &q, const Candidate (&c)[3]) {
    LocalVertex s = q;
    const Vec3 p0 = q.position(c[0].u, c[0].v);
    const Vec3 e1 = q.position(c[1].u, c[1].v) - p0, e2 = q.position(c[2].u, c[2].v) - p0;
    const double scale = std::max(norm(e1), std::max(norm(e2), norm(e2 - e1)));
    const double inv = 1.0 / scale;
    s.origin = q.world_position(c[0].u, c[0].v);
    s.scale = q.scale * scale;
    s.e1 = inv * e1;
    s.e2 = inv * e2;
    const Vec3 n0 = q.normal(c[0].u, c[0].v);
    s.n0 = n0;
    s.dn1 = q.normal(c[1].u, c[1].v) - n0;
    s.dn2 = q.normal(c[2].u, c[2].v) - n0;
    s.a = inv * (q.a - p0);
    s.b = inv * (q.b - p0);
    s.d = inv * q.d;
    return s;
}

// Endpoints much closer to the triangle than its size make the constraint polynomials vary over
// a scale far below the domain's, and their roots lose every digit (measured: an endpoint 3e-3 of
// the triangle's size away gave a root 0.03 off). Such triangles are cut, recursively, until
// every piece is at most kNearRatio times its distance from both endpoints (or the depth limit is
// reached); pieces far from the endpoints stay large. Each cut bisects the piece's longest edge,
// so that a needle (one vertex far from the other two) becomes well-shaped pieces after a few
// cuts and the count grows like the log of the size ratio for every shape: splitting in four
// keeps a needle's shape, and a triangle 1.3e8 long and 0.5 wide with an endpoint 2 from its
// narrow end took 522166 pieces and 1.6 s. Typical rendering queries never split. Two cuts halve
// a piece's size, so kMaxSplitDepth bisections reach 2^-16 of the triangle; kMaxSplitPieces
// bounds the work of any one query (beyond it pieces are no longer cut, and the query is counted
// in SolveStats::truncated).
constexpr double kNearRatio = 4.0;
constexpr int kMaxSplitDepth = 32;
constexpr int kMaxSplitPieces = 4096;

int solve_polynomial(const LocalVertex &q, const SolverConfig &cfg, VertexSolution *out, int max_out,
                     SolveStats &st) {
    CandidateList cands;
    struct Piece {
        Candidate c[3];
        int depth;
    };
    constexpr int kStack = kMaxSplitDepth + 2;  // depth-first, one piece popped for two pushed
    Piece stack[kStack];
    int top = 0, pieces = 0;
    bool budget_hit = false;
    stack[top++] = {{{0.0, 0.0}, {1.0, 0.0}, {0.0, 1.0}}, 0};
    // Candidates of one piece, under every normal model it needs, in the piece's barycentrics.
    auto collect_piece = [&](const LocalVertex &s) {
        const NormalSummary ns = summarize_normals(s);
        NormalModel models[2];
        const int nmodels = choose_normal_models(ns, models);
        for (int k = 0; k < nmodels; ++k) collect_candidates(s, ns, models[k], cfg, cands, st);
    };
    {
        // Fast accept without square roots: the radius about the centroid is below the longest
        // edge, so |end - centroid|^2 >= (1 + 1/kNearRatio)^2 |edge|^2 means no split.
        const Vec3 c = q.position(1.0 / 3.0, 1.0 / 3.0);
        const Vec3 e3 = q.e2 - q.e1;
        const double size2 = std::max(dot(q.e1, q.e1), std::max(dot(q.e2, q.e2), dot(e3, e3)));
        const double k = (1.0 + 1.0 / kNearRatio) * (1.0 + 1.0 / kNearRatio);
        if (std::min(dot(q.a - c, q.a - c), dot(q.b - c, q.b - c)) >= k * size2) {
            collect_piece(q);
            top = 0;
        }
    }
    while (top > 0) {
        const Piece pc = stack[--top];
        const bool root_piece = pc.depth == 0;
        const Vec3 p[3] = {q.position(pc.c[0].u, pc.c[0].v), q.position(pc.c[1].u, pc.c[1].v),
                           q.position(pc.c[2].u, pc.c[2].v)};
        const Vec3 center = (1.0 / 3.0) * (p[0] + p[1] + p[2]);
        const double radius = std::max(norm(p[0] - center), std::max(norm(p[1] - center), norm(p[2] - center)));
        const double l01 = norm(p[1] - p[0]), l12 = norm(p[2] - p[1]), l20 = norm(p[0] - p[2]);
        const double size = std::max(l01, std::max(l12, l20));
        const double dist = std::min(norm(q.a - center), norm(q.b - center)) - radius;
        if (pc.depth < kMaxSplitDepth && size > kNearRatio * std::max(dist, 0.0)) {
            if (++pieces <= kMaxSplitPieces) {
                const int e = (l01 >= l12 && l01 >= l20) ? 0 : (l12 >= l20 ? 1 : 2);
                const Candidate &ca = pc.c[e], &cb = pc.c[(e + 1) % 3], &cc = pc.c[(e + 2) % 3];
                const Candidate mid{0.5 * (ca.u + cb.u), 0.5 * (ca.v + cb.v)};
                stack[top++] = {{ca, mid, cc}, pc.depth + 1};
                stack[top++] = {{mid, cb, cc}, pc.depth + 1};
                continue;
            }
            budget_hit = true;
        }
        if (root_piece) {
            collect_piece(q);
            continue;
        }
        const int first = cands.count;
        collect_piece(sub_vertex(q, pc.c));
        for (int i = first; i < cands.count; ++i) {  // sub-triangle barycentrics -> q's
            Candidate &c = cands.items[i];
            const double b0 = 1.0 - c.u - c.v;
            c = {b0 * pc.c[0].u + c.u * pc.c[1].u + c.v * pc.c[2].u, b0 * pc.c[0].v + c.u * pc.c[1].v + c.v * pc.c[2].v};
        }
    }
    if (cfg.stop_after_stage < 4) return 0;
    if (cands.overflow || budget_hit) ++st.truncated;
    return finish(q, cands, cfg.polish_iterations, cfg, out, max_out, st);
}

// The exclusion test of collect_candidates for the Newton baseline (exact normal model, whole
// triangle), so that both methods skip the same provably empty queries.
bool proven_empty(const LocalVertex &q, const SolverConfig &cfg) {
    const Vec3 xc = q.position(1.0 / 3.0, 1.0 / 3.0);
    const double la = norm(q.a - xc), lb = norm(q.b - xc), ld = norm(q.d);
    const VPoly2<1> X = VPoly2<1>::affine(Vec3{}, q.e1, q.e2);
    const VPoly2<1> Nv = VPoly2<1>::affine(q.n0, q.dn1, q.dn2);
    VPoly2<1> dp = constant_minus(q.a, X);
    dp *= 1.0 / la;
    if (q.reflect && ld <= 1e-7 * std::min(la, lb)) {
        Vec3 s1, s2;
        orthonormal_basis(normalize(q.a - xc), s1, s2);
        const VPoly2<2> c = cross(dp, Nv);
        return sign_certain_on_triangle(dot(c, s1), cfg.domain_margin, 1.0) ||
               sign_certain_on_triangle(dot(c, s2), cfg.domain_margin, 1.0);
    }
    return sign_certain_on_triangle(dot(cross(dp, (1.0 / ld) * q.d), Nv), cfg.domain_margin, 1.0) || cone_excludes(q);
}

int solve_newton(const LocalVertex &q, const SolverConfig &cfg, VertexSolution *out, int max_out, SolveStats &st) {
    if (cfg.exclusion_test && proven_empty(q, cfg)) {
        ++st.excluded;
        return 0;
    }
    // seed by seed: any number of seeds without a buffer (the boundary bounds newton_seeds)
    const SeedGrid seeds(cfg.newton_seeds);
    int count = 0;
    for (std::int64_t i = 0; i < seeds.size(); ++i) {
        double u, v;
        seeds.seed(i, u, v);
        offer(q, u, v, cfg.newton_iterations, cfg, out, max_out, count, st);
    }
    return sort_solutions(out, count, st);
}

}  // namespace

int solve_vertex(char type, const Triangle &tri, const Vec3 &a, const Vec3 &b, const SolverConfig &cfg,
                 std::span<VertexSolution> out_span, SolveStats *stats) {
    VertexSolution *out = out_span.data();
    const int max_out = static_cast<int>(out_span.size());
    SolveStats local;
    SolveStats &st = stats ? *stats : local;
    ++st.queries;
    LocalVertex q;
    if (!make_local_vertex(type, tri, a, b, q)) {
        ++st.side_rejected;
        return 0;
    }
    if (cfg.method == Method::newton) return solve_newton(q, cfg, out, max_out, st);
    return solve_polynomial(q, cfg, out, max_out, st);
}

}  // namespace specpoly
