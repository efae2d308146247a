#include "specpoly/solver/pair.hpp"

#include <algorithm>
#include <cmath>
#include <type_traits>
#include <vector>

#include "specpoly/math/cone.hpp"
#include "specpoly/math/constants.hpp"
#include "specpoly/math/rounding.hpp"
#include "specpoly/polynomial/bernstein.hpp"
#include "specpoly/solver/mapping.hpp"
#include "specpoly/solver/sqrt_poly.hpp"

namespace specpoly {

namespace {

// Each child piece is tested on its triangle grown by this fraction about its centroid.
constexpr double kGrow = 0.1;
// A point in a piece's local coordinates counts as inside it within this slack (the coordinates
// come from Newton steps and interval enclosures computed in double, relative to a piece of
// size 1): the interval Newton test and Newton's method on a piece agree on what "inside" is.
constexpr double kPieceSlack = 1e-9;

double l1(const Vec3 &v) { return std::fabs(v.x) + std::fabs(v.y) + std::fabs(v.z); }
template <int D>
double l1(const Poly2<D> &p) {
    return p.abs_sum(1.0, 1.0);
}
template <int D>
double l1(const VPoly2<D> &p) {
    return l1(p.x) + l1(p.y) + l1(p.z);
}

// The image test without dividing by kappa: a point of the piece can map into triangle 2
// (grown), forwards, only where kappa, the three barycentric numerators and the ray parameter's
// numerator share one sign (each ratio >= 0). Two of them of certain and opposite signs exclude
// the piece even where kappa may vanish (a ray nearly parallel to triangle 2): the image then
// escapes to infinity, where one barycentric tends to +inf and another to -inf, and their
// numerators keep opposite signs across kappa = 0. r[i] with tolerances t[i].
bool signs_conflict(const Range *r, const double *t, int n) {
    bool pos = false, neg = false;
    for (int i = 0; i < n; ++i) {
        pos = pos || r[i].lo > t[i];
        neg = neg || r[i].hi < -t[i];
    }
    return pos && neg;
}

// The regular-interval-Jacobian test: det [fu fv; gu gv] keeps one sign for every choice of
// entries in their ranges (each entry appears once, so interval arithmetic is exact here).
bool jacobian_regular(Range fu, Range fv, Range gu, Range gv) {
    const Range det = fu * gv - fv * gu;
    return det.lo > 0.0 || det.hi < 0.0;
}

// Bounds of the Jacobian of (C, L) in a piece's coordinates over the piece.
struct JacobianBounds {
    Range cu, cv, lu, lv;
};

// M = J^-1 (false when J is singular or not finite).
bool precondition(const double (&J)[2][2], double (&M)[2][2]) {
    const double det = J[0][0] * J[1][1] - J[0][1] * J[1][0];
    if (!(std::fabs(det) > 0.0) || !std::isfinite(det)) return false;
    M[0][0] = J[1][1] / det;
    M[0][1] = -J[0][1] / det;
    M[1][0] = -J[1][0] / det;
    M[1][1] = J[0][0] / det;
    for (auto &row : M)
        for (double x : row)
            if (!std::isfinite(x)) return false;
    return true;
}

// The interval Newton test (Moore 1966; Neumaier, "Interval methods for systems of equations",
// 1990, ch. 5) on a piece with a regular interval Jacobian: every root x of F in the piece
// satisfies x - c in -[J]^-1 F(c) by the mean value theorem (the piece is convex), enclosed here
// by Cramer's rule in interval arithmetic. Returns -1 when that enclosure misses the piece (no
// root), 1 when it lies inside it (exactly one root: Brouwer), 0 otherwise.
int interval_newton(const JacobianBounds &J, const double f[2]) {
    const Range det = J.cu * J.lv - J.cv * J.lu;
    const Range inv{1.0 / det.hi, 1.0 / det.lo};
    const Range f0{f[0], f[0]}, f1{f[1], f[1]};
    const Range x1 = (J.lv * f0 - J.cv * f1) * inv, x2 = (J.cu * f1 - J.lu * f0) * inv;
    const double c = 1.0 / 3.0, slack = kPieceSlack;
    const double alo = c - x1.hi, ahi = c - x1.lo, blo = c - x2.hi, bhi = c - x2.lo;
    if (!(ahi >= -slack && bhi >= -slack && alo + blo <= 1.0 + slack)) return -1;
    return (alo > 0.0 && blo > 0.0 && ahi + bhi < 1.0) ? 1 : 0;
}

// Triangle 1 grown by the domain margin m: the root piece of every search.
void root_corners(double m, double (&c)[3][2]) {
    const double r[3][2] = {{-m, -m}, {1.0 + 2.0 * m, -m}, {-m, 1.0 + 2.0 * m}};
    for (int j = 0; j < 3; ++j) {
        c[j][0] = r[j][0];
        c[j][1] = r[j][1];
    }
}

// A search starts on the whole triangle when the part a domain box would give it covers more than
// this fraction of its edge: a piece that large is split as often as the whole.
constexpr double kWholeRoot = 0.75;

// The root piece of a search of triangle 1 (corners c) and its depth: the triangle grown by the
// domain margin m (depth 0), or, given a box that holds every admissible first vertex (UvBox),
// the part {u >= u0, v >= v0, (u - u0) + (v - v0) <= s} of that triangle that covers the box grown
// by m and 1% of its size (so that a root on the box's edge lies inside the piece). Its depth is
// that of the 4-splits of the whole whose pieces are of its size, so that the depth limit and
// grazing_due see sizes as a search of the whole would.
int search_root(const UvBox *box, double m, double (&c)[3][2]) {
    root_corners(m, c);
    if (!box) return 0;
    const double w = box->u_hi - box->u_lo, h = box->v_hi - box->v_lo;
    if (!(w >= 0.0 && h >= 0.0) || !std::isfinite(w + h)) return 0;
    const double pad = m + 0.01 * (w + h);
    const double u0 = std::max(-m, box->u_lo - pad), v0 = std::max(-m, box->v_lo - pad);
    const double s = std::min((box->u_hi + pad - u0) + (box->v_hi + pad - v0), 1.0 + m - u0 - v0);
    if (!(s > 0.0) || s > kWholeRoot) return 0;
    const double r[3][2] = {{u0, v0}, {u0 + s, v0}, {u0, v0 + s}};
    std::copy(&r[0][0], &r[0][0] + 6, &c[0][0]);
    return std::clamp(static_cast<int>(std::floor(std::log2(1.0 / s))), 0, kPairMaxDepth - 1);
}

// (u1, v1) of the point with local coordinates (a, b) in the piece with corners c.
void piece_point(const double (&c)[3][2], double a, double b, double &u, double &v) {
    u = c[0][0] + a * (c[1][0] - c[0][0]) + b * (c[2][0] - c[0][0]);
    v = c[0][1] + a * (c[1][1] - c[0][1]) + b * (c[2][1] - c[0][1]);
}

// A piece of a triangle: corners in its (u, v) and its depth.
struct Piece {
    double c[3][2];
    int depth;
};

// Pushes the four children of p (its corners and edge midpoints) onto stack[top..top + 4).
void push_children(const Piece &p, Piece *stack, int &top) {
    const double(&k)[3][2] = p.c;
    double mid[3][2];
    for (int j = 0; j < 2; ++j) {
        mid[0][j] = 0.5 * (k[0][j] + k[1][j]);
        mid[1][j] = 0.5 * (k[1][j] + k[2][j]);
        mid[2][j] = 0.5 * (k[2][j] + k[0][j]);
    }
    const int d = p.depth + 1;
    stack[top++] = Piece{{{k[0][0], k[0][1]}, {mid[0][0], mid[0][1]}, {mid[2][0], mid[2][1]}}, d};
    stack[top++] = Piece{{{mid[0][0], mid[0][1]}, {k[1][0], k[1][1]}, {mid[1][0], mid[1][1]}}, d};
    stack[top++] = Piece{{{mid[2][0], mid[2][1]}, {mid[1][0], mid[1][1]}, {k[2][0], k[2][1]}}, d};
    stack[top++] = Piece{{{mid[1][0], mid[1][1]}, {mid[2][0], mid[2][1]}, {mid[0][0], mid[0][1]}}, d};
}

// q with triangle 1 replaced by the piece with corners c (positions and normals are affine in
// the barycentrics, so this is exact): its polynomials in the piece's own coordinates.
ChainQuery sub_query(const ChainQuery &q, const double (&c)[3][2]) {
    ChainQuery s = q;
    const double du1 = c[1][0] - c[0][0], dv1 = c[1][1] - c[0][1];
    const double du2 = c[2][0] - c[0][0], dv2 = c[2][1] - c[0][1];
    s.p0[0] = q.position(0, c[0][0], c[0][1]);
    s.e1[0] = du1 * q.e1[0] + dv1 * q.e2[0];
    s.e2[0] = du2 * q.e1[0] + dv2 * q.e2[0];
    s.n0[0] = q.normal(0, c[0][0], c[0][1]);
    s.dn1[0] = du1 * q.dn1[0] + dv1 * q.dn2[0];
    s.dn2[0] = du2 * q.dn1[0] + dv2 * q.dn2[0];
    return s;
}

// The exactly scattered direction at vertex 1 of q at (u1, v1), traced into triangle 2's plane:
// (u2, v2) and whether the ray runs forwards. False where it is undefined (total internal
// reflection, a ray parallel to the plane). A refraction has two roots of its law: `mirrored`
// false takes the one across the shading plane from the start, true the one on the start's
// side (admissible where it crosses the geometric plane, METHOD.md section 2).
bool trace_second(const ChainQuery &q, double u1, double v1, double &u2, double &v2, bool mirrored = false) {
    const Vec3 x1 = q.position(0, u1, v1), n = q.normal(0, u1, v1);
    const Vec3 d = x1 - q.a;
    Vec3 dir;
    if (q.reflect[0]) {
        dir = dot(n, n) * d - 2.0 * dot(d, n) * n;
    } else {
        const Vec3 i = normalize(d), m = normalize(n);
        const double c = dot(i, m), er = q.eta_prev[0] / q.eta_next[0];
        const double k = 1.0 - er * er * (1.0 - c * c);
        if (!(k >= 0.0)) return false;
        dir = er * i + (((c >= 0.0) != mirrored ? 1.0 : -1.0) * std::sqrt(k) - er * c) * m;
    }
    const Vec3 f1 = q.e1[1], f2 = q.e2[1];
    const double kappa = -dot(dir, cross(f1, f2));
    if (!(std::fabs(kappa) > 0.0)) return false;
    const Vec3 r = x1 - q.p0[1];
    u2 = -dot(dir, cross(r, f2)) / kappa;
    v2 = dot(dir, cross(r, f1)) / kappa;
    return std::isfinite(u2) && std::isfinite(v2);
}

// Errors of the mapping from the direction's: kappa, u~, v~, N2 and x3 - x2 (times kappa), given
// the computed sizes of kappa, u~, v~, N2, x3 - x2.
struct MapErrors {
    ME kappa, u, v, n2, next2;
};
MapErrors map_errors(const ChainQuery &qs, ME dir, double mk, double mu, double mv, double mn, double mx) {
    MapErrors r;
    const VPoly2<1> rr = VPoly2<1>::affine(qs.p0[0] - qs.p0[1], qs.e1[0], qs.e2[0]);
    const double lr = l1(rr);
    r.kappa = sized(mul(dir, exact(l1(cross(qs.e1[1], qs.e2[1])))), mk);
    r.u = sized(mul(dir, exact(lr * l1(qs.e2[1]))), mu);
    r.v = sized(mul(dir, exact(lr * l1(qs.e1[1]))), mv);
    r.n2 = sized(add(add(mul(r.kappa, exact(l1(qs.n0[1]))), mul(r.u, exact(l1(qs.dn1[1])))),
                     mul(r.v, exact(l1(qs.dn2[1])))),
                 mn);
    r.next2 = sized(add(add(mul(r.kappa, exact(l1(qs.b - qs.p0[1]))), mul(r.u, exact(l1(qs.e1[1])))),
                        mul(r.v, exact(l1(qs.e2[1])))),
                    mx);
    return r;
}

// Error of C2 = ((-d~) x (x3 - x1)) . N2.
ME coplanarity_error(ME dir, ME span, ME n2) { return mul(mul(dir, span), n2); }

// Error of the product law (prev . N)(X . t) + (prev . t)(X . N), t = N x e, |e| = 1.
ME product_law_error(ME dir, ME n2, ME x2, double le) {
    const ME t = mul(n2, exact(le));
    return add(mul(mul(dir, n2), mul(x2, t)), mul(mul(dir, t), mul(x2, n2)));
}

// Error of the squared law ep^2 |X|^2 |d~ x N|^2 - en^2 |d~|^2 |X x N|^2, given the computed
// sizes of the cross products (small near normal incidence, and the law with them).
ME square_law_error(ME dir, ME n2, ME x2, double ep, double en, double mpn, double mxn) {
    const ME pn = sized(mul(dir, n2), mpn), xn = sized(mul(x2, n2), mxn);
    return add(mul(exact(ep * ep), mul(mul(x2, x2), mul(pn, pn))), mul(exact(en * en), mul(mul(dir, dir), mul(xn, xn))));
}

// --- Reflection at vertex 1 (RR, RT): the mapping is exactly rational. ---------------------------

// A tangent for the product law at vertex 2: the normal of the plane of incidence at the piece's
// centroid (any tangent is certified; this one keeps the law's root regular).
Vec3 centroid_tangent(const ChainQuery &qs) {
    Vec3 e{0.0, 0.0, 1.0};
    double u2, v2;
    const Vec3 xc = qs.position(0, 1.0 / 3.0, 1.0 / 3.0);
    if (trace_second(qs, 1.0 / 3.0, 1.0 / 3.0, u2, v2)) {
        const Vec3 x2 = qs.position(1, u2, v2);
        e = cross(xc - x2, qs.b - x2);
        if (!(norm(e) > 1e-8 * norm(xc - x2) * norm(qs.b - x2))) {
            Vec3 t1, t2;
            orthonormal_basis(normalize(qs.normal(1, u2, v2)), t1, t2);
            e = t1;
        }
    }
    return normalize(e);
}

// The mapping of a piece with a reflection first, the numerators of its image's barycentrics
// (grown by margin) and of the ray parameter, and their rounding bounds.
struct ReflectedPiece {
    ReflectedMapping m;
    ME dir;
    MapErrors me;
    Poly2<4> gu, gv, gw;
    Poly2<1> tn;
    double tk, tu, tv, tw, tt, lspan;

