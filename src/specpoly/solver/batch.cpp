#include "specpoly/solver/batch.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "specpoly/geometry/triangle.hpp"
#include "specpoly/math/parallel.hpp"
#include "specpoly/solver/chain.hpp"
#include "specpoly/solver/pair.hpp"
#include "specpoly/solver/single.hpp"

namespace specpoly {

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
    // Blocks of rows per task: two-vertex queries cost up to milliseconds each, so their blocks
    // are small enough to spread a few hundred rows over the threads.
    const std::int64_t kBlock = in.chain.size() == 1 ? 256 : 8;
    const std::int64_t nblocks = (in.rows + kBlock - 1) / kBlock;
    std::vector<BatchOutput> blocks(static_cast<std::size_t>(nblocks));
    SolverConfig rcfg = cfg;  // the searches look at the cancel flag too
    rcfg.cancel = cancel;
    parallel_for(
        nblocks, threads,
        [&](std::int64_t b) {
            // row by row, so that a cancel is seen within one row (a two-vertex row takes
            // milliseconds, a tenth of a second under the sanitizers; a block of 8, 2.3 s there)
            for (std::int64_t r = b * kBlock; r < std::min(in.rows, (b + 1) * kBlock); ++r) {
                if (cancel && cancel->load(std::memory_order_relaxed)) return;
                solve_rows(in, rcfg, r, r + 1, blocks[static_cast<std::size_t>(b)]);
            }
        },
        cancel);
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
