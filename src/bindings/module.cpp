// The compiled extension `specpoly._core`: one submodule per C++ module.
#include "common.hpp"

NB_MODULE(_core, m) {
    m.doc() = "specpoly C++ core (see the Python package `specpoly` for the documented API)";
    auto poly = m.def_submodule("polynomial", "Polynomial machinery: Bezout resultants and root isolation");
    specpoly::bindings::def_polynomial(poly);
    auto solver = m.def_submodule("solver", "Specular path solvers");
    specpoly::bindings::def_solver(solver);
    auto render = m.def_submodule("render", "Path contributions: light Jacobians and Fresnel factors");
    specpoly::bindings::def_render(render);
}
