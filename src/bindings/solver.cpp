// Bindings of the specular path solvers. Shapes and finiteness are validated in Python
// (specpoly/_api.py, which names the offending argument); this layer re-checks sizes so that a
// direct caller can never make the kernel read out of bounds.
#include <nanobind/stl/string.h>

#include <stdexcept>
#include <string>

#include "common.hpp"
#include "specpoly/solver/batch.hpp"
#include "specpoly/solver/config.hpp"

namespace specpoly::bindings {

namespace {

void expect_size(const InArray &a, size_t n, const char *name) {
    if (a.size() != n)
        throw std::invalid_argument(std::string(name) + ": expected " + std::to_string(n) + " values, got " +
                                    std::to_string(a.size()));
}

}  // namespace

void def_solver(nb::module_ &m) {
    nb::enum_<Method>(m, "Method")
        .value("polynomial", Method::polynomial)
        .value("newton", Method::newton);

    nb::class_<SolverConfig>(m, "SolverConfig", "Solver settings; every field has a documented default.")
        .def(nb::init<>())
        .def_rw("method", &SolverConfig::method)
        .def_rw("newton_iterations", &SolverConfig::newton_iterations, "Newton baseline: iterations per seed (5).")
        .def_rw("newton_seeds", &SolverConfig::newton_seeds, "Newton baseline: seeds per triangle (1 = centroid).")
        .def_rw("polish_iterations", &SolverConfig::polish_iterations, "Newton polish steps after elimination (8).")
        .def_rw("residual_tolerance", &SolverConfig::residual_tolerance, "Admissible |h^ x n^| (1e-9).")
        .def_rw("inside_tolerance", &SolverConfig::inside_tolerance, "Barycentric inside tolerance (1e-12).")
        .def_rw("domain_margin", &SolverConfig::domain_margin, "Root search margin around the triangle (1e-5).")
        .def_rw("duplicate_distance", &SolverConfig::duplicate_distance, "Barycentric merge distance (1e-7).")
        .def_rw("exclusion_test", &SolverConfig::exclusion_test, "Certified early exit by coplanarity sign (True).")
        .def_rw("stop_after_stage", &SolverConfig::stop_after_stage, "Benchmarks: 1-3 stop early, 4 = full.");

    m.def(
        "solve_batch",
        [](const std::string &chain, const InArray &positions, const InArray &normals, const InArray &eta,
           const InArray &start, const InArray &end, const SolverConfig &cfg, int threads) {
            check_chain(chain, cfg.method);
            const size_t k = chain.size();
            if (positions.ndim() < 1) throw std::invalid_argument("positions: expected shape (N, k, 3, 3)");
            const size_t rows = positions.shape(0);
            expect_size(positions, rows * k * 9, "positions");
            expect_size(normals, rows * k * 9, "normals");
            expect_size(eta, rows * k, "eta");
            BatchInput in;
            in.chain = chain;
            in.rows = static_cast<std::int64_t>(rows);
            in.positions = positions.data();
            in.normals = normals.data();
            in.eta = eta.data();
            in.start = start.data();
            in.end = end.data();
            in.start_stride = start.size() == 3 ? 0 : 3;
            in.end_stride = end.size() == 3 ? 0 : 3;
            if (in.start_stride) expect_size(start, rows * 3, "start");
            if (in.end_stride) expect_size(end, rows * 3, "end");
            BatchOutput out;
            {
                nb::gil_scoped_release release;
                out = solve_batch(in, cfg, threads);
            }
            const size_t mcount = out.query.size();
            nb::dict stats;
            stats["queries"] = out.stats.queries;
            stats["side_rejected"] = out.stats.side_rejected;
            stats["excluded"] = out.stats.excluded;
            stats["candidates"] = out.stats.candidates;
            stats["accepted"] = out.stats.accepted;
            stats["degenerate"] = out.stats.degenerate;
            stats["truncated"] = out.stats.truncated;
            stats["sink"] = out.stats.sink;
            return nb::make_tuple(to_numpy(std::move(out.query), {mcount}), to_numpy(std::move(out.uv), {mcount, k, 2}),
                                  to_numpy(std::move(out.points), {mcount, k, 3}),
                                  to_numpy(std::move(out.residual), {mcount}), out.skipped, stats);
        },
        nb::arg("chain"), nb::arg("positions"), nb::arg("normals"), nb::arg("eta"), nb::arg("start"), nb::arg("end"),
        nb::arg("config"), nb::arg("threads") = 0,
        "Low-level batch solve; use specpoly.solve_batch, which validates its arguments.");
}

}  // namespace specpoly::bindings
