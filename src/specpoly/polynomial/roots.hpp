// Certified real-root isolation of a univariate polynomial on an interval.
//
// Method: the polynomial is mapped to t in [0, 1] and written in the Bernstein basis. By
// Descartes' rule of signs for Bernstein coefficients, the number of sign variations V bounds
// the number of roots in the interval and has the same parity; V = 0 proves there is none and
// V = 1 proves there is exactly one, which is then found by Newton's method safeguarded by
// bisection on its sign-change bracket. Otherwise the interval is split in half by de Casteljau
// subdivision (which is numerically stable: convex combinations only) and both halves are
// examined. This is as certain as derivative recursion (Yuksel, HPG 2022) and cheaper when most
// intervals hold no root, which is the common case in rendering (one O(d^2) conversion, then exit).
//
// Floating point: a Bernstein coefficient whose magnitude is below the rounding bound `tol` has
// an unknown sign and counts as a wildcard: an interval is dismissed only if no choice of those
// signs gives a variation, and declared to hold one root only if every choice gives exactly one.
// Otherwise it is split, down to `min_width`, where one point of it is reported as a candidate
// (a cluster of close or multiple roots). A root is therefore never dropped because of a rounding-level sign error;
// candidates that are not roots are removed by the caller's polish and validation.
// No allocation, no exceptions: work space lives on the stack, sized by MaxDeg.
#pragma once

#include <algorithm>
#include <utility>
#include <cmath>
#include <limits>

#include "specpoly/math/constants.hpp"
#include "specpoly/polynomial/binomial.hpp"