    ReflectedPiece(const ChainQuery &qs, double margin) : m(reflected_mapping(qs)) {
        const VPoly2<1> x1 = VPoly2<1>::affine(qs.p0[0], qs.e1[0], qs.e2[0]);
        const VPoly2<1> n1 = VPoly2<1>::affine(qs.n0[0], qs.dn1[0], qs.dn2[0]);
        const ME d = exact(l1(constant_minus(qs.a, x1))), n = exact(l1(n1));
        // d~ = d |n|^2 - 2 (d . n) n
        dir = sized(add(mul(d, mul(n, n)), mul(exact(2.0), mul(mul(d, n), n))), l1(m.dir));
        me = map_errors(qs, dir, l1(m.kappa), l1(m.u2), l1(m.v2), l1(m.n2), l1(m.next2));
        gu = m.u2 + margin * m.kappa;
        gv = m.v2 + margin * m.kappa;
        gw = (1.0 + margin) * m.kappa - m.u2 - m.v2;
        // t = ((x1 - q0) . (f1 x f2)) / kappa must be positive
        tn = dot(VPoly2<1>::affine(qs.p0[0] - qs.p0[1], qs.e1[0], qs.e2[0]), cross(qs.e1[1], qs.e2[1]));
        tk = tolerance(3, me.kappa, l1(m.kappa));
        tu = tolerance(4, add(me.u, me.kappa), l1(gu));
        tv = tolerance(4, add(me.v, me.kappa), l1(gv));
        tw = tolerance(4, add(add(me.u, me.v), me.kappa), l1(gw));
        tt = tolerance(1, ME{}, 4.0 * l1(tn));
        lspan = l1(constant_minus(qs.b, x1));
    }
};

// r widened by tol and by a relative 1e-12 (the few roundings of building it).
Range padded(Range r, double tol) { return widen(r, tol + 1e-12 * std::max(std::fabs(r.lo), std::fabs(r.hi))); }

// The box of the reflected direction d~ over the piece of R, widened by its rounding bound.
void direction_box(const ReflectedPiece &R, Range (&D)[3]) {
    const Poly2<3> *comp[3] = {&R.m.dir.x, &R.m.dir.y, &R.m.dir.z};
    for (int k = 0; k < 3; ++k) D[k] = padded(Bernstein2<3>(*comp[k]).range(), tolerance(3, R.dir, l1(*comp[k])));
}

template <bool ReflectSecond>
struct ReflectFirst {
    static constexpr int LD = ReflectSecond ? 15 : 22;
    Poly2<8> C;
    Poly2<LD> L;
    JacobianBounds J;  // of M (C, L)
    double M[2][2];
    Range D[3];  // the box of the scattered direction over the piece (for grazing_excluded)

    // False when the piece (qs's triangle 1) provably holds no chain; `unique` when it holds at
    // most one common root of C and L.
    bool examine(const ChainQuery &qs, double margin, bool &unique) {
        unique = false;
        const ReflectedPiece R(qs, margin);
        direction_box(R, D);
        const ReflectedMapping &m = R.m;
        const ME &dir = R.dir;
        const MapErrors &me = R.me;
        // the image must reach triangle 2 (grown by margin), forwards
        const Range rk = Bernstein2<3>(m.kappa).range();
        {
            const Range r[5] = {rk, Bernstein2<4>(R.gu).range(), Bernstein2<4>(R.gv).range(), Bernstein2<4>(R.gw).range(),
                                Bernstein2<1>(R.tn).range()};
            const double t[5] = {R.tk, R.tu, R.tv, R.tw, R.tt};
            if (signs_conflict(r, t, 5)) return false;
        }
        C = coplanarity_at_second(qs, m);
        const Bernstein2<8> bc(C);
        const double tc = tolerance(8, coplanarity_error(dir, exact(R.lspan), me.n2), l1(C));
        if (bc.range().excludes_zero(tc)) return false;
        ME el;
        if constexpr (ReflectSecond) {
            const Vec3 e = centroid_tangent(qs);
            L = product_law_at_second(m, e);
            el = product_law_error(dir, me.n2, me.next2, l1(e));
        } else {
            L = square_law_at_second(qs, m);
            el = square_law_error(dir, me.n2, me.next2, qs.eta_prev[1], qs.eta_next[1], l1(cross(m.dir, m.n2)),
                                  l1(cross(m.next2, m.n2)));
        }
        const Bernstein2<LD> bl(L);
        const double tl = tolerance(LD, el, l1(L));
        if (bl.range().excludes_zero(tl)) return false;
        // Precondition by the inverse Jacobian at the centroid (G = M (C, L) has the same roots):
        // near a root G is close to the identity map, so pieces beside the root are excluded as
        // soon as the quadratic terms are smaller than their distance, instead of surviving along
        // both curves; the Jacobian bounds of G are nearly diagonal, so uniqueness comes early.
        double f0[2], Jc[2][2];
        eval(1.0 / 3.0, 1.0 / 3.0, f0, Jc);
        if (!precondition(Jc, M)) return true;
        const Poly2<LD> G1 = M[0][0] * C + M[0][1] * L, G2 = M[1][0] * C + M[1][1] * L;
        const Bernstein2<LD> b1(G1), b2(G2);
        const double l1g1 = l1(G1), l1g2 = l1(G2);
        if (b1.range().excludes_zero(std::fabs(M[0][0]) * tc + std::fabs(M[0][1]) * tl + tolerance(LD, ME{}, l1g1)))
            return false;
        if (b2.range().excludes_zero(std::fabs(M[1][0]) * tc + std::fabs(M[1][1]) * tl + tolerance(LD, ME{}, l1g2)))
            return false;
        // A derivative's Bernstein coefficients are differences, which cancel the constant
        // term's rounding: their error is that of the conversion, relative to the polynomial.
        Range cu, cv, lu, lv;
        b1.derivative_ranges(cu, cv);
        b2.derivative_ranges(lu, lv);
        const double d1 = 2.0 * LD * tolerance(LD, ME{}, l1g1), d2 = 2.0 * LD * tolerance(LD, ME{}, l1g2);
        J = {widen(cu, d1), widen(cv, d1), widen(lu, d2), widen(lv, d2)};
        unique = jacobian_regular(J.cu, J.cv, J.lu, J.lv);
        return true;
    }

