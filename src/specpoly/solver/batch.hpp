// Many independent chain queries at once, over threads.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "specpoly/solver/config.hpp"

namespace specpoly {

// Row r of the batch has chain vertices i = 0..k-1 (k = chain.size()), each a triangle
// positions[(r*k + i)*9 + 3*j + c] (vertex j, coordinate c), normals likewise, eta[r*k + i];
// and endpoints start[r*start_stride .. +3], end[r*end_stride .. +3] (stride 0 broadcasts one
// endpoint to every row). All arrays are C-contiguous doubles owned by the caller.
struct BatchInput {
    std::string chain;
    std::int64_t rows = 0;
    const double *positions = nullptr;
    const double *normals = nullptr;
    const double *eta = nullptr;
    const double *start = nullptr;
    std::int64_t start_stride = 3;
    const double *end = nullptr;
    std::int64_t end_stride = 3;
};

// Paths in row order (and, within a row, in the solver's order). For M paths and k vertices:
// query (M), uv (M*k*2), points (M*k*3), residual (M, the largest over the vertices).
struct BatchOutput {
    std::vector<std::int64_t> query;
    std::vector<double> uv;
    std::vector<double> points;
    std::vector<double> residual;
    std::int64_t skipped = 0;  // rows with a degenerate triangle (zero area, zero normal, bad eta)
    bool cancelled = false;    // stopped by `cancel`: rows are missing
    SolveStats stats;
};

// Throws std::invalid_argument for a chain that is empty or has letters other than R and T,
// std::domain_error for chains of three or more vertices (both methods solve up to two).
// threads = 0 uses every hardware thread; results do not depend on the thread count. A set
// `cancel` (polled before every row) stops the solve early with the output incomplete and
// `cancelled` set.
[[nodiscard]] BatchOutput solve_batch(const BatchInput &in, const SolverConfig &cfg, int threads,
                                      const std::atomic<bool> *cancel = nullptr);

}  // namespace specpoly
