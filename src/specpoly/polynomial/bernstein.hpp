// Bernstein form of a bivariate polynomial on the unit triangle u, v >= 0, u + v <= 1, its range
// bounds and those of its partial derivatives (Farin, "Triangular Bernstein-Bezier patches",
// CAGD 1986). By the convex hull property the values of p on the triangle lie between its
// smallest and largest Bernstein coefficient; the bound tightens quadratically as the triangle
// shrinks, which is what makes subdivision with exclusion converge (issue 3, two-vertex chains).
#pragma once

#include <algorithm>
#include <cmath>

#include "specpoly/polynomial/poly2.hpp"

namespace specpoly {

// A closed interval [lo, hi].
struct Range {
    double lo = 0.0, hi = 0.0;
    [[nodiscard]] bool excludes_zero(double tol) const { return lo > tol || hi < -tol; }
};

namespace detail {

inline constexpr int kMaxBinomial = 64;

struct BinomialTable {
    double c[kMaxBinomial + 1][kMaxBinomial + 1] = {};
    constexpr BinomialTable() {
        for (int n = 0; n <= kMaxBinomial; ++n) {
            c[n][0] = 1.0;
            for (int k = 1; k <= n; ++k) c[n][k] = c[n - 1][k - 1] + (k < n ? c[n - 1][k] : 0.0);
        }
    }
};
inline constexpr BinomialTable kBinomial{};

}  // namespace detail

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

// Interval arithmetic (outward rounding is not needed: callers compare against tolerances far
// above the rounding of these few operations).
[[nodiscard]] inline Range operator+(Range a, Range b) { return {a.lo + b.lo, a.hi + b.hi}; }
[[nodiscard]] inline Range operator-(Range a, Range b) { return {a.lo - b.hi, a.hi - b.lo}; }
[[nodiscard]] inline Range operator*(Range a, Range b) {
    const double p[4] = {a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi};
    return {std::min(std::min(p[0], p[1]), std::min(p[2], p[3])), std::max(std::max(p[0], p[1]), std::max(p[2], p[3]))};
}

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

}  // namespace specpoly