    // (C, L) and their Jacobian at local (al, be) of the last piece examined.
    bool eval(double al, double be, double f[2], double J[2][2]) const {
        eval_with_gradient(C, al, be, f[0], J[0][0], J[0][1]);
        eval_with_gradient(L, al, be, f[1], J[1][0], J[1][1]);
        return true;
    }
    bool centroid_value(double f[2]) const {
        double J2[2][2];
        return eval(1.0 / 3.0, 1.0 / 3.0, f, J2);
    }
};

// --- Refraction at vertex 1 (TT): one square root, kept exact (sqrt_poly.hpp). -------------------

// True when no vector of the box D (componentwise ranges) is a positive multiple of a vector of
// the positive hull of v[0..n): a plane through the origin with every v strictly on one side and
// the whole box strictly on the other separates them. Used where the ray parameter's and the
// image's ratio tests fail because the ray runs nearly parallel to triangle 2 (kappa ~ 0): near
// the critical angle a refracted ray grazes triangle 1, and so a nearly coplanar neighbour.
bool direction_misses(const Range (&D)[3], const Vec3 *v, int n) {
    Vec3 axis, dc{0.5 * (D[0].lo + D[0].hi), 0.5 * (D[1].lo + D[1].hi), 0.5 * (D[2].lo + D[2].hi)};
    for (int i = 0; i < n; ++i) {
        const double l = norm(v[i]);
        if (!(l > 0.0)) return false;
        axis += (1.0 / l) * v[i];
    }
    const double la = norm(axis), ld = norm(dc);
    if (!(la > 0.0)) return false;
    const Vec3 a = (1.0 / la) * axis;
    const Vec3 cand[3] = {a, ld > 0.0 ? (-1.0 / ld) * dc : a, ld > 0.0 ? a - (1.0 / ld) * dc : a};
    double dmax = 0.0;
    for (const Range &r : D) dmax = std::max(dmax, std::max(std::fabs(r.lo), std::fabs(r.hi)));
    for (const Vec3 &w : cand) {
        const double lw = norm(w);
        if (!(lw > 0.0)) continue;
        double vmin = 1.0;
        for (int i = 0; i < n && vmin > 1e-12; ++i) vmin = std::min(vmin, dot(w, v[i]) / (lw * norm(v[i])));
        if (!(vmin > 1e-12)) continue;
        const double w3[3] = {w.x, w.y, w.z};
        double hi = 0.0;
        for (int k = 0; k < 3; ++k) hi += w3[k] > 0.0 ? w3[k] * D[k].hi : w3[k] * D[k].lo;
        if (hi < -1e-12 * lw * dmax) return true;
    }
    return false;
}

// The nine vectors from the corners of qs's triangle 1 to those of triangle 2 grown by margin
// (barycentrics >= -margin): their positive hull holds every x2 - x1 the ratio tests admit.
void difference_vectors(const ChainQuery &qs, double margin, Vec3 (&v)[9]) {
    const Vec3 c1[3] = {qs.p0[0], qs.p0[0] + qs.e1[0], qs.p0[0] + qs.e2[0]};
    const double m = margin;
    const Vec3 c2[3] = {qs.p0[1] - m * qs.e1[1] - m * qs.e2[1], qs.p0[1] + (1.0 + 2.0 * m) * qs.e1[1] - m * qs.e2[1],
                        qs.p0[1] - m * qs.e1[1] + (1.0 + 2.0 * m) * qs.e2[1]};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) v[3 * i + j] = c2[j] - c1[i];
}

// True when refraction at vertex 2 is impossible for every scattered direction of the box D and
// every normal of triangle 2 (grown by margin), because eta_prev > eta_next there and every such
// direction meets every such normal beyond the critical angle (total internal reflection). This
// needs no image, so it holds where the ray runs nearly in triangle 2's plane and kappa, the
// image's numerators and both laws all vanish together (their homogeneous forms say nothing).
bool beyond_critical(const Range (&D)[3], const ChainQuery &qs, double margin) {
    const double ep = qs.eta_prev[1], en = qs.eta_next[1];
    if (qs.reflect[1] || !(ep > en)) return false;
    Vec3 corner[8];
    for (int c = 0; c < 8; ++c) {
        corner[c] = {(c & 1) ? D[0].hi : D[0].lo, (c & 2) ? D[1].hi : D[1].lo, (c & 4) ? D[2].hi : D[2].lo};
        if (!(norm(corner[c]) > 0.0)) return false;
    }
    if (D[0].lo <= 0.0 && D[0].hi >= 0.0 && D[1].lo <= 0.0 && D[1].hi >= 0.0 && D[2].lo <= 0.0 && D[2].hi >= 0.0)
        return false;
    const double m = margin;
    const Vec3 nc[3] = {qs.n0[1] - m * qs.dn1[1] - m * qs.dn2[1], qs.n0[1] + (1.0 + 2.0 * m) * qs.dn1[1] - m * qs.dn2[1],
                        qs.n0[1] - m * qs.dn1[1] + (1.0 + 2.0 * m) * qs.dn2[1]};
    // half-angles of the cones of the directions and of the normals
    auto cone = [](const Vec3 *v, int n, Vec3 &axis, double &half) {
        double c;
        if (!bounding_cone(v, n, axis, c)) return false;
        half = std::acos(std::min(1.0, c));
        return true;
    };
    Vec3 ad, an;
    double hd, hn;
    if (!cone(corner, 8, ad, hd) || !cone(nc, 3, an, hn)) return false;
    const double phi = std::acos(std::clamp(dot(ad, an), -1.0, 1.0));
    const double crit = std::asin(en / ep);  // the largest angle refraction allows
    const double slack = hd + hn + 1e-9;
    return phi - slack > crit && phi + slack < kPi - crit;
}

// --- Pieces whose image sweeps triangle 2: a bound on the direction, not the image ---------------
//
// Where x1 lies in triangle 2's plane (tn = 0: its line of intersection with triangle 1, the
// shared edge of two neighbours) and the scattered direction d~ runs parallel to that plane
// (kappa = 0), kappa, u~ and v~ vanish together: the image (u2, v2) is 0/0 and every polynomial
// of the system vanishes there (a base point of the mapping), so no Bernstein bound or Jacobian
// certificate holds on any piece around it, and the search refines it to the depth limit. Near
// such a point (kappa small but of one sign) the image of a tiny piece still sweeps all of
// triangle 2. Measured: on a 300-triangle foil, 199 of 3,082 neighbouring RR pairs ran to the
// depth limit (~1,000 pieces each, 76% of the pairs' solve time); on mirror-pair, 2,731 of 904k
// RR queries, 2,522 of them neighbours, and one mirror-object pair at the piece budget.
//
// There the mapping is the wrong coordinate; the chain's own geometry is not. A chain with x1 in
// a piece P has x2 = x1 + t d~ (t > 0) in triangle 2 (grown by the domain margin), d~ in a box D
// enclosing the scattered direction over P, and obeys the law at x2. grazing_excluded proves
// that no such chain exists by subdividing triangle 2 into pieces Q, each excluded
//   * when no direction of D is a positive multiple of x2 - x1 (x1 in P, x2 in Q: the positive
//     hull of the nine corner differences), or
//   * when no generalized half-vector eta_p w_p + eta_n w_n (w_p towards x1: the directions of
//     -D; w_n towards x3 from Q) is parallel to a normal of Q (half_vector_misses).
// Pieces along the grazing ray's footprint pass the first test and fall to the second unless the
// law nearly holds along it; P is then refined as usual. The test is tried on every piece the
// search could not settle at the sizes grazing_due picks.

// Pieces of triangle 2 one grazing test may examine, and their deepest 4-split.
constexpr int kGrazingPieces = 512;
constexpr int kGrazingDepth = 10;
// The grazing test is tried on a piece of triangle 1 whose size is 2^-h of the triangle's, for h
// (halvings: two per 4-split, one per bisection) from kGrazingFrom on, every kGrazingEvery.
// Measured on mirror-pair R,RR (2 threads, solve thread-seconds, one run each): 4/2 11.1 s,
// 6/2 12.1, 8/4 12.1, 4/1 13.5, 2/1 16.1, 16/8 18.3.
constexpr int kGrazingFrom = 4;
constexpr int kGrazingEvery = 2;

[[nodiscard]] bool grazing_due(int halvings) {
    return halvings >= kGrazingFrom && (halvings - kGrazingFrom) % kGrazingEvery == 0;
}

// A circular cone around the unit directions of v[0..n), as bounding_cone, with its half-angle.
bool cone_of(const Vec3 *v, int n, Vec3 &axis, double &half) {
    double c;
    if (!bounding_cone(v, n, axis, c)) return false;
    half = std::acos(std::min(1.0, c));
    return true;
}

// True when no generalized half-vector h = ep wp + en wn, wp and wn unit directions of the
// positive hulls of p[0..np) and w[0..nw), is parallel (either way) to a direction of the
// positive hull of the normals nv[0..nn) (the law at a vertex: h parallel to n, METHOD.md
// section 2). Each hull lies in a circular cone, so wp and wn lie within chords of
// 2 sin(half / 2) of their axes and h within ep rp + en rw of ep ap + en aw: a cone of h.
bool half_vector_misses(const Vec3 *p, int np, const Vec3 *w, int nw, const Vec3 *nv, int nn, double ep, double en) {
    Vec3 ap, aw, an;
    double hp, hw, hn;
    if (!cone_of(p, np, ap, hp) || !cone_of(w, nw, aw, hw) || !cone_of(nv, nn, an, hn)) return false;
    const Vec3 c = ep * ap + en * aw;
    const double r = ep * 2.0 * std::sin(0.5 * hp) + en * 2.0 * std::sin(0.5 * hw), lc = norm(c);
    if (!(lc > r)) return false;
    const double hh = std::asin(r / lc);
    const double phi = std::acos(std::clamp(dot(c, an) / lc, -1.0, 1.0));
    const double slack = hh + hn + 1e-9;
    return phi > slack && kPi - phi > slack;
}

// True when the piece of qs (its triangle 1 is the piece, as sub_query makes it), whose scattered
// directions at vertex 1 lie in the box D, provably holds no chain, by the argument above.
bool grazing_excluded(const ChainQuery &qs, const Range (&D)[3], double margin) {
    Vec3 back[8];  // -D's corners: towards x1
    for (int c = 0; c < 8; ++c) back[c] = {-((c & 1) ? D[0].hi : D[0].lo), -((c & 2) ? D[1].hi : D[1].lo), -((c & 4) ? D[2].hi : D[2].lo)};
    const double ep = qs.reflect[1] ? 1.0 : qs.eta_prev[1], en = qs.reflect[1] ? 1.0 : qs.eta_next[1];
    const Vec3 p[3] = {qs.p0[0], qs.p0[0] + qs.e1[0], qs.p0[0] + qs.e2[0]};
    Piece stack[3 * kGrazingDepth + 4];
    int top = 0;
    stack[top] = Piece{};
    root_corners(margin, stack[top++].c);
    int pieces = 0;
    while (top > 0) {
        const Piece s = stack[--top];
        if (++pieces > kGrazingPieces) return false;
        Vec3 x[3], n[3], v[9], w[3];
        for (int j = 0; j < 3; ++j) {
            x[j] = qs.position(1, s.c[j][0], s.c[j][1]);
            n[j] = qs.normal(1, s.c[j][0], s.c[j][1]);
            w[j] = qs.b - x[j];
            for (int i = 0; i < 3; ++i) v[3 * j + i] = x[j] - p[i];
        }
        if (direction_misses(D, v, 9) || half_vector_misses(back, 8, w, 3, n, 3, ep, en)) continue;
        if (s.depth >= kGrazingDepth) return false;
        push_children(s, stack, top);
    }
    return true;
}

struct RefractFirst {
    SPoly<8> C;
    SPoly<22> L;
    Poly2<4> beta;
    JacobianBounds J;  // of M (C, L)
    double M[2][2];
    Range D[3];  // the box of the refracted direction over the piece (for grazing_excluded)

