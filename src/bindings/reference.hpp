// Benchmark-only cost references, kept out of the solver library: the extension exposes them
// to benchmarks/bench_solve.py and nothing else calls them.
#pragma once

#include "specpoly/solver/chain.hpp"

namespace specpoly::bindings {

// Benchmarks only: the elimination the authors' RR release performs per pair, as a cost
// reference ("a 15x15 determinant at 101 points"): the numeric Bezout matrix in u of
// coplanarity (degree 8) and the product law (degree 15) at `samples` values of v1 in [0, 1],
// each determinant by LU with partial pivoting. Root bracketing and recovery, which that design
// also needs, are not included, so this is a lower bound on its cost. Returns a sink value.
[[nodiscard]] double bezout_sampling_reference(const ChainQuery &q, int samples);

}  // namespace specpoly::bindings
