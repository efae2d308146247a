// Binomial coefficients C(n, k) for n, k <= kMaxBinomial, built once at compile time: the one
// table the Bernstein conversions (bernstein.hpp) and root isolation (roots.hpp) share. Entries
// are exact for n <= 56 (all below 2^53); the solver's polynomials have degree 22 at most.
#pragma once

namespace specpoly::detail {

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

}  // namespace specpoly::detail