    bool examine(const ChainQuery &qs, double margin, double sigma, bool &unique) {
        unique = false;
        const VPoly2<1> x1 = VPoly2<1>::affine(qs.p0[0], qs.e1[0], qs.e2[0]);
        const VPoly2<1> n1 = VPoly2<1>::affine(qs.n0[0], qs.dn1[0], qs.dn2[0]);
        VPoly2<1> d = constant_minus(qs.a, x1);
        d *= -1.0;
        const double er = qs.eta_prev[0] / qs.eta_next[0];
        const Poly2<2> nn = dot(n1, n1), dd = dot(d, d), dn = dot(d, n1);
        const Poly2<4> ddnn = dd * nn;
        beta = ddnn - (er * er) * (ddnn - dn * dn);
        const double ld = l1(d), ln = l1(n1);
        const Range rb = Bernstein2<4>(beta).range();
        const double tb = tolerance(4, ME{}, 8.0 * (1.0 + 2.0 * er * er) * ld * ld * ln * ln);
        if (rb.hi < -tb) return false;  // total internal reflection on the whole piece
        const Range sr{std::sqrt(std::max(rb.lo, 0.0)), std::sqrt(std::max(rb.hi, 0.0))};
        const bool lin = rb.lo > tb;
        Poly2<4> ell;
        Range rs{0.0, 0.0};
        double sc = 0.0;
        if (lin) {
            double b0, bu0, bv0;
            eval_with_gradient(beta, 1.0 / 3.0, 1.0 / 3.0, b0, bu0, bv0);
            b0 = std::clamp(b0, rb.lo, rb.hi);
            sc = std::sqrt(b0);
            ell = (0.5 / sc) * beta;
            ell.c[0][0] += sc - 0.5 * b0 / sc;
            const double xlo = (rb.lo - b0) / b0, xhi = (rb.hi - b0) / b0;
            const double xm = std::max(std::fabs(xlo), std::fabs(xhi));
            rs = {-sc * xm * xm / (8.0 * std::pow(1.0 + xlo, 1.5)), 0.0};
        }
        auto rng = [&](const auto &P) { return srange(P, lin, ell, rs, sr); };
        // sizes of a + s b on the piece
        auto size = [&](const auto &P) { return l1(P.a) + sr.hi * l1(P.b); };

        SVec<3> dir;
        const VPoly2<3> tang = {er * (d.x * nn - dn * n1.x), er * (d.y * nn - dn * n1.y), er * (d.z * nn - dn * n1.z)};
        dir.x = {tang.x, sigma * n1.x};
        dir.y = {tang.y, sigma * n1.y};
        dir.z = {tang.z, sigma * n1.z};
        const double ldir = size(dir.x) + size(dir.y) + size(dir.z);
        const ME edir = sized(add(mul(exact(er * ld), mul(exact(ln), exact(ln))), mul(exact(er * ld * ln), exact(ln))), ldir);
        {
            const SPoly<3> *comp[3] = {&dir.x, &dir.y, &dir.z};
            for (int k = 0; k < 3; ++k) D[k] = padded(rng(*comp[k]), tolerance(3, edir, size(*comp[k])));
        }
        {
            // Sides are geometric (METHOD.md section 2): x2 = x1 + t dir (t > 0) lies across
            // triangle 1's plane from the start, so dir . g and (a - x1) . g have opposite
            // signs. Both crossing signs sigma are searched, and this test, not the sign of
            // d . n1, removes the one that cannot hold: with shading normals the refracted
            // direction may stay on the start's side of the shading plane (sigma against the
            // sign of d . n1) and still cross the geometric plane.
            const Vec3 g = cross(qs.e1[0], qs.e2[0]);
            const double side_a = dot(qs.a - qs.p0[0], g);
            const SPoly<3> dg = sdot(dir, g);
            const Range rg = rng(dg);
            const double tg = tolerance(3, mul(edir, exact(l1(g))), size(dg));
            if (side_a > 0.0 ? rg.lo > tg : rg.hi < -tg) return false;
        }
        const Vec3 &f1 = qs.e1[1], &f2 = qs.e2[1];
        VPoly2<1> r = x1;
        r.x.c[0][0] -= qs.p0[1].x;
        r.y.c[0][0] -= qs.p0[1].y;
        r.z.c[0][0] -= qs.p0[1].z;
        const SPoly<3> kappa = -1.0 * sdot(dir, cross(f1, f2));
        const SPoly<4> u2 = -1.0 * sdot(dir, cross(r, f2));
        const SPoly<4> v2 = sdot(dir, cross(r, f1));
        const SPoly<4> k4 = kappa + SPoly<4>{};
        auto affine_in = [&](const Vec3 &c0, const Vec3 &c1, const Vec3 &c2) {
            SVec<4> out;
            out.x = c0.x * k4 + c1.x * u2 + c2.x * v2;
            out.y = c0.y * k4 + c1.y * u2 + c2.y * v2;
            out.z = c0.z * k4 + c1.z * u2 + c2.z * v2;
            return out;
        };
        const SVec<4> N2 = affine_in(qs.n0[1], qs.dn1[1], qs.dn2[1]);
        const SVec<4> X2 = affine_in(qs.b - qs.p0[1], -1.0 * f1, -1.0 * f2);
        const MapErrors me = map_errors(qs, edir, size(kappa), size(u2), size(v2),
                                        size(N2.x) + size(N2.y) + size(N2.z), size(X2.x) + size(X2.y) + size(X2.z));
        const Range rk = rng(kappa);
        const double tk = tolerance(3, me.kappa, size(kappa));
        {
            const SPoly<4> gu = u2 + margin * k4, gv = v2 + margin * k4, gw = (1.0 + margin) * k4 - u2 - v2;
            const Poly2<1> tn = dot(VPoly2<1>::affine(qs.p0[0] - qs.p0[1], qs.e1[0], qs.e2[0]), cross(f1, f2));
            const Range r[5] = {rk, rng(gu), rng(gv), rng(gw), Bernstein2<1>(tn).range()};
            const double t[5] = {tk, tolerance(4, add(me.u, me.kappa), size(gu)), tolerance(4, add(me.v, me.kappa), size(gv)),
                                 tolerance(4, add(add(me.u, me.v), me.kappa), size(gw)), tolerance(1, ME{}, 4.0 * l1(tn))};
            if (signs_conflict(r, t, 5)) return false;
            if (!rk.excludes_zero(tk)) {  // a ray nearly parallel to triangle 2: the ratios say nothing
                Vec3 v[9];
                difference_vectors(qs, margin, v);
                if (direction_misses(D, v, 9) || beyond_critical(D, qs, margin)) return false;
            }
        }
        // C2 = ((-d~) x (x3 - x1)) . N2
        SVec<3> neg = dir;
        neg.x = -1.0 * neg.x;
        neg.y = -1.0 * neg.y;
        neg.z = -1.0 * neg.z;
        const VPoly2<1> span = constant_minus(qs.b, x1);
        C = sdot(scross(neg, span), N2, beta);
        const double tc = tolerance(8, coplanarity_error(edir, exact(l1(span)), me.n2), size(C));
        if (rng(C).excludes_zero(tc)) return false;
        // S2 = eta_p^2 |X2|^2 |d~ x N2|^2 - eta_n^2 |d~|^2 |X2 x N2|^2
        const SVec<7> pn = scross(dir, N2, beta);
        const SVec<8> xn = scross(X2, N2, beta);
        const double ep = qs.eta_prev[1], en = qs.eta_next[1];
        L = (ep * ep) * smul(sdot(X2, X2, beta), sdot(pn, pn, beta), beta) -
            (en * en) * smul(sdot(dir, dir, beta), sdot(xn, xn, beta), beta);
        const double tl = tolerance(22, square_law_error(edir, me.n2, me.next2, ep, en, size(pn.x) + size(pn.y) + size(pn.z),
                                                             size(xn.x) + size(xn.y) + size(xn.z)), size(L));
        if (rng(L).excludes_zero(tl)) return false;
        if (lin) {
            double f0[2], Jc[2][2];
            if (!eval(1.0 / 3.0, 1.0 / 3.0, f0, Jc) || !precondition(Jc, M)) return true;
            // G = M (C, L), as for a reflection first
            const SPoly<22> G1 = M[0][0] * C + M[0][1] * L, G2 = M[1][0] * C + M[1][1] * L;
            if (rng(G1).excludes_zero(std::fabs(M[0][0]) * tc + std::fabs(M[0][1]) * tl + tolerance(22, ME{}, size(G1))))
                return false;
            if (rng(G2).excludes_zero(std::fabs(M[1][0]) * tc + std::fabs(M[1][1]) * tl + tolerance(22, ME{}, size(G2))))
                return false;
            // d(a + s b) = d(a + l b) + b d(s - l) + (s - l) db, d(s - l) = dbeta (1 / (2 s) - 1 / (2 s_c))
            Range bu, bv;
            Bernstein2<4>(beta).derivative_ranges(bu, bv);
            const Range k = Range{0.5 / sr.hi, 0.5 / sr.lo} - Range{0.5 / sc, 0.5 / sc};
            auto grad = [&](const auto &P, int deg, Range &gu, Range &gv) {
                const auto lb = LinBounds<std::remove_cvref_t<decltype(P)>::degree>(P, ell);
                Range au, av, cu, cv;
                lb.g.derivative_ranges(au, av);
                lb.b.derivative_ranges(cu, cv);
                const Range br = lb.b.range();
                const double w = 2.0 * (deg + 2) * tolerance(deg + 2, ME{}, size(P));
                gu = widen(au + br * (bu * k) + rs * cu, w);
                gv = widen(av + br * (bv * k) + rs * cv, w);
            };
            grad(G1, 22, J.cu, J.cv);
            grad(G2, 22, J.lu, J.lv);
            unique = jacobian_regular(J.cu, J.cv, J.lu, J.lv);
        }
        return true;
    }

