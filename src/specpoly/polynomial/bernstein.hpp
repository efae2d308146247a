// Bernstein form of a bivariate polynomial on the unit triangle u, v >= 0, u + v <= 1, its range
// bounds and those of its partial derivatives (Farin, "Triangular Bernstein-Bezier patches",
// CAGD 1986). By the convex hull property the values of p on the triangle lie between its
// smallest and largest Bernstein coefficient; the bound tightens quadratically as the triangle
// shrinks, which is what makes subdivision with exclusion converge (two-vertex chains, pair.cpp).
#pragma once

#include <algorithm>
#include <cmath>

#include "specpoly/math/rounding.hpp"
#include "specpoly/polynomial/binomial.hpp"
#include "specpoly/polynomial/poly2.hpp"

namespace specpoly {

// Bernstein coefficients b[i][j] (i + j <= D) of p on the unit triangle: p = sum b_ij B_ijk with
// B_ijk = D! / (i! j! k!) u^i v^j (1 - u - v)^k, k = D - i - j. From u^k v^l = sum over i >= k,
// j >= l of C(i, k) C(j, l) / (C(D, k) C(D - k, l)) B_ij, applied in two passes (O(D^3)).
template <int D>
struct Bernstein2 {
    static_assert(D <= detail::kMaxBinomial);
    double b[D + 1][D + 1] = {};

    Bernstein2() = default;
    explicit Bernstein2(const Poly2<D> &p) {
        const auto &C = detail::kBinomial.c;
        double a[D + 1][D + 1];
        for (int k = 0; k <= D; ++k)
            for (int l = 0; l <= D - k; ++l) a[k][l] = p.c[k][l] / (C[D][k] * C[D - k][l]);
        double t[D + 1][D + 1] = {};  // t[k][j] = sum_{l <= j} C(j, l) a[k][l]
        for (int k = 0; k <= D; ++k)
            for (int j = 0; j <= D - k; ++j) {
                double s = 0.0;
                for (int l = 0; l <= j; ++l) s += C[j][l] * a[k][l];
                t[k][j] = s;
            }
        for (int i = 0; i <= D; ++i)
            for (int j = 0; j <= D - i; ++j) {
                double s = 0.0;
                for (int k = 0; k <= i; ++k) s += C[i][k] * t[k][j];
                b[i][j] = s;
            }
    }

    [[nodiscard]] Range range() const {
        Range r{b[0][0], b[0][0]};
        for (int i = 0; i <= D; ++i)
            for (int j = 0; j <= D - i; ++j) {
                r.lo = std::min(r.lo, b[i][j]);
                r.hi = std::max(r.hi, b[i][j]);
            }
        return r;
    }

