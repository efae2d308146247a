// Validation of solver arguments at the API boundary (solve_batch, the renderer, the bindings).
#include "specpoly/solver/config.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace specpoly {

void check_chain_letters(const std::string &chain, int max_vertices, const std::string &arg) {
    if (chain.empty()) throw std::invalid_argument(arg + ": must contain at least one of 'R', 'T'");
    for (char c : chain)
        if (c != 'R' && c != 'T')
            throw std::invalid_argument(arg + ": unknown letter '" + std::string(1, c) + "' in '" + chain +
                                        "' (expected 'R' or 'T')");
    if (chain.size() > static_cast<std::size_t>(max_vertices))
        throw std::domain_error(arg + ": '" + chain + "' has " + std::to_string(chain.size()) + " vertices; at most " +
                                std::to_string(max_vertices) + " here");
}

void check_chain(const std::string &chain, Method method) {
    (void)method;  // both methods solve chains of one and two vertices
    check_chain_letters(chain, 2);
}

void check_config(const SolverConfig &cfg, int vertices) {
    auto fail = [](const char *field, const std::string &what) {
        throw std::invalid_argument(std::string("config.") + field + ": " + what);
    };
    if (cfg.method != Method::polynomial && cfg.method != Method::newton) fail("method", "unknown method");
    auto count = [&](const char *field, int value, int lo, int hi) {
        if (value < lo || value > hi)
            fail(field, "expected an integer in " + std::to_string(lo) + ".." + std::to_string(hi) + ", got " +
                            std::to_string(value));
    };
    count("newton_iterations", cfg.newton_iterations, 0, kMaxIterations);
    count("polish_iterations", cfg.polish_iterations, 0, kMaxIterations);
    count("stop_after_stage", cfg.stop_after_stage, 1, 4);
    // newton_seeds^k tuples per query, computed without overflow: at most 2^24 <= 2^31 per factor
    std::int64_t tuples = 1;
    bool over = cfg.newton_seeds < 1;
    for (int i = 0; i < std::max(vertices, 1) && !over; ++i) {
        tuples *= cfg.newton_seeds;
        over = tuples > kMaxNewtonSeedTuples;
    }
    if (over) {
        std::int64_t most = 1;
        while (true) {
            std::int64_t p = 1;
            for (int i = 0; i < std::max(vertices, 1); ++i) p *= most + 1;
            if (p > kMaxNewtonSeedTuples) break;
            ++most;
        }
        fail("newton_seeds", "expected an integer in 1.." + std::to_string(most) + " for a chain of " + std::to_string(vertices) +
                                 (vertices == 1 ? " vertex" : " vertices") + " (at most " + std::to_string(kMaxNewtonSeedTuples) +
                                 " seed tuples per query), got " + std::to_string(cfg.newton_seeds));
    }
    auto tolerance = [&](const char *field, double value, double lo, bool lo_open, double hi) {
        if (!std::isfinite(value) || (lo_open ? !(value > lo) : !(value >= lo)) || !(value <= hi)) {
            char buf[160];
            std::snprintf(buf, sizeof buf, "expected a finite number in %s%g, %g], got %g", lo_open ? "(" : "[", lo, hi,
                          value);
            fail(field, buf);
        }
    };
    // |normalize(h) x normalize(n)| <= 1 always: a tolerance of 1 admits every point
    tolerance("residual_tolerance", cfg.residual_tolerance, 0.0, true, 1.0);
    // barycentric lengths: the triangle is 1 across, so more than 1 is another triangle
    tolerance("inside_tolerance", cfg.inside_tolerance, 0.0, false, 1.0);
    tolerance("domain_margin", cfg.domain_margin, 0.0, false, 1.0);
    tolerance("duplicate_distance", cfg.duplicate_distance, 0.0, false, 1.0);
}

}  // namespace specpoly