    bool eval(double al, double be, double f[2], double J[2][2]) const {
        double b0, bu, bv;
        eval_with_gradient(beta, al, be, b0, bu, bv);
        if (!(b0 > 0.0)) return false;
        const double s = std::sqrt(b0);
        auto one = [&](const auto &P, double &v, double &gu, double &gv) {
            double a0, au, av, c0, cu, cv;
            eval_with_gradient(P.a, al, be, a0, au, av);
            eval_with_gradient(P.b, al, be, c0, cu, cv);
            v = a0 + s * c0;
            gu = au + s * cu + c0 * bu / (2.0 * s);
            gv = av + s * cv + c0 * bv / (2.0 * s);
        };
        one(C, f[0], J[0][0], J[0][1]);
        one(L, f[1], J[1][0], J[1][1]);
        return true;
    }
    bool centroid_value(double f[2]) const {
        double J2[2][2];
        return eval(1.0 / 3.0, 1.0 / 3.0, f, J2);
    }
};

// Newton's method on (C, L) in a piece's coordinates from its centroid. True when it converges
// inside the piece (within kPieceSlack); (al, be) is then the root.
template <class System>
bool piece_newton(const System &sys, double &al, double &be) {
    al = be = 1.0 / 3.0;
    for (int it = 0; it < 40; ++it) {
        double f[2], J[2][2];
        if (!sys.eval(al, be, f, J)) return false;
        const double det = J[0][0] * J[1][1] - J[0][1] * J[1][0];
        if (!(std::fabs(det) > 0.0)) return false;
        const double da = (f[0] * J[1][1] - f[1] * J[0][1]) / det;
        const double db = (J[0][0] * f[1] - J[1][0] * f[0]) / det;
        al -= da;
        be -= db;
        if (!std::isfinite(al) || !std::isfinite(be) || al < -2.0 || be < -2.0 || al + be > 3.0) return false;
        if (std::fabs(da) + std::fabs(db) < 1e-14) break;
    }
    const double slack = kPieceSlack;
    return al >= -slack && be >= -slack && al + be <= 1.0 + slack;
}

// A piece with a regular Jacobian: excluded by the interval Newton test (false), or its root
// located by Newton's method (found = 1), or neither (found = -1: subdivide further).
template <class System>
bool resolve(const System &sys, double &al, double &be, int &found) {
    double f[2];
    if (sys.centroid_value(f)) {
        const double g[2] = {sys.M[0][0] * f[0] + sys.M[0][1] * f[1], sys.M[1][0] * f[0] + sys.M[1][1] * f[1]};
        if (interval_newton(sys.J, g) < 0) return false;
    }
    found = piece_newton(sys, al, be) ? 1 : -1;
    return true;
}

// Where no root was certified, a point is kept only when the exact polish converged to rounding
// (near a fold Newton's method stalls at residuals of 1e-10 at distinct points).
constexpr double kStrictResidual = 1e-13;

// Most pieces a search may leave unsettled and still have them covered by the reversed search
// (search_complete); beyond that the query counts as truncated.
constexpr int kPendingMax = 64;

// Solutions collected over the pieces, de-duplicated, and the pieces left unsettled.
struct Collector {
    const ChainQuery &q;
    const SolverConfig &cfg;
    std::span<ChainSolution> out;
    SolveStats &st;
    int count = 0;
    // most pieces of one search (of a 4-split; the nets' search, which bisects, has twice as many)
    std::uint64_t budget = kPairMaxPieces;
    bool unresolved = false;    // some piece was left unsettled (its centroid offered)
    bool out_of_budget = false;  // the search stopped at its budget
    // the searches' root piece and its depth (search_root; set_root)
    double root[3][2] = {};
    int root_depth = 0;
    int pending = 0;            // how many (those beyond kPendingMax are counted, not kept)
    double pieces[kPendingMax][3][2];

    // The root piece for a box on triangle 1 (nullptr: the whole triangle).
    void set_root(const UvBox *box) { root_depth = search_root(box, cfg.domain_margin, root); }

    // Forgets the unsettled pieces (the solutions stay), for a search run again.
    void restart(std::uint64_t new_budget) {
        budget = new_budget;
        unresolved = out_of_budget = false;
        pending = 0;
    }

    // True (and the search unresolved) when cfg.cancel is set, looked at every 256 pieces.
    bool cancelled(std::uint64_t pieces) {
        if ((pieces & 255) != 0 || !cfg.cancel || !cfg.cancel->load(std::memory_order_relaxed)) return false;
        unresolved = true;
        pending = kPendingMax + 1;  // no cover
        return true;
    }

    void pend(const double (&c)[3][2]) {
        unresolved = true;
        if (pending < kPendingMax) std::copy(&c[0][0], &c[0][0] + 6, &pieces[pending][0][0]);
        ++pending;
    }

    // Polish (u1, v1) on the exact law of both vertices and keep it if admissible (and its
    // residual is at most max_residual).
    // A refraction first is traced on both roots of its law (the search's pieces hold both
    // crossing signs, and a root found on one must be traced on its own).
    void offer(double u1, double v1, double max_residual = 1.0) {
        for (int branch = 0; branch < (q.reflect[0] ? 1 : 2); ++branch) {
            double uv[kMaxChain][2];
            uv[0][0] = u1;
            uv[0][1] = v1;
            if (!trace_second(q, u1, v1, uv[1][0], uv[1][1], branch == 1)) continue;
            ++st.candidates;
            keep(uv, max_residual);
        }
    }

