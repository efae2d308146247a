// Bindings of the specular path solvers. Shapes and finiteness are validated in Python
// (specpoly/_api.py, which names the offending argument); this layer re-checks sizes so that a
// direct caller can never make the kernel read out of bounds.
#include <nanobind/stl/string.h>

#include <charconv>
#include <stdexcept>
#include <string>

#include "common.hpp"
#include "reference.hpp"
#include "signals.hpp"
#include "specpoly/solver/batch.hpp"
#include "specpoly/solver/config.hpp"
#include "specpoly/solver/mapping.hpp"
#include "specpoly/solver/pair.hpp"

#include <chrono>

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
        .def_rw("newton_seeds", &SolverConfig::newton_seeds, "Newton baseline: seeds per triangle (1 = centroid; newton_seeds^k <= 2^24 for k vertices).")
        .def_rw("polish_iterations", &SolverConfig::polish_iterations, "Newton polish steps after elimination (8).")
        .def_rw("residual_tolerance", &SolverConfig::residual_tolerance, "Admissible |h^ x n^| (1e-9).")
        .def_rw("inside_tolerance", &SolverConfig::inside_tolerance, "Barycentric inside tolerance (1e-12).")
        .def_rw("domain_margin", &SolverConfig::domain_margin, "Root search margin around the triangle (1e-5).")
        .def_rw("duplicate_distance", &SolverConfig::duplicate_distance, "Barycentric merge distance (1e-7).")
        .def_rw("exclusion_test", &SolverConfig::exclusion_test, "Certified early exit by coplanarity sign (True).")
        .def_rw("pair_reference", &SolverConfig::pair_reference,
                "Tests: rebuild each piece's polynomials (reference path) instead of subdividing nets (False).")
        .def_rw("pair_choose_start", &SolverConfig::pair_choose_start,
                "RR, TT: begin the search from the cheaper end, as begin_reversed judges it (True); tests: False.")
        .def_rw("stop_after_stage", &SolverConfig::stop_after_stage, "Benchmarks: 1-3 stop early, 4 = full.")
        .def("__repr__", [](const SolverConfig &c) {
            // every field, numbers in their shortest exact form: the repr says what a solve uses
            auto num = [](double x) {
                char buf[32];
                const auto r = std::to_chars(buf, buf + sizeof buf, x);
                return std::string(buf, r.ptr);
            };
            auto flag = [](bool b) { return std::string(b ? "True" : "False"); };
            return std::string("SolverConfig(method=") + (c.method == Method::polynomial ? "polynomial" : "newton") +
                   ", newton_iterations=" + std::to_string(c.newton_iterations) +
                   ", newton_seeds=" + std::to_string(c.newton_seeds) +
                   ", polish_iterations=" + std::to_string(c.polish_iterations) +
                   ", residual_tolerance=" + num(c.residual_tolerance) + ", inside_tolerance=" + num(c.inside_tolerance) +
                   ", domain_margin=" + num(c.domain_margin) + ", duplicate_distance=" + num(c.duplicate_distance) +
                   ", exclusion_test=" + flag(c.exclusion_test) + ", pair_reference=" + flag(c.pair_reference) +
                   ", pair_choose_start=" + flag(c.pair_choose_start) +
                   ", stop_after_stage=" + std::to_string(c.stop_after_stage) + ")";
        });

    m.def(
        "bezout_sampling_reference",
        [](const InArray &positions, const InArray &normals, const InArray &start, const InArray &end, int samples) {
            const size_t rows = start.size() / 3;
            expect_size(positions, rows * 18, "positions");
            expect_size(normals, rows * 18, "normals");
            expect_size(end, rows * 3, "end");
            double sink = 0.0;
            std::int64_t used = 0;
            const auto t0 = std::chrono::steady_clock::now();
            {
                nb::gil_scoped_release release;
                for (size_t r = 0; r < rows; ++r) {
                    Triangle tris[2];
                    for (int i = 0; i < 2; ++i)
                        for (int j = 0; j < 3; ++j) {
                            const double *p = positions.data() + 18 * r + 9 * i + 3 * j;
                            const double *n = normals.data() + 18 * r + 9 * i + 3 * j;
                            tris[i].p[j] = {p[0], p[1], p[2]};
                            tris[i].n[j] = {n[0], n[1], n[2]};
                        }
                    const double *s = start.data() + 3 * r, *e = end.data() + 3 * r;
                    ChainQuery q;
                    const char rr[2] = {'R', 'R'};
                    if (!make_chain_query(std::span<const char>(rr, 2), tris, {s[0], s[1], s[2]}, {e[0], e[1], e[2]}, q))
                        continue;
                    sink += bezout_sampling_reference(q, samples);
                    ++used;
                }
            }
            const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            return nb::make_tuple(seconds, used, sink);
        },
        nb::arg("positions"), nb::arg("normals"), nb::arg("start"), nb::arg("end"), nb::arg("samples") = 101,
        "Benchmarks only: time the authors' RR elimination design (numeric 15x15 Bezout determinant at `samples` "
        "values of v1) over rows of (2, 3, 3) positions and normals. Returns (seconds, rows used, sink).");

    m.def(
        "evaluate_mapping",
        [](const std::string &chain, const InArray &positions, const InArray &normals, const InArray &eta,
           const InArray &start, const InArray &end, double u1, double v1) {
            if (chain != "RR" && chain != "RT")
                throw std::invalid_argument("chain: expected RR or RT (the mapping after a reflection at vertex 1)");
            expect_size(positions, 18, "positions");
            expect_size(normals, 18, "normals");
            expect_size(eta, 2, "eta");
            expect_size(start, 3, "start");
            expect_size(end, 3, "end");
            Triangle tris[2];
            for (int i = 0; i < 2; ++i) {
                for (int j = 0; j < 3; ++j) {
                    const double *p = positions.data() + 9 * i + 3 * j, *n = normals.data() + 9 * i + 3 * j;
                    tris[i].p[j] = {p[0], p[1], p[2]};
                    tris[i].n[j] = {n[0], n[1], n[2]};
                }
                tris[i].eta = eta.data()[i];
            }
            const double *s = start.data(), *e = end.data();
            ChainQuery q;
            if (!make_chain_query(std::span<const char>(chain.data(), 2), tris, {s[0], s[1], s[2]}, {e[0], e[1], e[2]}, q))
                throw std::invalid_argument("start, end: an endpoint lies on a triangle's plane");
            nb::dict out;
            const ReflectedMapping m = reflected_mapping(q);
            const double kappa = m.kappa(u1, v1);
            out["u2"] = m.u2(u1, v1) / kappa;
            out["v2"] = m.v2(u1, v1) / kappa;
            const auto C = coplanarity_at_second(q, m);
            out["coplanarity"] = C(u1, v1) / C.abs_sum(u1, v1);
            if (chain[1] == 'R') {
                const auto P = product_law_at_second(m, normalize(Vec3{0.3, -0.5, 0.8}));
                out["law"] = P(u1, v1) / P.abs_sum(u1, v1);
            } else {
                const auto S = square_law_at_second(q, m);
                out["law"] = S(u1, v1) / S.abs_sum(u1, v1);
            }
            return out;
        },
        nb::arg("chain"), nb::arg("positions"), nb::arg("normals"), nb::arg("eta"), nb::arg("start"), nb::arg("end"),
        nb::arg("u1"), nb::arg("v1"),
        "Tests only: the rational mapping (u2, v2) of a two-vertex chain with a reflection at vertex 1\n"
        "at (u1, v1), and the vertex-2 polynomials there relative to the size of their terms.");

    m.def(
        "solve_batch",
        [](const std::string &chain, const InArray &positions, const InArray &normals, const InArray &eta,
           const InArray &start, const InArray &end, const SolverConfig &cfg, int threads) {
            check_chain(chain, cfg.method);
            check_config(cfg, static_cast<int>(chain.size()));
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
            // Ctrl-C (or another signal handler's exception) stops the solve within one block
            // of rows and propagates; no partial result is returned.
            BatchOutput out;
            std::atomic<bool> cancel{false};
            std::optional<nb::python_error> signal_error =
                run_answering_signals([&] { out = solve_batch(in, cfg, threads, &cancel); }, cancel);
            if (signal_error) throw std::move(*signal_error);
            const size_t mcount = out.query.size();
            nb::dict stats;
            stats["queries"] = out.stats.queries;
            stats["side_rejected"] = out.stats.side_rejected;
            stats["excluded"] = out.stats.excluded;
            stats["candidates"] = out.stats.candidates;
            stats["accepted"] = out.stats.accepted;
            stats["degenerate"] = out.stats.degenerate;
            stats["truncated"] = out.stats.truncated;
            stats["dropped"] = out.stats.dropped;
            stats["pieces"] = out.stats.pieces;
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
