// The one thread pool pattern of the library: the renderer, the batch solver and the beams' build
// run their workers through it. Results never depend on the thread count: work is indexed, and
// each item (or worker) writes only its own output.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

#include "specpoly/math/cpu.hpp"

namespace specpoly {

// threads <= 0: every hardware thread.
[[nodiscard]] inline int resolve_threads(int threads) {
    return threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

// Runs worker(t) for t = 0 .. threads-1, each on a thread of its own (on the calling thread
// when threads <= 1), and returns when all have finished. Each worker starts with a clean
// vector-register state (cpu.hpp).
template <class Worker>
void run_workers(int threads, Worker &&worker) {
    auto run = [&](int t) {
        clear_upper_vector_state();
        worker(t);
    };
    if (threads <= 1) {
        run(0);
        return;
    }
    std::vector<std::thread> pool;
    pool.reserve(static_cast<std::size_t>(threads));
    for (int t = 0; t < threads; ++t) pool.emplace_back(run, t);
    for (auto &th : pool) th.join();
}

// body(i) for every i in [0, n), items taken by at most `threads` workers in any order (dynamic
// balance for items of uneven cost). A set `cancel` stops the workers before their next item.
template <class Body>
void parallel_for(std::int64_t n, int threads, Body &&body, const std::atomic<bool> *cancel = nullptr) {
    std::atomic<std::int64_t> next{0};
    threads = static_cast<int>(std::clamp<std::int64_t>(n, 1, resolve_threads(threads)));
    run_workers(threads, [&](int) {
        for (;;) {
            if (cancel && cancel->load(std::memory_order_relaxed)) return;
            const std::int64_t i = next.fetch_add(1);
            if (i >= n) return;
            body(i);
        }
    });
}

}  // namespace specpoly