    // uv polished, then finished to a value that does not depend on where the search started,
    // and kept if admissible with a residual of at most max_residual.
    void keep(double (&uv)[kMaxChain][2], double max_residual = 1.0) {
        if (!chain_newton(q, uv, cfg.polish_iterations) || !chain_refine(q, uv)) return;
        double res;
        if (!chain_admissible(q, uv, cfg, res) || res > max_residual) return;
        if (!add_chain_solution(2, uv, res, cfg.duplicate_distance, out, count)) ++st.dropped;
    }

    // The exact law's Newton from the centroid of the piece with corners c, kept only if it
    // converges fully: for pieces the search leaves unsettled.
    void offer_centroid(const double (&c)[3][2]) {
        double u, v;
        piece_point(c, 1.0 / 3.0, 1.0 / 3.0, u, v);
        offer(u, v, kStrictResidual);
    }

    // What both searches do with a piece (corners c) they could not exclude: its root offered
    // when Newton's method located it (found == 1, at local coordinates (al, be)); at the finest
    // level, not separated (a fold, where two roots merge, or a law that vanishes to rounding
    // along a curve) and with no root from Newton's method on (C, L), its centroid offered and
    // the search marked unresolved. Returns false when the piece is to be split instead.
    bool settle(const double (&c)[3][2], int found, double al, double be, bool finest) {
        if (found == 1) {
            double u, v;
            piece_point(c, al, be, u, v);
            offer(u, v);
            return true;
        }
        if (!finest) return false;
        offer_centroid(c);
        pend(c);
        return true;
    }

    // Out of budget (most often spent at a fold, whose close pair the fold-twin search
    // completes): every piece still waiting, stack[0..top) and the current one, gets
    // offer_centroid (corners(piece, c) gives its corners), so that a root elsewhere is not lost
    // with them (measured: 3 of 100 TT fold cases lost a distant third root).
    template <class Piece, class Corners>
    void offer_waiting(const Piece *stack, int top, const Piece &current, Corners &&corners) {
        for (int i = 0; i <= top; ++i) {
            double c[3][2];
            corners(i == top ? current : stack[i], c);
            offer_centroid(c);
            pend(c);
        }
    }
};

// Corners of the piece grown by kGrow about its centroid (the root piece is not grown).
void grown(const Piece &p, double (&c)[3][2]) {
    const double g = p.depth == 0 ? 0.0 : kGrow;
    for (int k = 0; k < 2; ++k) {
        const double m = (p.c[0][k] + p.c[1][k] + p.c[2][k]) / 3.0;
        for (int j = 0; j < 3; ++j) c[j][k] = m + (1.0 + g) * (p.c[j][k] - m);
    }
}

// The subdivision search (see pair.hpp). `examine(qs, finest, halvings, unique, al, be, found)`
// returns false when the piece (qs's triangle 1, 2^-halvings of triangle 1's size) is excluded.
template <class Examine>
void search(const ChainQuery &q, Collector &col, Examine &&examine) {
    constexpr int kStack = 3 * kPairMaxDepth + 8;
    Piece stack[kStack];
    int top = 0;
    stack[top] = Piece{};
    std::copy(&col.root[0][0], &col.root[0][0] + 6, &stack[top].c[0][0]);
    stack[top++].depth = col.root_depth;
    std::uint64_t pieces = 0;
    while (top > 0) {
        const Piece p = stack[--top];
        if (col.cancelled(pieces)) break;
        if (++pieces > col.budget) {
            col.out_of_budget = true;
            col.offer_waiting(stack, top, p, grown);
            break;
        }
        double c[3][2];
        grown(p, c);
        const ChainQuery qs = sub_query(q, c);
        bool unique = false;
        double al = 0.0, be = 0.0;
        int found = -1;  // 1: root located, 0: none in the piece, -1: unknown
        // At the finest level Newton's method is tried even without a uniqueness certificate.
        const bool finest = p.depth >= kPairMaxDepth || top + 4 > kStack;
        if (!examine(qs, finest, 2 * p.depth, unique, al, be, found)) continue;
        if (col.settle(c, found, al, be, finest)) continue;
        push_children(p, stack, top);
    }
    col.st.pieces += pieces;
}


// --- Reflection first by subdivision of Bernstein nets (the fast path) ---------------------------
//
// The polynomials of the root piece are computed once from the geometry (as ReflectFirst does for
// every piece, the reference path) and converted to Bernstein nets; each piece then splits its
// nets at the midpoint of its longest edge (split_net), which costs a small fraction of
// rebuilding them. Both laws use the squared form (degree 22, no tangent to choose), so one net
// degree serves RR and RT. Rounding: each net carries its root error bound, plus one rounding
// per blend and split (relative to its largest coefficient), plus, for derivatives, the root
// error's own derivative on the piece (Markov: at most 2 N^2 times the bound, scaled by the
// piece's size relative to the root).

// Nets are rebuilt from the geometry when their inherited rounding bound exceeds this fraction
// of their largest coefficient.
constexpr double kRebuild = 1e-3;

struct NetTolerances {
    double K, U, V, W, T, C, L;
    double dC, dL;  // error bounds of the nets' derivative coefficients, in the build piece's coordinates
};

template <int ND>
struct NetPiece {
    double c[3][2];
    int depth;
    int splits;   // since the nets were last built from the geometry
    double size;  // longest edge relative to that piece's
    NetTolerances tol;
    double K[kTriSize<3>], U[kTriSize<4>], V[kTriSize<4>], W[kTriSize<4>], T[kTriSize<1>];
    double C[kTriSize<ND>], L[kTriSize<ND>];
};

double max_abs(Range r) { return std::max(std::fabs(r.lo), std::fabs(r.hi)); }

// The nets of piece qs (triangle 1 replaced by the piece) and their error bounds, for a
// reflection (ND = 15: the product law, with the tangent of the piece's centroid) or a
// refraction (ND = 22: the squared law) at vertex 2.
template <int ND>
void build_nets(const ChainQuery &qs, double margin, NetPiece<ND> &p, NetTolerances &tol) {
    constexpr int kNetDegree = ND;
    const ReflectedPiece R(qs, margin);
    const ReflectedMapping &m = R.m;
    const ME &dir = R.dir;
    const MapErrors &me = R.me;
    pack(Bernstein2<3>(m.kappa), p.K);
    pack(Bernstein2<4>(R.gu), p.U);
    pack(Bernstein2<4>(R.gv), p.V);
    pack(Bernstein2<4>(R.gw), p.W);
    pack(Bernstein2<1>(R.tn), p.T);
    tol.K = R.tk;
    tol.U = R.tu;
    tol.V = R.tv;
    tol.W = R.tw;
    tol.T = R.tt;
    const Poly2<8> C = coplanarity_at_second(qs, m);
    tol.C = tolerance(kNetDegree, coplanarity_error(dir, exact(R.lspan), me.n2), l1(C));
    pack(Bernstein2<kNetDegree>(C + Poly2<kNetDegree>{}), p.C);
    // A derivative's coefficients are differences, which cancel the constant term's rounding:
    // their error is that of the conversion, relative to the polynomial (as in ReflectFirst).
    tol.dC = 2.0 * kNetDegree * tolerance(kNetDegree, ME{}, l1(C));
    if constexpr (ND == 15) {
        const Vec3 e = centroid_tangent(qs);
        const Poly2<15> L = product_law_at_second(m, e);
        tol.L = tolerance(15, product_law_error(dir, me.n2, me.next2, l1(e)), l1(L));
        pack(Bernstein2<15>(L), p.L);
        tol.dL = 2.0 * 15 * tolerance(15, ME{}, l1(L));
    } else {
        static_assert(ND == 22);
        const Poly2<22> L = square_law_at_second(qs, m);
        tol.L = tolerance(22, square_law_error(dir, me.n2, me.next2, qs.eta_prev[1], qs.eta_next[1],
                                               l1(cross(m.dir, m.n2)), l1(cross(m.next2, m.n2))),
                          l1(L));
        pack(Bernstein2<22>(L), p.L);
        tol.dL = 2.0 * 22 * tolerance(22, ME{}, l1(L));
    }
}

// (C, L) of a piece in monomial form, for Newton's method in its coordinates.
template <int ND>
struct NetSystem {
    Poly2<ND> C, L;
    JacobianBounds J;
    double M[2][2];
    double fc[2];  // (C, L) at the centroid, from the nets (de Casteljau)
    bool centroid_value(double f[2]) const {
        f[0] = fc[0];
        f[1] = fc[1];
        return true;
    }
    bool eval(double al, double be, double f[2], double J2[2][2]) const {
        eval_with_gradient(C, al, be, f[0], J2[0][0], J2[0][1]);
        eval_with_gradient(L, al, be, f[1], J2[1][0], J2[1][1]);
        return true;
    }
};

template <int ND>
void search_nets(const ChainQuery &q, const SolverConfig &cfg, Collector &col) {
    constexpr int N = ND, NS = kTriSize<N>;
    constexpr int kMaxDepth = 2 * kPairMaxDepth;  // two bisections halve a piece like one 4-split
    constexpr int kStack = kMaxDepth + 4;
    thread_local std::vector<NetPiece<ND>> stack(kStack);  // allocated once per thread
    thread_local NetSystem<ND> sys;
    const double m = cfg.domain_margin;
    NetPiece<ND> &root = stack[0];
    root = NetPiece<ND>{};
    std::copy(&col.root[0][0], &col.root[0][0] + 6, &root.c[0][0]);
    root.depth = 2 * col.root_depth;
    root.splits = 0;
    root.size = 1.0;
    build_nets(sub_query(q, root.c), m, root, root.tol);
    auto edge2 = [&](const double *a, const double *b) {
        const Vec3 e = (b[0] - a[0]) * q.e1[0] + (b[1] - a[1]) * q.e2[0];
        return dot(e, e);
    };
    auto longest_edge = [&](const double (&c)[3][2]) {
        return std::sqrt(std::max(edge2(c[0], c[1]), std::max(edge2(c[1], c[2]), edge2(c[2], c[0]))));
    };
    int top = 1;
    std::uint64_t pieces = 0;
    NetPiece<ND> cur;
    double G1[NS], G2[NS];
    while (top > 0) {
        cur = stack[--top];
        if (col.cancelled(pieces)) break;
        if (++pieces > 2 * col.budget) {
            col.out_of_budget = true;
            col.offer_waiting(stack.data(), top, cur, [](const NetPiece<ND> &w, double (&c)[3][2]) {
                std::copy(&w.c[0][0], &w.c[0][0] + 6, &c[0][0]);
            });
            break;
        }
        NetPiece<ND> &p = cur;
        if (p.splits > 0) {
            // Rebuild from the geometry where the inherited rounding bound has grown against the
            // values (the polynomial is much smaller here than over the piece the nets came from):
            // rebuilt nets carry the local error, subdivided ones the far larger inherited one.
            const double mc = max_abs(net_range<N>(p.C)), ml = max_abs(net_range<N>(p.L));
            if (p.tol.C > kRebuild * mc || p.tol.L > kRebuild * ml) {
                build_nets(sub_query(q, p.c), m, p, p.tol);
                p.splits = 0;
                p.size = 1.0;
            }
        }
        const NetTolerances &tol = p.tol;
        const double splits = p.splits;
        auto tol_of = [&](double root_tol, Range r, int deg) { return root_tol + splits * (deg + 1) * kEps * max_abs(r); };
        // the image must reach triangle 2 (grown by margin), forwards
        const Range rk = net_range<3>(p.K);
        const double tk = tol_of(tol.K, rk, 3);
        {
            const Range r[5] = {rk, net_range<4>(p.U), net_range<4>(p.V), net_range<4>(p.W), net_range<1>(p.T)};
            const double t[5] = {tk, tol_of(tol.U, r[1], 4), tol_of(tol.V, r[2], 4), tol_of(tol.W, r[3], 4),
                                 tol_of(tol.T, r[4], 1)};
            if (signs_conflict(r, t, 5)) continue;
        }
        const Range rcn = net_range<N>(p.C), rln = net_range<N>(p.L);
        const double tc = tol_of(tol.C, rcn, N), tl = tol_of(tol.L, rln, N);
        if (rcn.excludes_zero(tc) || rln.excludes_zero(tl)) continue;
        // precondition by the inverse of the mean Jacobian over the piece (any invertible matrix
        // keeps the roots; this one makes G close to the identity map near a root)
        Range cu, cv, lu, lv;
        net_derivative_ranges<N>(p.C, cu, cv);
        net_derivative_ranges<N>(p.L, lu, lv);
        const double Jm[2][2] = {{0.5 * (cu.lo + cu.hi), 0.5 * (cv.lo + cv.hi)},
                                 {0.5 * (lu.lo + lu.hi), 0.5 * (lv.lo + lv.hi)}};
        bool unique = false;
        int found = -1;
        double al = 0.0, be = 0.0;
        const bool finest = p.depth >= kMaxDepth || top + 2 > kStack;
        if (precondition(Jm, sys.M)) {
            const double(&M)[2][2] = sys.M;
            for (int k = 0; k < NS; ++k) {
                G1[k] = M[0][0] * p.C[k] + M[0][1] * p.L[k];
                G2[k] = M[1][0] * p.C[k] + M[1][1] * p.L[k];
            }
            const Range r1 = net_range<N>(G1), r2 = net_range<N>(G2);
            const double t1 = std::fabs(M[0][0]) * tc + std::fabs(M[0][1]) * tl + 4.0 * kEps * max_abs(r1);
            const double t2 = std::fabs(M[1][0]) * tc + std::fabs(M[1][1]) * tl + 4.0 * kEps * max_abs(r2);
            if (r1.excludes_zero(t1) || r2.excludes_zero(t2)) continue;
            Range g1u, g1v, g2u, g2v;
            net_derivative_ranges<N>(G1, g1u, g1v);
            net_derivative_ranges<N>(G2, g2u, g2v);
            // derivative errors: the build piece's, scaled to this piece, and the splits' roundings
            const double dc = p.size * tol.dC + 2.0 * N * splits * (N + 1) * kEps * max_abs(rcn);
            const double dl = p.size * tol.dL + 2.0 * N * splits * (N + 1) * kEps * max_abs(rln);
            const double w1 = std::fabs(M[0][0]) * dc + std::fabs(M[0][1]) * dl + 2.0 * N * 4.0 * kEps * max_abs(r1);
            const double w2 = std::fabs(M[1][0]) * dc + std::fabs(M[1][1]) * dl + 2.0 * N * 4.0 * kEps * max_abs(r2);
            sys.J = {widen(g1u, w1), widen(g1v, w1), widen(g2u, w2), widen(g2v, w2)};
            unique = jacobian_regular(sys.J.cu, sys.J.cv, sys.J.lu, sys.J.lv);
        }
        if (unique || finest) {
            net_to_monomial<N>(p.C, sys.C);
            net_to_monomial<N>(p.L, sys.L);
            sys.fc[0] = net_value<N>(p.C, 1.0 / 3.0, 1.0 / 3.0);
            sys.fc[1] = net_value<N>(p.L, 1.0 / 3.0, 1.0 / 3.0);
            if (unique) {
                if (!resolve(sys, al, be, found)) continue;
            } else if (piece_newton(sys, al, be)) {
                found = 1;
            }
        }
        if (found != 1 && grazing_due(p.depth)) {
            const ChainQuery qs = sub_query(q, p.c);
            Range D[3];
            direction_box(ReflectedPiece(qs, m), D);
            if (grazing_excluded(qs, D, m)) continue;
        }
        if (col.settle(p.c, found, al, be, finest)) continue;
        // bisect the longest edge (in space), keeping pieces well shaped
        const double e01 = edge2(p.c[0], p.c[1]), e12 = edge2(p.c[1], p.c[2]), e20 = edge2(p.c[2], p.c[0]);
        const int e = (e01 >= e12 && e01 >= e20) ? 0 : (e12 >= e20 ? 1 : 2);
        const int ea = e, eb = (e + 1) % 3, ec = (e + 2) % 3;
        NetPiece<ND> &a = stack[top++];
        NetPiece<ND> &b = stack[top++];
        const double mid[2] = {0.5 * (p.c[ea][0] + p.c[eb][0]), 0.5 * (p.c[ea][1] + p.c[eb][1])};
        auto set = [](NetPiece<ND> &x, const double *c0, const double *c1, const double *c2) {
            for (int k = 0; k < 2; ++k) {
                x.c[0][k] = c0[k];
                x.c[1][k] = c1[k];
                x.c[2][k] = c2[k];
            }
        };
        set(a, p.c[ea], mid, p.c[ec]);
        set(b, mid, p.c[eb], p.c[ec]);
        a.depth = b.depth = p.depth + 1;
        a.splits = b.splits = p.splits + 1;
        a.tol = b.tol = p.tol;
        const double from = longest_edge(p.c) / p.size;  // longest edge of the piece the nets were built on
        a.size = longest_edge(a.c) / from;
        b.size = longest_edge(b.c) / from;
        split_net<3>(p.K, e, a.K, b.K);
        split_net<4>(p.U, e, a.U, b.U);
        split_net<4>(p.V, e, a.V, b.V);
        split_net<4>(p.W, e, a.W, b.W);
        split_net<1>(p.T, e, a.T, b.T);
        split_net<N>(p.C, e, a.C, b.C);
        split_net<N>(p.L, e, a.L, b.L);
    }
    col.st.pieces += pieces;
}

}  // namespace