    // Bounds of dp/du and dp/dv on the triangle: their Bernstein coefficients (degree D - 1) are
    // D (b[i+1][j] - b[i][j]) and D (b[i][j+1] - b[i][j]).
    void derivative_ranges(Range &du, Range &dv) const {
        if constexpr (D == 0) {
            du = dv = Range{};
        } else {
            du = Range{1e300, -1e300};
            dv = du;
            for (int i = 0; i < D; ++i)
                for (int j = 0; j < D - i; ++j) {
                    const double x = D * (b[i + 1][j] - b[i][j]), y = D * (b[i][j + 1] - b[i][j]);
                    du.lo = std::min(du.lo, x);
                    du.hi = std::max(du.hi, x);
                    dv.lo = std::min(dv.lo, y);
                    dv.hi = std::max(dv.hi, y);
                }
        }
    }
};

// p(u, v) with its gradient (Horner in u over Horner rows in v).
template <int D>
void eval_with_gradient(const Poly2<D> &p, double u, double v, double &f, double &fu, double &fv) {
    f = fu = fv = 0.0;
    for (int i = D; i >= 0; --i) {
        double row = 0.0, drow = 0.0;
        for (int j = D - i; j >= 0; --j) {
            drow = drow * v + row;
            row = row * v + p.c[i][j];
        }
        fu = fu * u + f;
        f = f * u + row;
        fv = fv * u + drow;
    }
}

// --- Packed triangular Bernstein nets and their subdivision ------------------------------------
//
// A net of degree N on a triangle (P0, P1, P2) stores b[tri_index<N>(i, j)] for the multi-index
// (N - i - j, i, j): i counts P1, j counts P2 (so on the unit triangle i is the power of u and j
// of v, as in Bernstein2). Subdividing a net is exact up to one rounding per blend and needs no
// geometry, which makes it the cheap way to refine bounds (de Casteljau; Farin, "Curves and
// Surfaces for CAGD", ch. 18).

template <int N>
inline constexpr int kTriSize = (N + 1) * (N + 2) / 2;

template <int N>
[[nodiscard]] constexpr int tri_index(int i, int j) {
    return j * (N + 1) - j * (j - 1) / 2 + i;
}

// The net of a Bernstein2 (same degree).
template <int N>
void pack(const Bernstein2<N> &B, double *b) {
    for (int j = 0; j <= N; ++j)
        for (int i = 0; i <= N - j; ++i) b[tri_index<N>(i, j)] = B.b[i][j];
}

// Range of a net, and max |b| (for rounding bounds).
template <int N>
[[nodiscard]] Range net_range(const double *b) {
    Range r{b[0], b[0]};
    for (int k = 1; k < kTriSize<N>; ++k) {
        r.lo = std::min(r.lo, b[k]);
        r.hi = std::max(r.hi, b[k]);
    }
    return r;
}

// Ranges of the derivatives along P1 - P0 and P2 - P0 (local coordinates of the net).
template <int N>
void net_derivative_ranges(const double *b, Range &du, Range &dv) {
    double ulo = 1e300, uhi = -1e300, vlo = 1e300, vhi = -1e300;
    const double *row = b;
    for (int j = 0; j < N; ++j) {
        const double *next = row + (N + 1 - j);  // row j + 1
        for (int i = 0; i < N - j; ++i) {
            const double x = row[i + 1] - row[i], y = next[i] - row[i];
            ulo = std::min(ulo, x);
            uhi = std::max(uhi, x);
            vlo = std::min(vlo, y);
            vhi = std::max(vhi, y);
        }
        row = next;
    }
    du = {N * ulo, N * uhi};
    dv = {N * vlo, N * vhi};
}

namespace detail {

// For a split of edge (ea, eb): the parent index of (P_ea: m - t, P_eb: t, P_c: g), layer by layer
// (g = 0..N, t = 0..N - g), in one flat table.
template <int N>
struct SplitTable {
    int index[3][kTriSize<N>];  // edge e = (e, (e + 1) % 3), the third corner (e + 2) % 3
    constexpr SplitTable() : index{} {
        for (int e = 0; e < 3; ++e) {
            const int ea = e, eb = (e + 1) % 3, ec = (e + 2) % 3;
            int k = 0;
            for (int g = 0; g <= N; ++g)
                for (int t = 0; t <= N - g; ++t) {
                    int cnt[3] = {0, 0, 0};
                    cnt[ea] = N - g - t;
                    cnt[eb] = t;
                    cnt[ec] = g;
                    index[e][k++] = tri_index<N>(cnt[1], cnt[2]);
                }
        }
    }
};
template <int N>
inline constexpr SplitTable<N> kSplitTable{};

}  // namespace detail

// Splits the net at the midpoint M of its edge e = (P_e, P_{e+1 mod 3}) (P_c the third corner)
// into the nets of (P_e, M, P_c) and (M, P_{e+1}, P_c): per layer of equal P_c count, the de
// Casteljau subdivision of a curve at 1/2 (N^3 / 6 blends). The children's layers are their
// rows j = g, so they are written contiguously.
template <int N>
void split_net(const double *b, int e, double *left, double *right) {
    const int *idx = detail::kSplitTable<N>.index[e];
    double x[N + 1];
    for (int g = 0, k = 0; g <= N; ++g) {
        const int m = N - g;
        double *l = left + tri_index<N>(0, g), *r = right + tri_index<N>(0, g);
        for (int t = 0; t <= m; ++t) x[t] = b[idx[k + t]];
        k += m + 1;
        l[0] = x[0];
        r[m] = x[m];
        for (int s = 1; s <= m; ++s) {
            for (int t = 0; t <= m - s; ++t) x[t] = 0.5 * (x[t] + x[t + 1]);
            l[s] = x[0];
            r[m - s] = x[m - s];
        }
    }
}

// The monomial form in the net's local coordinates: the coefficient of u^k v^l is
// C(N, k) C(N - k, l) (Delta_u^k Delta_v^l b)_00 (forward differences along i and j).
template <int N>
void net_to_monomial(const double *b, Poly2<N> &p) {
    const auto &C = detail::kBinomial.c;
    double w[N + 1][N + 1];  // w[i][j] = (Delta_v^l b)_ij, valid for i + j <= N - l
    for (int j = 0; j <= N; ++j)
        for (int i = 0; i <= N - j; ++i) w[i][j] = b[tri_index<N>(i, j)];
    p = Poly2<N>{};
    double r[N + 1];
    for (int l = 0; l <= N; ++l) {
        const int m = N - l;
        for (int i = 0; i <= m; ++i) r[i] = w[i][0];
        for (int k = 0; k <= m; ++k) {
            p.c[k][l] = C[N][k] * C[N - k][l] * r[0];
            for (int i = 0; i < m - k; ++i) r[i] = r[i + 1] - r[i];
        }
        for (int i = 0; i < m; ++i)
            for (int j = 0; j < m - i; ++j) w[i][j] = w[i][j + 1] - w[i][j];
    }
}

// The value of a net at local (u, v) by de Casteljau's algorithm (convex combinations only: as
// accurate as the net itself, unlike the monomial form at high degree).
template <int N>
[[nodiscard]] double net_value(const double *b, double u, double v) {
    const double w = 1.0 - u - v;
    double x[N + 1][N + 1];
    for (int j = 0; j <= N; ++j)
        for (int i = 0; i <= N - j; ++i) x[i][j] = b[tri_index<N>(i, j)];
    for (int r = N; r > 0; --r)
        for (int j = 0; j < r; ++j)
            for (int i = 0; i < r - j; ++i) x[i][j] = w * x[i][j] + u * x[i + 1][j] + v * x[i][j + 1];
    return x[0][0];
}

}  // namespace specpoly
