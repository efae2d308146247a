// Long computations run with the GIL released, yet answer Ctrl-C within a fraction of a second.
#pragma once

#include <nanobind/nanobind.h>

#include <atomic>
#include <chrono>
#include <exception>
#include <future>
#include <optional>
#include <thread>

namespace specpoly::bindings {

namespace nb = nanobind;

// Runs work() on a thread of its own. Python runs signal handlers (Ctrl-C: KeyboardInterrupt)
// only on its main thread and only while that holds the GIL, so the calling thread (holding the
// GIL on entry) releases it and wakes every 50 ms to run them. A handler's exception sets
// `cancel`, which work() polls (the renderer once per pixel sample, the batch solver once per
// block of rows), and is returned once work() has stopped; an exception from work() itself is
// rethrown. A signal that arrives as work() finishes is still returned, so the caller learns it
// should stop.
template <class Work>
[[nodiscard]] std::optional<nb::python_error> run_answering_signals(Work &&work, std::atomic<bool> &cancel) {
    std::optional<nb::python_error> signal_error;
    std::exception_ptr failure;
    {
        nb::gil_scoped_release release;
        std::promise<void> done;
        std::future<void> finished = done.get_future();
        std::thread worker([&] {
            try {
                work();
            } catch (...) {
                failure = std::current_exception();
            }
            done.set_value();
        });
        while (finished.wait_for(std::chrono::milliseconds(50)) != std::future_status::ready) {
            nb::gil_scoped_acquire acquire;
            if (PyErr_CheckSignals() != 0) {
                signal_error.emplace();  // takes the error indicator
                cancel.store(true, std::memory_order_relaxed);
                break;
            }
        }
        worker.join();
    }
    if (failure) std::rethrow_exception(failure);
    if (!signal_error && PyErr_CheckSignals() != 0) signal_error.emplace();
    return signal_error;
}

}  // namespace specpoly::bindings