// The search's examine for a system that rebuilds each piece's polynomials (sys.examine(qs,
// margin, extra..., unique)): excluded, or its root located (certified, or by Newton's method at
// the finest level), or excluded by grazing_excluded at the sizes grazing_due picks.
template <class System, class... Extra>
auto piece_examiner(System &sys, double margin, Extra... extra) {
    return [&sys, margin, extra...](const ChainQuery &qs, bool finest, int halvings, bool &unique, double &al, double &be,
                                    int &found) {
        if (!sys.examine(qs, margin, extra..., unique)) return false;
        if (unique && !resolve(sys, al, be, found)) return false;
        if (!unique && finest && piece_newton(sys, al, be)) found = 1;
        return found == 1 || !grazing_due(halvings) || !grazing_excluded(qs, sys.D, margin);
    };
}

// Every piece of triangle 1 searched, by the method q's chain takes; solutions and unsettled
// pieces go to col.
void run_search(const ChainQuery &q, const SolverConfig &cfg, Collector &col) {
    const double margin = cfg.domain_margin;
    if (q.reflect[0] && !cfg.pair_reference) {
        // Most pairs a renderer hands over are settled by the root piece (excluded, or one
        // certified root): examine it directly, and build nets only when it must be split.
        auto root_then_nets = [&](auto &sys, auto nets) {
            const double(&c)[3][2] = col.root;
            bool unique = false;
            double al = 0.0, be = 0.0;
            int found = -1;
            if (!sys.examine(sub_query(q, c), margin, unique) || (unique && !resolve(sys, al, be, found))) {
                ++col.st.pieces;
                return;
            }
            if (found == 1) {
                ++col.st.pieces;
                double u, v;
                piece_point(c, al, be, u, v);
                col.offer(u, v);
                return;
            }
            nets(q, cfg, col);
        };
        if (q.reflect[1]) {
            ReflectFirst<true> sys;
            root_then_nets(sys, search_nets<15>);
        } else {
            ReflectFirst<false> sys;
            root_then_nets(sys, search_nets<22>);
        }
    } else if (q.reflect[0]) {
        auto run = [&](auto &sys) { search(q, col, piece_examiner(sys, margin)); };
        if (q.reflect[1]) {
            ReflectFirst<true> sys;
            run(sys);
        } else {
            ReflectFirst<false> sys;
            run(sys);
        }
    } else {
        // One search per crossing sign sigma (the sign of the refracted direction against n1):
        // each root of the law is a smooth branch with its own uniqueness certificates, and a
        // piece where both branches survive (near grazing refraction, where they meet) is
        // refined only by the branch that holds a root there.
        for (const double sigma : {1.0, -1.0}) {
            RefractFirst sys;
            search(q, col, piece_examiner(sys, margin, sigma));
        }
    }
}

