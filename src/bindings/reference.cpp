#include "reference.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "specpoly/solver/mapping.hpp"

namespace specpoly::bindings {

double bezout_sampling_reference(const ChainQuery &q, int samples) {
    if (q.k != 2 || !q.reflect[0] || !q.reflect[1] || samples < 2) return 0.0;
    const ReflectedMapping m = reflected_mapping(q);
    const Poly2<8> C = coplanarity_at_second(q, m);
    const Poly2<15> P = product_law_at_second(m, normalize(Vec3{0.3, -0.5, 0.8}));
    constexpr int n = 15;
    double sink = 0.0;
    for (int k = 0; k < samples; ++k) {
        const double v = static_cast<double>(k) / (samples - 1);
        double a[n + 1] = {}, b[n + 1] = {};
        const Poly1<16> ca = C.at_v<16>(v), cb = P.at_v<16>(v);
        for (int i = 0; i <= 8; ++i) a[i] = ca.c[i];
        for (int i = 0; i <= n; ++i) b[i] = cb.c[i];
        double R[n][n];
        for (int i = 0; i < n; ++i)
            for (int j = 0; j < n; ++j) {
                double s = 0.0;
                for (int l = 0; l <= std::min(i, n - 1 - j); ++l) s += a[i - l] * b[j + 1 + l] - b[i - l] * a[j + 1 + l];
                R[i][j] = s;
            }
        double det = 1.0;
        for (int c = 0; c < n; ++c) {
            int piv = c;
            for (int r = c + 1; r < n; ++r)
                if (std::fabs(R[r][c]) > std::fabs(R[piv][c])) piv = r;
            if (piv != c) {
                for (int j = 0; j < n; ++j) std::swap(R[c][j], R[piv][j]);
                det = -det;
            }
            det *= R[c][c];
            if (R[c][c] == 0.0) break;
            for (int r = c + 1; r < n; ++r) {
                const double f = R[r][c] / R[c][c];
                for (int j = c + 1; j < n; ++j) R[r][j] -= f * R[c][j];
            }
        }
        sink += std::fabs(det) > 0.0 ? std::log(std::fabs(det)) : 0.0;
    }
    return sink;
}

}  // namespace specpoly::bindings
