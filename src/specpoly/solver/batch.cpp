#include "specpoly/solver/batch.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <thread>

#include "specpoly/geometry/triangle.hpp"
#include "specpoly/math/cpu.hpp"
#include "specpoly/solver/chain.hpp"
#include "specpoly/solver/pair.hpp"
#include "specpoly/solver/single.hpp"

namespace specpoly {

void check_chain(const std::string &chain, Method method) {
    if (chain.empty()) throw std::invalid_argument("chain: must contain at least one of 'R', 'T'");
    for (char c : chain)
        if (c != 'R' && c != 'T')
            throw std::invalid_argument(std::string("chain: unknown letter '") + c + "' (expected 'R' or 'T')");
    (void)method;
    if (chain.size() > 2)
        throw std::domain_error("chain: '" + chain + "' has " + std::to_string(chain.size()) +
                                " vertices; both solvers handle chains of up to two vertices so far");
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

namespace {

Triangle load_triangle(const BatchInput &in, std::int64_t row, int i, int k) {
    Triangle t;
    const double *p = in.positions + (row * k + i) * 9;
    const double *n = in.normals + (row * k + i) * 9;
    for (int j = 0; j < 3; ++j) {
        t.p[j] = {p[3 * j], p[3 * j + 1], p[3 * j + 2]};
        t.n[j] = {n[3 * j], n[3 * j + 1], n[3 * j + 2]};
    }
    t.eta = in.eta ? in.eta[row * k + i] : 1.0;
    return t;
}

void solve_chain_rows(const BatchInput &in, const SolverConfig &cfg, std::int64_t begin, std::int64_t end,
                      BatchOutput &out) {
    const int k = static_cast<int>(in.chain.size());
    ChainSolution sols[kMaxChainSolutions];
    Triangle tris[kMaxChain];
    for (std::int64_t r = begin; r < end; ++r) {
        bool ok = true;
        for (int i = 0; i < k; ++i) {
            tris[i] = load_triangle(in, r, i, k);
            ok = ok && check_triangle(tris[i], in.chain[i] == 'T') == TriangleDefect::none;
        }
        if (!ok) {
            ++out.skipped;
            continue;
        }
        const double *s = in.start + r * in.start_stride;
        const double *e = in.end + r * in.end_stride;
        const char types[2] = {in.chain[0], in.chain[1]};
        bool side = false;
        const int m = solve_two_vertex(types, tris, {s[0], s[1], s[2]}, {e[0], e[1], e[2]}, cfg, sols, &out.stats, &side);
        if (side) {
            ++out.stats.queries;
            ++out.stats.side_rejected;
            continue;
        }
        for (int j = 0; j < m; ++j) {
            out.query.push_back(r);
            for (int i = 0; i < k; ++i) {
                out.uv.push_back(sols[j].uv[i][0]);
                out.uv.push_back(sols[j].uv[i][1]);
                out.points.push_back(sols[j].x[i].x);
                out.points.push_back(sols[j].x[i].y);
                out.points.push_back(sols[j].x[i].z);
            }
            out.residual.push_back(sols[j].residual);
        }
    }
}

void solve_rows(const BatchInput &in, const SolverConfig &cfg, std::int64_t begin, std::int64_t end, BatchOutput &out) {
    const int k = static_cast<int>(in.chain.size());
    if (k > 1) {
        solve_chain_rows(in, cfg, begin, end, out);
        return;
    }
    VertexSolution sols[kMaxVertexSolutions];
    for (std::int64_t r = begin; r < end; ++r) {
        const Triangle tri = load_triangle(in, r, 0, k);
        const char type = in.chain[0];
        if (check_triangle(tri, type == 'T') != TriangleDefect::none) {
            ++out.skipped;
            continue;
        }
        const double *s = in.start + r * in.start_stride;
        const double *e = in.end + r * in.end_stride;
        const int m = solve_vertex(type, tri, {s[0], s[1], s[2]}, {e[0], e[1], e[2]}, cfg, sols, &out.stats);
        for (int j = 0; j < m; ++j) {
            out.query.push_back(r);
            out.uv.push_back(sols[j].u);
            out.uv.push_back(sols[j].v);
            out.points.push_back(sols[j].x.x);
            out.points.push_back(sols[j].x.y);
            out.points.push_back(sols[j].x.z);
            out.residual.push_back(sols[j].residual);
        }
    }
}

}  // namespace

BatchOutput solve_batch(const BatchInput &in, const SolverConfig &cfg, int threads, const std::atomic<bool> *cancel) {
    check_chain(in.chain, cfg.method);
    check_config(cfg, static_cast<int>(in.chain.size()));
    if (in.rows < 0) throw std::invalid_argument("rows: must be non-negative");
    if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    // Blocks of rows per task: two-vertex queries cost up to milliseconds each, so their blocks
    // are small enough to spread a few hundred rows over the threads.
    const std::int64_t kBlock = in.chain.size() == 1 ? 256 : 8;
    const std::int64_t nblocks = (in.rows + kBlock - 1) / kBlock;
    threads = static_cast<int>(std::min<std::int64_t>(threads, std::max<std::int64_t>(1, nblocks)));

    std::vector<BatchOutput> blocks(static_cast<std::size_t>(nblocks));
    std::atomic<std::int64_t> next{0};
    auto worker = [&]() {
        clear_upper_vector_state();
        for (;;) {
            if (cancel && cancel->load(std::memory_order_relaxed)) break;
            const std::int64_t b = next.fetch_add(1);
            if (b >= nblocks) break;
            solve_rows(in, cfg, b * kBlock, std::min(in.rows, (b + 1) * kBlock), blocks[static_cast<std::size_t>(b)]);
        }
    };
    if (threads == 1) {
        worker();
    } else {
        std::vector<std::thread> pool;
        pool.reserve(static_cast<std::size_t>(threads));
        for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
        for (auto &t : pool) t.join();
    }
    // Concatenate in block order so the output is identical for every thread count.
    BatchOutput out;
    if (cancel && cancel->load(std::memory_order_relaxed)) {
        out.cancelled = true;
        return out;
    }
    std::size_t m = 0;
    for (const auto &b : blocks) m += b.query.size();
    out.query.reserve(m);
    out.residual.reserve(m);
    const std::size_t k = in.chain.size();
    out.uv.reserve(m * k * 2);
    out.points.reserve(m * k * 3);
    for (auto &b : blocks) {
        out.query.insert(out.query.end(), b.query.begin(), b.query.end());
        out.uv.insert(out.uv.end(), b.uv.begin(), b.uv.end());
        out.points.insert(out.points.end(), b.points.begin(), b.points.end());
        out.residual.insert(out.residual.end(), b.residual.begin(), b.residual.end());
        out.skipped += b.skipped;
        out.stats += b.stats;
    }
    return out;
}

}  // namespace specpoly
