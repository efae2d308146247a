// Bindings of the polynomial machinery, for tests and for users who eliminate their own systems.
#include <stdexcept>
#include <string>

#include "common.hpp"
#include "specpoly/polynomial/bezout.hpp"
#include "specpoly/polynomial/chebyshev.hpp"
#include "specpoly/polynomial/roots.hpp"

namespace specpoly::bindings {

namespace {

constexpr int kMaxN = 6;     // largest u-degree accepted
constexpr int kCap = 80;     // enough for every minor of a 6 x 6 matrix of degree-12 entries

std::vector<double> resultant(const InArray &a, const InArray &b) {
    if (a.ndim() != 2 || b.ndim() != 2) throw std::invalid_argument("a, b: expected 2-D coefficient arrays c[i][j] of u^i v^j");
    const int ra = static_cast<int>(a.shape(0)), ca = static_cast<int>(a.shape(1));
    const int rb = static_cast<int>(b.shape(0)), cb = static_cast<int>(b.shape(1));
    const int n = std::max(ra, rb) - 1;
    if (n < 1 || n > kMaxN) throw std::invalid_argument("a, b: u-degree must be between 1 and 6");
    if (ca > 13 || cb > 13) throw std::invalid_argument("a, b: v-degree must be at most 12");
    Poly1<16> pa[kMaxN + 1], pb[kMaxN + 1];
    for (int i = 0; i <= n; ++i) {
        if (i < ra) {
            pa[i].deg = ca - 1;
            for (int j = 0; j < ca; ++j) pa[i].c[j] = a.data()[i * ca + j];
        }
        if (i < rb) {
            pb[i].deg = cb - 1;
            for (int j = 0; j < cb; ++j) pb[i].c[j] = b.data()[i * cb + j];
        }
    }
    static thread_local Poly1<32> R[kMaxN][kMaxN];
    bezout_matrix<kMaxN, 32>(pa, pb, n, R);
    Poly1<kCap> det;
    polynomial_determinant<kMaxN, kCap>(R, n, det);
    std::vector<double> out(static_cast<size_t>(std::max(det.deg, 0) + 1), 0.0);
    for (int i = 0; i <= det.deg; ++i) out[static_cast<size_t>(i)] = det.c[static_cast<size_t>(i)];
    return out;
}

}  // namespace

void def_polynomial(nb::module_ &m) {
    m.def(
        "bezout_resultant",
        [](const InArray &a, const InArray &b) {
            auto r = resultant(a, b);
            const size_t n = r.size();
            return to_numpy(std::move(r), {n});
        },
        nb::arg("a"), nb::arg("b"),
        "Determinant of the Bezout matrix of a(u, v) and b(u, v) with respect to u, as increasing\n"
        "coefficients in v. a[i][j] is the coefficient of u^i v^j.");
    m.def(
        "real_roots",
        [](const InArray &coef, double lo, double hi) {
            if (coef.ndim() != 1) throw std::invalid_argument("coefficients: expected a 1-D array");
            const int deg = static_cast<int>(coef.shape(0)) - 1;
            if (deg > 63) throw std::invalid_argument("coefficients: degree must be at most 63");
            if (!(lo < hi)) throw std::invalid_argument("lo, hi: need lo < hi");
            std::vector<double> roots(64);
            RootStatus st;
            {
                nb::gil_scoped_release release;
                RootConfig cfg;
                cfg.x_tol = 1e-15;  // users get full precision; the solver polishes instead
                st = find_real_roots<63>(coef.data(), deg, lo, hi, roots.data(), 64, cfg);
            }
            if (st.degenerate) throw std::invalid_argument("coefficients: the polynomial is identically zero");
            roots.resize(static_cast<size_t>(st.count));
            const size_t n = roots.size();
            return to_numpy(std::move(roots), {n});
        },
        nb::arg("coefficients"), nb::arg("lo"), nb::arg("hi"),
        "Real roots in [lo, hi] of sum coefficients[i] x^i, increasing; certified isolation by\n"
        "Bernstein subdivision (close clusters below 1e-12 (hi-lo) are reported once).");
    m.def(
        "chebyshev_real_roots",
        [](const InArray &coef, double lo, double hi, double coef_error) {
            if (coef.ndim() != 1) throw std::invalid_argument("coefficients: expected a 1-D array");
            const int n = static_cast<int>(coef.shape(0));
            if (n < 1 || n > 128) throw std::invalid_argument("coefficients: need 1 to 128 Chebyshev coefficients");
            if (!(lo < hi)) throw std::invalid_argument("lo, hi: need lo < hi");
            std::vector<double> roots(128);
            RootStatus st;
            {
                nb::gil_scoped_release release;
                RootConfig cfg;
                cfg.x_tol = 1e-15;
                cfg.max_intervals = 100000;
                st = chebyshev_real_roots<128>(coef.data(), n, lo, hi, coef_error, roots.data(), 128, cfg);
            }
            if (st.degenerate) throw std::invalid_argument("coefficients: the polynomial is identically zero");
            roots.resize(static_cast<size_t>(st.count));
            const size_t m = roots.size();
            return to_numpy(std::move(roots), {m});
        },
        nb::arg("coefficients"), nb::arg("lo"), nb::arg("hi"), nb::arg("coefficient_error") = 0.0,
        "Real roots in [lo, hi] of sum c_j T_j(t), t = (2x - lo - hi)/(hi - lo), increasing; certified\n"
        "isolation by Chebyshev subdivision with coefficient bounds.");
}

}  // namespace specpoly::bindings
