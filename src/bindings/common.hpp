// Helpers shared by the binding files: numpy arrays that own a moved std::vector.
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <initializer_list>
#include <vector>

namespace specpoly::bindings {

namespace nb = nanobind;

template <class T>
nb::ndarray<nb::numpy, T> to_numpy(std::vector<T> &&v, std::initializer_list<size_t> shape) {
    auto *heap = new std::vector<T>(std::move(v));
    nb::capsule owner(heap, [](void *p) noexcept { delete static_cast<std::vector<T> *>(p); });
    return nb::ndarray<nb::numpy, T>(heap->data(), shape, owner);
}

using InArray = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;

void def_polynomial(nb::module_ &m);
void def_solver(nb::module_ &m);
void def_render(nb::module_ &m);

}  // namespace specpoly::bindings
