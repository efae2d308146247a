// Polynomials in the Chebyshev basis on an interval, and certified real-root isolation for them
// (for the high-degree resultants of two-vertex chains: a degree-120 resultant cannot be
// written in the monomial basis, but Chebyshev interpolation of its values is well conditioned).
//
// p(x) = sum_{j<n} c_j T_j(t), t = (2x - lo - hi) / (hi - lo) in [-1, 1].
//
// Isolation: on a subinterval the polynomial is re-expanded in its own Chebyshev basis (values at
// that subinterval's Chebyshev points by Clenshaw, then a cosine transform), with a bound `err`
// on the absolute error of those coefficients (see below). Since |T_j| <= 1,
//   |c_0| > sum_{j>=1} |c_j| + err   proves p has no root there;
//   the same test on p' proves p monotone there, and then the end values decide (one root,
//   bracketed and refined by Newton with bisection fallback, or none).
// Otherwise the interval is halved, down to `min_width`, where one point is reported per cluster
// (close or multiple roots). As with the Bernstein isolator (roots.hpp), no root is lost to
// rounding; candidates that are not roots are removed by the caller's polish.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "specpoly/math/constants.hpp"
#include "specpoly/polynomial/roots.hpp"

namespace specpoly {

// Clenshaw evaluation of sum_{j<n} c_j T_j(t).
[[nodiscard]] inline double chebyshev_eval(const double *c, int n, double t) {
    double b1 = 0.0, b2 = 0.0;
    for (int j = n - 1; j >= 1; --j) {
        const double b0 = 2.0 * t * b1 - b2 + c[j];
        b2 = b1;
        b1 = b0;
    }
    return t * b1 - b2 + (n > 0 ? c[0] : 0.0);
}

// Chebyshev coefficients of the derivative d/dt (n - 1 of them), by the standard recurrence
// c'_{j-1} = c'_{j+1} + 2 j c_j, with c'_0 halved.
inline void chebyshev_derivative(const double *c, int n, double *d) {
    if (n <= 1) {
        d[0] = 0.0;
        return;
    }
    double next2 = 0.0, next1 = 0.0;  // c'_{j+1}, c'_j
    for (int j = n - 1; j >= 1; --j) {
        const double dj = next2 + 2.0 * j * c[j];  // c'_{j-1}
        d[j - 1] = dj;
        next2 = next1;
        next1 = dj;
    }
    d[0] *= 0.5;
}

// Chebyshev coefficients (n <= 256 of them) of the polynomial through values f[k] at the n
// Chebyshev points t_k = cos(pi (k + 1/2) / n).
inline void chebyshev_from_values(const double *f, int n, double *c) {
    // T_j(t_k) by the three-term recurrence in j for every point (no cosines in the O(n^2) loop)
    double t[256], tm1[256], tj[256];
    for (int k = 0; k < n; ++k) {
        t[k] = std::cos(kPi * (k + 0.5) / n);
        tm1[k] = 1.0;
        tj[k] = t[k];
    }
    for (int j = 0; j < n; ++j) {
        double s = 0.0;
        if (j == 0) {
            for (int k = 0; k < n; ++k) s += f[k];
        } else {
            for (int k = 0; k < n; ++k) s += f[k] * tj[k];
            for (int k = 0; k < n; ++k) {
                const double next = 2.0 * t[k] * tj[k] - tm1[k];
                tm1[k] = tj[k];
                tj[k] = next;
            }
        }
        c[j] = s * (j == 0 ? 1.0 : 2.0) / n;
    }
}

// Real roots in [lo, hi] of a polynomial p of degree < n <= MaxN given as a function: f(x) returns
// p(x). The error model: |f(x) - p(x)| <= abs_error + rel_error |p(x)| (evaluation rounding).
// Each piece's Chebyshev coefficients come from f at that piece's n Chebyshev points (exact
// interpolation of a degree < n polynomial), so the error bound is local: where p is small, so is
// its error, whatever p's dynamic range over [lo, hi] (a resultant of degree 120 spans many orders
// of magnitude; one global interpolant would bury its small regions in rounding). Values off by
// at most e give coefficients off by at most 2 e, plus the transform's own rounding; then
// trailing coefficients below that bound are dropped, their size added. O(n) evaluations of f
// and O(n^2) flops per piece.
template <int MaxN, class F>
RootStatus chebyshev_function_roots(F &&f, int n, double lo, double hi, double abs_error, double rel_error, double *out,
                                    int max_out, const RootConfig &cfg = {}) {
    const double eps = kEps;
    RootStatus st;
    if (n < 1 || n > MaxN) {
        st.degenerate = true;
        return st;
    }
    struct Piece {
        double a, b;  // subinterval of [-1, 1]
    };
    constexpr int kStack = 64;
    Piece stack[kStack];
    int top = 0;
    stack[top++] = {-1.0, 1.0};
    const double w = hi - lo;
    auto to_x = [&](double t) { return lo + 0.5 * (t + 1.0) * w; };
    auto emit = [&](double x) {
        if (st.count < max_out)
            out[st.count++] = x;
        else
            st.truncated = true;
    };
    double cluster_end = -2.0;
    bool cluster_open = false, any_nonzero = false;
    int examined = 0;
    double c[MaxN], d[MaxN], vals[MaxN];
    while (top > 0) {
        const Piece pc = stack[--top];
        if (++examined > cfg.max_intervals) {
            st.truncated = true;
            break;
        }
        double vmax = 0.0;
        for (int k = 0; k < n; ++k) {
            const double tk = std::cos(kPi * (k + 0.5) / n);
            vals[k] = f(to_x(pc.a + 0.5 * (tk + 1.0) * (pc.b - pc.a)));
            vmax = std::max(vmax, std::fabs(vals[k]));
        }
        any_nonzero = any_nonzero || vmax > 0.0;
        chebyshev_from_values(vals, n, c);
        double err = 2.0 * (abs_error + rel_error * vmax) + 4.0 * n * eps * vmax;
        // trailing coefficients below the error are dropped, their size joins the error
        int m = n;
        double dropped = 0.0;
        while (m > 1 && dropped + std::fabs(c[m - 1]) <= err) dropped += std::fabs(c[--m]);
        err += dropped;
        double rest = 0.0;
        for (int j = 1; j < m; ++j) rest += std::fabs(c[j]);
        if (std::fabs(c[0]) > rest + err) continue;  // no root on this piece
        // Monotone? The derivative of the error part is bounded by Markov: (m - 1)^2 err.
        chebyshev_derivative(c, m, d);
        double drest = 0.0;
        for (int j = 1; j < m - 1; ++j) drest += std::fabs(d[j]);
        const double derr = err * std::max(1.0, (m - 1.0) * (m - 1.0)) + 4.0 * m * eps * (drest + std::fabs(d[0]));
        const double fa = chebyshev_eval(c, m, -1.0), fb = chebyshev_eval(c, m, 1.0);
        const bool ends_clear = std::fabs(fa) > err && std::fabs(fb) > err;
        if (m >= 2 && std::fabs(d[0]) > drest + derr && ends_clear) {
            if ((fa > 0.0) == (fb > 0.0)) continue;  // monotone without a sign change
            double l = -1.0, r = 1.0, t = 0.0;
            const bool left_pos = fa > 0.0;
            for (int iter = 0; iter < 100; ++iter) {
                const double fv = chebyshev_eval(c, m, t);
                if (fv == 0.0) break;
                if ((fv > 0.0) == left_pos)
                    l = t;
                else
                    r = t;
                const double df = chebyshev_eval(d, m - 1, t);
                double tn = df != 0.0 ? t - fv / df : 0.5 * (l + r);
                if (!(tn > l && tn < r)) tn = 0.5 * (l + r);
                const double span = pc.b - pc.a;
                const bool done = std::fabs(tn - t) * span <= 2.0 * cfg.x_tol || (r - l) * span <= 2.0 * cfg.x_tol;
                t = tn;
                if (done) break;
            }
            emit(to_x(pc.a + 0.5 * (t + 1.0) * (pc.b - pc.a)));
            cluster_open = false;
            continue;
        }
        // Zero to working precision over the whole piece, or as narrow as allowed: one cluster.
        const bool noise = std::fabs(c[0]) + rest <= 2.0 * err;
        if (noise || 0.5 * (pc.b - pc.a) <= cfg.min_width || top + 2 > kStack) {
            const double ts[3] = {-1.0, 0.0, 1.0};
            double best = 0.0, fbest = std::numeric_limits<double>::infinity();
            for (double t : ts) {
                const double fv = std::fabs(chebyshev_eval(c, m, t));
                if (fv < fbest) {
                    fbest = fv;
                    best = t;
                }
            }
            if (!(cluster_open && pc.a <= cluster_end + 4.0 * cfg.min_width)) {
                emit(to_x(pc.a + 0.5 * (best + 1.0) * (pc.b - pc.a)));
                cluster_open = true;
            }
            cluster_end = pc.b;
            if (top + 2 > kStack) st.truncated = true;
            continue;
        }
        const double mid = 0.5 * (pc.a + pc.b);
        stack[top++] = {mid, pc.b};  // right first: the left half is examined first
        stack[top++] = {pc.a, mid};
    }
    st.degenerate = !any_nonzero;
    std::sort(out, out + st.count);
    return st;
}

// Real roots in [lo, hi] of the Chebyshev series c[0..n) on [lo, hi], increasing. n <= MaxN.
// `coef_error`: a bound on the absolute error of the given coefficients (0 if exact). The series
// is evaluated by Clenshaw, whose rounding is at most 4 n eps sum |c| (|T_j| <= 1).
template <int MaxN>
RootStatus chebyshev_real_roots(const double *c_in, int n, double lo, double hi, double coef_error, double *out,
                                int max_out, const RootConfig &cfg = {}) {
    while (n > 0 && c_in[n - 1] == 0.0) --n;
    if (n == 0) {
        RootStatus st;
        st.degenerate = true;
        return st;
    }
    double scale = 0.0;
    for (int j = 0; j < n; ++j) scale += std::fabs(c_in[j]);
    const double abs_error = coef_error + 4.0 * n * kEps * scale;
    auto series = [&](double x) { return chebyshev_eval(c_in, n, (2.0 * x - lo - hi) / (hi - lo)); };
    return chebyshev_function_roots<MaxN>(series, n, lo, hi, abs_error, 0.0, out, max_out, cfg);
}

}  // namespace specpoly