// q with its vertices in the other order (the path from b to a): the law at every vertex is
// reciprocal, so its chains are q's, their vertices swapped.
ChainQuery reversed_query(const ChainQuery &q) {
    ChainQuery r = q;
    std::swap(r.a, r.b);
    auto swap2 = [](auto &x) { std::swap(x[0], x[1]); };
    swap2(r.p0), swap2(r.e1), swap2(r.e2), swap2(r.n0), swap2(r.dn1), swap2(r.dn2), swap2(r.g), swap2(r.reflect);
    for (int i = 0; i < 2; ++i) {
        r.side_prev[i] = q.side_next[1 - i];
        r.side_next[i] = q.side_prev[1 - i];
        r.eta_prev[i] = q.eta_next[1 - i];
        r.eta_next[i] = q.eta_prev[1 - i];
    }
    return r;
}

// True when no chain of q can have x1 in a piece a left unsettled and x2 in one b (the search of
// the reversed query) left: chain_excluded on each pair of pieces.
bool unsettled_pairs_excluded(const ChainQuery &q, const Collector &a, const Collector &b) {
    if (a.pending > kPendingMax || b.pending > kPendingMax) return false;
    for (int i = 0; i < a.pending; ++i)
        for (int j = 0; j < b.pending; ++j) {
            ChainQuery s = sub_query(q, a.pieces[i]);
            const ChainQuery t = sub_query(b.q, b.pieces[j]);  // its triangle 1 is q's triangle 2
            s.p0[1] = t.p0[0];
            s.e1[1] = t.e1[0];
            s.e2[1] = t.e2[0];
            s.n0[1] = t.n0[0];
            s.dn1[1] = t.dn1[0];
            s.dn2[1] = t.dn2[0];
            if (!chain_excluded(s)) return false;
        }
    return true;
}

// Whether the search of q should begin from its last vertex (the reversed query): for RR and
// TT, whose two searches are of one kind, when the end beside triangle 2 lies farther from it
// than the start from triangle 1, but less than twice as far. Seen from afar a triangle's
// incoming directions vary little, so its mapping into the other triangle's plane is the less
// expanding one; but where the other end lies much nearer its own triangle, the law there (the
// second vertex of the reversed search) turns fast across that triangle, and the reversed
// search pays in pieces what its mapping saved. Measured over every query of four renders at
// 12x12, each searched both ways to completion and timed (the first budget as below), in ms of
// solving: teapot-like gold RR 441 beginning from the first vertex, 203 by this rule (120
// without the upper bound, 64 for the better start of each query); Spot gold RR 626 -> 627 (691
// without the bound); Spot glass TT 606 -> 605 (654); fandisk gold RR 18 -> 19 (16). RT keeps
// its reflection first: its reverse, TR, rebuilds each piece's polynomials, against splitting
// nets.
bool begin_reversed(const ChainQuery &q) {
    if (q.reflect[0] != q.reflect[1]) return false;
    const Vec3 c1 = q.p0[0] + (1.0 / 3.0) * (q.e1[0] + q.e2[0]), c2 = q.p0[1] + (1.0 / 3.0) * (q.e1[1] + q.e2[1]);
    const double da = norm(q.a - c1), db = norm(q.b - c2);
    return db > da && db < 2.0 * da;
}

// The search of q, completed by the search of the reversed query where it leaves pieces
// unsettled; false when the chains found are not certified complete (the query is then counted
// as truncated).
//
// Where one search leaves pieces of its triangle 1 unsettled, the other (the path from the
// other end; an RT's reverse, TR, runs the refraction-first search) maps in other coordinates:
// a base point or a near-degenerate curve of one mapping is, as a rule, a regular point of the
// other (a chain with x1 near the shared edge of two neighbours, grazing triangle 2, has x2 well
// inside triangle 2). The chains of both go to col, those of the reversed search polished again
// in q's own frame (so that the same root found by both rounds to the same value, and a point
// where Newton's method stalled beside a fold, a residual of 1e-10 a micron from the root,
// moves onto its root). The query is complete when either search settles every piece, or when
// no chain can have x1 in a piece the one left and x2 in one the other left: every chain then
// lies in a piece one of them settled.
//
// The first search (begin_reversed picks which) runs on kPairFirstPieces: a query whose first
// search the budget stops is, as measured, one the other search settles outright (RR chains
// grazing a neighbour: 37 of 60 ran the 8,192-bisection budget, 0.27 s each, and the reversed
// search then took 30 to 300 pieces). Only where the second does not settle is the first run
// again on the full budget.
bool search_complete(const ChainQuery &q, const SolverConfig &cfg, Collector &col, const UvBox *domain) {
    auto cancelled = [&] { return cfg.cancel && cfg.cancel->load(std::memory_order_relaxed); };
    col.set_root(domain);
    const bool reversed_first = cfg.pair_choose_start && begin_reversed(q);
    // Most queries are settled by q's own first search: they build no reversed query (a copy of
    // q, and 32 solutions initialised).
    if (!reversed_first) {
        col.restart(kPairFirstPieces);
        run_search(q, cfg, col);
        if (!col.unresolved) return true;
        if (cancelled()) return false;
    }
    const ChainQuery r = reversed_query(q);
    ChainSolution rout[kMaxChainSolutions];
    Collector rc{r, cfg, std::span<ChainSolution>(rout, kMaxChainSolutions), col.st};
    rc.set_root(domain ? domain + 1 : nullptr);
    auto done = [&](bool complete) {
        for (int j = 0; j < rc.count; ++j) {
            double uv[kMaxChain][2] = {{rout[j].uv[1][0], rout[j].uv[1][1]}, {rout[j].uv[0][0], rout[j].uv[0][1]}};
            col.keep(uv);
        }
        return complete;
    };
    if (reversed_first) {
        rc.restart(kPairFirstPieces);
        run_search(r, cfg, rc);
        if (!rc.unresolved) return done(true);
        if (cancelled()) return done(false);
    }
    Collector &first = reversed_first ? rc : col, &second = reversed_first ? col : rc;
    second.restart(kPairMaxPieces);
    run_search(second.q, cfg, second);
    if (!second.unresolved) return done(true);
    if (first.out_of_budget) {
        first.restart(kPairMaxPieces);
        run_search(first.q, cfg, first);
        if (!first.unresolved) return done(true);
    }
    return done(unsettled_pairs_excluded(q, col, rc));
}

int solve_chain_polynomial(const ChainQuery &q, const SolverConfig &cfg, std::span<ChainSolution> out, SolveStats *stats,
                           const UvBox *domain) {
    SolveStats local;
    SolveStats &st = stats ? *stats : local;
    ++st.queries;
    if (q.k != 2 || (!q.reflect[0] && q.reflect[1])) return 0;
    if (cfg.exclusion_test && chain_excluded(q)) {
        ++st.excluded;
        return 0;
    }
    if (cfg.stop_after_stage <= 1) return 0;  // benchmarks: the pair test alone
    Collector col{q, cfg, out, st};
    if (!search_complete(q, cfg, col, domain)) ++st.truncated;
    const int count = chain_fold_twins(q, cfg, out, col.count, st);
    finish_chain_solutions(q, out, count);
    st.accepted += count;
    return count;
}

int solve_two_vertex(const char types_in[2], const Triangle tris_in[2], const Vec3 &a_in, const Vec3 &b_in,
                     const SolverConfig &cfg, std::span<ChainSolution> out, SolveStats *stats, bool *side_rejected,
                     const UvBox *domain_in) {
    // The polynomial solver maps from a reflection or through TT; TR is solved as the reversed
    // RT (the law at every vertex is reciprocal) and its vertices swapped back.
    const bool reverse = cfg.method == Method::polynomial && types_in[0] == 'T' && types_in[1] == 'R';
    char types[2] = {types_in[0], types_in[1]};
    Triangle tris[2] = {tris_in[0], tris_in[1]};
    Vec3 a = a_in, b = b_in;
    UvBox domain[2];
    if (domain_in) {
        domain[0] = domain_in[0];
        domain[1] = domain_in[1];
    }
    if (reverse) {
        std::swap(tris[0], tris[1]);
        std::swap(types[0], types[1]);
        std::swap(a, b);
        std::swap(domain[0], domain[1]);
    }
    ChainQuery q;
    if (side_rejected) *side_rejected = false;
    if (!make_chain_query(std::span<const char>(types, 2), std::span<const Triangle>(tris, 2), a, b, q)) {
        if (side_rejected) *side_rejected = true;
        return 0;
    }
    const int m = cfg.method == Method::polynomial ? solve_chain_polynomial(q, cfg, out, stats, domain_in ? domain : nullptr)
                                                   : solve_chain_newton(q, cfg, out, stats);
    if (reverse) {
        for (int j = 0; j < m; ++j) {
            std::swap(out[j].uv[0][0], out[j].uv[1][0]);
            std::swap(out[j].uv[0][1], out[j].uv[1][1]);
            std::swap(out[j].x[0], out[j].x[1]);
        }
        sort_chain_solutions(out, m);
    }
    return m;
}

}  // namespace specpoly
