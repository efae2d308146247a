// Hidden-variable elimination: the Bézout matrix of two polynomials in u whose coefficients are
// polynomials in v, and its determinant r(v) expanded exactly (METHOD.md section 3.3).
//
// A(u, v) = sum_i a_i(v) u^i and B(u, v) = sum_i b_i(v) u^i, both of u-degree at most n.
// The n x n Bézout matrix (Fan et al. 2024, slides "Bézout resultant") has entries
//     R_ij(v) = sum_{k=0}^{min(i, n-1-j)} a_{i-k} b_{j+1+k} - b_{i-k} a_{j+1+k},
// and det R(v) = 0 exactly where A(., v) and B(., v) share a root u (or both leading
// coefficients vanish). For total degrees dA, dB (a_i of degree dA - i, b_i of degree dB - i)
// entry (i, j) has degree at most dA + dB - 1 - i - j and every term of the determinant has
// degree at most dA * dB, so with structural degrees the bound holds by construction.
#pragma once

#include <algorithm>
#include <bit>
#include <cstdint>

#include "specpoly/polynomial/poly1.hpp"

namespace specpoly {

// The largest degree of a leading principal-row minor during the expansion below, for total
// degrees dA, dB: max over k of (k + 1)(dA + dB - 1 - k). Capacities are sized from it.
[[nodiscard]] constexpr int bezout_minor_degree_bound(int dA, int dB) {
    const int n = std::max(dA, dB);
    int best = 0;
    for (int k = 0; k < n; ++k) best = std::max(best, (k + 1) * (dA + dB - 1 - k));
    return best;
}

// Fills R (row-major, n x n) from a[0..n], b[0..n]. Entries get the structural degree of their
// terms. Requires n <= MaxN and entry degrees < Cap.
//
// hybrid_m < n selects the hybrid Bezout matrix for deg_u a = hybrid_m < deg_u b = n: rows
// hybrid_m..n-1 are replaced by the coefficients of u^k a(u), k = 0..n-1-hybrid_m (Sylvester rows).
// Then det = +-Res(a, b) exactly, whereas the plain Bezout determinant is lc(b)^(n-m) Res(a, b):
// when lc(b) is small that factor makes det R tiny against the terms it is summed from, and the
// expansion loses most of its digits (measured: 3 significant digits left for the T system).
template <int MaxN, int Cap, int CapIn>
constexpr void bezout_matrix(const Poly1<CapIn> *a, const Poly1<CapIn> *b, int n, Poly1<Cap> (&R)[MaxN][MaxN],
                             int hybrid_m = -1) {
    const int m = (hybrid_m >= 0 && hybrid_m < n) ? hybrid_m : n;
    for (int i = 0; i < m; ++i)
        for (int j = 0; j < n; ++j) {
            Poly1<Cap> e;
            const int kmax = std::min(i, n - 1 - j);
            for (int k = 0; k <= kmax; ++k) {
                add_product(e, 1.0, a[i - k], b[j + 1 + k]);
                add_product(e, -1.0, b[i - k], a[j + 1 + k]);
            }
            R[i][j] = e;
        }
    for (int i = m; i < n; ++i)
        for (int j = 0; j < n; ++j) {
            Poly1<Cap> e;
            const int l = j - (i - m);
            if (l >= 0 && l <= m) add_product(e, 1.0, a[l], Poly1<1>::constant(1.0));
            R[i][j] = e;
        }
}

// Capacity (max degree + 1) that every minor of a hybrid or plain Bezout matrix of total
// degrees dA <= dB fits in: the sum over rows of the largest entry degree.
[[nodiscard]] constexpr int bezout_capacity(int dA, int dB) {
    return std::max(dA * (dA + dB - 1) + (dB - dA) * dA, bezout_minor_degree_bound(dA, dB)) + 1;
}

// Exact determinant of an n x n matrix of polynomials by Laplace expansion over column subsets:
// minor[mask] is the determinant of rows 0..popcount(mask)-1 restricted to the columns in mask,
// built row by row, n 2^(n-1) polynomial products in all (32 for n = 4, 192 for n = 6).
// No pivoting is needed: the arithmetic is on coefficients, not on values.
template <int MaxN, int Cap, int CapE>
constexpr void polynomial_determinant(const Poly1<CapE> (&R)[MaxN][MaxN], int n, Poly1<Cap> &det) {
    static_assert(MaxN <= 12);
    Poly1<Cap> minor[1u << MaxN];
    const std::uint32_t full = (1u << n) - 1u;
    for (int j = 0; j < n; ++j) {
        minor[1u << j].deg = -1;
        add_product(minor[1u << j], 1.0, R[0][j], Poly1<1>::constant(1.0));
    }
    // Enumerate masks in order of popcount so every (k-1)-row minor exists before it is used.
    for (int k = 1; k < n; ++k) {
        for (std::uint32_t mask = 1; mask <= full; ++mask) {
            if (std::popcount(mask) != k + 1) continue;
            Poly1<Cap> m;
            int pos = 0;  // position of column j among the columns of mask
            for (int j = 0; j < n; ++j) {
                if (!(mask & (1u << j))) continue;
                const double sign = ((k + pos) & 1) ? -1.0 : 1.0;
                add_product(m, sign, R[k][j], minor[mask & ~(1u << j)]);
                ++pos;
            }
            minor[mask] = m;
        }
    }
    det = minor[full];
}

}  // namespace specpoly