namespace specpoly {

struct RootStatus {
    int count = 0;            // roots written
    bool truncated = false;   // more roots/candidates than max_out, or the interval budget ran out
    bool degenerate = false;  // the polynomial is zero to rounding everywhere on the interval
};

struct RootConfig {
    // Subintervals narrower than this fraction of (hi - lo) with an undecided sign pattern are
    // reported as one candidate at their midpoint.
    double min_width = 1e-12;
    // Budget of subintervals examined; protects against a polynomial that is noise-level over a
    // wide range (a degenerate input), for which `degenerate` or `truncated` is reported.
    int max_intervals = 2048;
    // Newton/bisection stops when a step or the bracket is this small relative to (hi - lo).
    // The solver polishes every root on the exact law afterwards, so 1e-13 is plenty there.
    double x_tol = 1e-13;
};

// Real roots of p(x) = sum_{i<=deg} coef[i] x^i in [lo, hi], written in increasing order to
// out[0..max_out). Requires deg <= MaxDeg <= 64 and lo < hi.
template <int MaxDeg>
RootStatus find_real_roots(const double *coef, int deg, double lo, double hi, double *out, int max_out,
                           const RootConfig &cfg = {}) {
    static_assert(MaxDeg >= 1 && MaxDeg <= detail::kMaxBinomial);
    RootStatus st;
    while (deg >= 0 && coef[deg] == 0.0) --deg;  // exact zeros only: tiny leading terms are harmless here
    if (deg <= 0) {
        st.degenerate = (deg < 0);
        return st;
    }
    const double w = hi - lo;

    // q(t) = p(lo + w t) by Horner composition with the linear map: O(d^2).
    double q[MaxDeg + 1] = {};
    for (int i = deg; i >= 0; --i) {
        // q <- q * (lo + w t) + coef[i]
        for (int k = deg - i; k >= 1; --k) q[k] = q[k] * lo + q[k - 1] * w;
        q[0] = q[0] * lo + coef[i];
    }
    // Monomial to Bernstein on [0, 1]: b_k = sum_{i<=k} C(k,i)/C(d,i) q_i.
    double b0[MaxDeg + 1];
    double scale = 0.0;
    for (int k = 0; k <= deg; ++k) {
        double s = 0.0;
        for (int i = 0; i <= k; ++i) s += detail::kBinomial.c[k][i] / detail::kBinomial.c[deg][i] * q[i];
        b0[k] = s;
        scale = std::max(scale, std::fabs(s));
    }
    if (scale == 0.0) {
        st.degenerate = true;
        return st;
    }
    // Rounding bound of the conversion and of every later de Casteljau step (each coefficient is a
    // convex combination, so absolute errors do not grow beyond a small multiple of eps * scale).
    const double eps = kEps;
    const double tol = 8.0 * (deg + 1) * (deg + 1) * eps * scale;

    // Depth-first stack of pending intervals [t0, t0 + width] with their Bernstein coefficients.
    struct Item {
        double t0, width;
        double b[MaxDeg + 1];
    };
    constexpr int kStack = 64;
    Item stack[kStack];
    int top = 0;
    stack[top].t0 = 0.0;
    stack[top].width = 1.0;
    std::copy(b0, b0 + deg + 1, stack[top].b);
    ++top;

    int examined = 0;
    auto emit = [&](double x) {
        if (st.count < max_out)
            out[st.count++] = x;
        else
            st.truncated = true;
    };
    // Adjacent cluster intervals (see below) are reported once.
    const double cluster_gap = 4.0 * cfg.min_width * w;
    bool cluster_open = false;
    double cluster_end = 0.0, cluster_f = 0.0;

    while (top > 0) {
        Item it = stack[--top];
        if (++examined > cfg.max_intervals) {
            st.truncated = true;
            break;
        }
        // Sign variations with undecided coefficients as wildcards: the fewest and the most
        // over every sign they could have (a two-state scan: the sign of the last coefficient).
        // A small coefficient inside a run that changes sign once, (-, -, ?, +), cannot change
        // the count, so ordinary roots are still isolated when coefficients get small.
        constexpr int kNone = 1 << 20;
        int vmin[2] = {0, 0}, vmax[2] = {0, 0};  // index 0: last sign negative, 1: positive
        for (int k = 0; k <= deg; ++k) {
            const double bk = it.b[k];
            const bool can_neg = bk < tol, can_pos = bk > -tol;
            int nmin[2] = {kNone, kNone}, nmax[2] = {-kNone, -kNone};
            for (int s = 0; s < 2; ++s) {
                if (!(s ? can_pos : can_neg)) continue;
                if (k == 0) {
                    nmin[s] = nmax[s] = 0;
                    continue;
                }
                for (int p = 0; p < 2; ++p) {
                    if (vmin[p] == kNone) continue;
                    nmin[s] = std::min(nmin[s], vmin[p] + (p != s));
                    nmax[s] = std::max(nmax[s], vmax[p] + (p != s));
                }
            }
            for (int s = 0; s < 2; ++s) {
                vmin[s] = nmin[s] == kNone ? kNone : nmin[s];
                vmax[s] = nmax[s];
            }
        }
        const int lo_var = std::min(vmin[0], vmin[1]);
        const int hi_var = std::max(vmax[0], vmax[1]);
        if (hi_var == 0) continue;  // proven root-free
        const double x0 = lo + w * it.t0, x1 = lo + w * (it.t0 + it.width);
        if (lo_var == 1 && hi_var == 1) {
            // Exactly one simple root; b_0 and b_d are the endpoint values and differ in sign.
            double a = x0, c = x1;
            const double fa_sign = it.b[0] > 0.0 ? 1.0 : -1.0;
            double x = 0.5 * (a + c);
            for (int iter = 0; iter < 100; ++iter) {
                // Horner on the original coefficients: |x| is O(1) in every caller's domain.
                double f = 0.0, df = 0.0;
                for (int i = deg; i >= 0; --i) {
                    df = df * x + f;
                    f = f * x + coef[i];
                }
                if (f == 0.0) break;
                if ((f > 0.0) == (fa_sign > 0.0))
                    a = x;
                else
                    c = x;
                double xn = (df != 0.0) ? x - f / df : 0.5 * (a + c);
                if (!(xn > std::min(a, c) && xn < std::max(a, c))) xn = 0.5 * (a + c);
                const bool done = std::fabs(xn - x) <= cfg.x_tol * w || std::fabs(c - a) <= cfg.x_tol * w;
                x = xn;
                if (done) break;
            }
            emit(x);
            cluster_open = false;
            continue;
        }
        bool all_undecided = true;
        for (int k = 0; k <= deg && all_undecided; ++k) all_undecided = std::fabs(it.b[k]) <= tol;
        if (all_undecided || it.width <= cfg.min_width) {
            // p is zero to working precision over the whole interval (splitting cannot resolve
            // anything more), or the interval is as narrow as allowed: a cluster of close or
            // multiple roots. Report one point: of the interval's ends and midpoint, the one where
            // |p| is smallest (an exact root at an end, such as p(x) = x on [0, 1], is then
            // reported exactly). Consecutive such intervals form one cluster, reported once.
            const double xs[3] = {x0, 0.5 * (x0 + x1), x1};
            double best = xs[1], fbest = std::numeric_limits<double>::infinity();
            for (double x : xs) {
                double f = 0.0;
                for (int i = deg; i >= 0; --i) f = f * x + coef[i];
                if (std::fabs(f) < fbest) {
                    fbest = std::fabs(f);
                    best = x;
                }
            }
            if (cluster_open && x0 <= cluster_end + cluster_gap) {
                if (fbest < cluster_f) {
                    out[st.count - 1] = best;
                    cluster_f = fbest;
                }
            } else {
                emit(best);
                cluster_open = st.count > 0;
                cluster_f = fbest;
            }
            cluster_end = x1;
            continue;
        }
        if (top + 2 > kStack) {
            st.truncated = true;
            continue;
        }
        // de Casteljau at t = 1/2: left half in `left`, right half in place.
        Item right;
        Item &left = stack[top];
        right.width = left.width = 0.5 * it.width;
        left.t0 = it.t0;
        right.t0 = it.t0 + 0.5 * it.width;
        double tmp[MaxDeg + 1];
        std::copy(it.b, it.b + deg + 1, tmp);
        for (int r = 0; r <= deg; ++r) {
            left.b[r] = tmp[0];
            right.b[deg - r] = tmp[deg - r];
            for (int k = 0; k < deg - r; ++k) tmp[k] = 0.5 * (tmp[k] + tmp[k + 1]);
        }
        // Push right first so that the left half is examined first: roots come out increasing.
        stack[top + 1] = left;  // keep left on top
        stack[top] = right;
        top += 2;
    }
    std::sort(out, out + st.count);
    return st;
}

// Real roots of c0 + c1 x + c2 x^2 in [lo, hi], increasing, by the cancellation-free formula
// q = -(c1 + sign(c1) sqrt(disc)) / 2, roots q / c2 and c0 / q. A discriminant that is negative
// only at rounding level (a double root) gives the double root once. Returns the count (<= 2).
inline int quadratic_roots(const double *c, double lo, double hi, double *out) {
    const double a = c[2], b = c[1], k = c[0];
    double r[2];
    int n = 0;
    if (a == 0.0) {
        if (b != 0.0) r[n++] = -k / b;
    } else {
        double disc = b * b - 4.0 * a * k;
        const double eps = kEps;
        if (disc < 0.0 && -disc <= 16.0 * eps * (b * b + std::fabs(4.0 * a * k))) disc = 0.0;
        if (disc >= 0.0) {
            const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
            if (q == 0.0) {
                r[n++] = 0.0;  // b = k = 0
            } else {
                r[n++] = q / a;
                if (disc > 0.0) r[n++] = k / q;
            }
        }
    }
    int m = 0;
    for (int i = 0; i < n; ++i)
        if (r[i] >= lo && r[i] <= hi) out[m++] = r[i];
    if (m == 2 && out[0] > out[1]) std::swap(out[0], out[1]);
    return m;
}

}  // namespace specpoly
