// Bindings of the path-contribution kernels (render/contribution.hpp). Shapes are validated in
// Python (specpoly/contribution.py); sizes are re-checked here.
#include <nanobind/stl/string.h>

#include <stdexcept>
#include <string>

#include "common.hpp"
#include "specpoly/render/contribution.hpp"

namespace specpoly::bindings {

void def_render(nb::module_ &m) {
    m.def(
        "light_jacobian",
        [](const std::string &chain, const InArray &light, const InArray &dir, const InArray &positions,
           const InArray &normals, const InArray &eta, const InArray &receiver, const InArray &receiver_normal) {
            const size_t k = chain.size();
            if (k < 1 || k > 8) throw std::invalid_argument("chain: expected 1 to 8 letters");
            for (char c : chain)
                if (c != 'R' && c != 'T') throw std::invalid_argument("chain: letters must be 'R' or 'T'");
            if (light.size() != 3 || dir.size() != 3 || receiver.size() != 3 || receiver_normal.size() != 3)
                throw std::invalid_argument("light, dir, receiver, receiver_normal: expected 3 values each");
            if (positions.size() != 9 * k || normals.size() != 9 * k || eta.size() != k)
                throw std::invalid_argument("positions, normals, eta: expected (k, 3, 3), (k, 3, 3), (k,)");
            TraceVertex tv[8];
            auto v3 = [](const double *p) { return Vec3{p[0], p[1], p[2]}; };
            for (size_t i = 0; i < k; ++i) {
                const double *p = positions.data() + 9 * i, *n = normals.data() + 9 * i;
                tv[i].p0 = v3(p);
                tv[i].e1 = v3(p + 3) - v3(p);
                tv[i].e2 = v3(p + 6) - v3(p);
                tv[i].n0 = v3(n);
                tv[i].dn1 = v3(n + 3) - v3(n);
                tv[i].dn2 = v3(n + 6) - v3(n);
                tv[i].eta = eta.data()[i];
                tv[i].reflect = chain[i] == 'R';
            }
            const LightJacobian J = light_jacobian(v3(light.data()), normalize(v3(dir.data())), tv, static_cast<int>(k),
                                                   v3(receiver.data()), normalize(v3(receiver_normal.data())));
            nb::dict out;
            out["valid"] = J.valid;
            out["landing"] = nb::make_tuple(J.landing.x, J.landing.y, J.landing.z);
            out["area"] = J.area;
            nb::list cosines;
            for (size_t i = 0; i < k; ++i) cosines.append(J.cos_in[i]);
            out["cos_in"] = cosines;
            return out;
        },
        nb::arg("chain"), nb::arg("light"), nb::arg("dir"), nb::arg("positions"), nb::arg("normals"), nb::arg("eta"),
        nb::arg("receiver"), nb::arg("receiver_normal"),
        "|dA/domega| of the chain (vertices in trace order, the light's side first): see contribution.hpp.");
    m.def("fresnel_dielectric", &fresnel_dielectric, nb::arg("cos_i"), nb::arg("eta_i"), nb::arg("eta_t"));
    m.def("fresnel_conductor", &fresnel_conductor, nb::arg("cos_i"), nb::arg("eta"), nb::arg("k"));
}

}  // namespace specpoly::bindings
