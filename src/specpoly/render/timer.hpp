// The render's time split (RenderStats' prune, solve and ray seconds): a cheap clock and a scope
// that adds to one of those fields.
#pragma once

#include <chrono>
#include <cstdint>
#if defined(__x86_64__) || defined(__i386__)
#include <x86intrin.h>
#endif

namespace specpoly {

// The time-stamp counter on x86 (a few ns to read, against ~25 ns for steady_clock, which cost
// 11% of a `plane` render when read around every solve and shadow ray), steady_clock elsewhere.
// Ticks are converted to seconds per thread at the end of its work, by the ratio of
// steady_clock seconds to ticks over the whole of it.
[[nodiscard]] inline std::uint64_t ticks() {
#if defined(__x86_64__) || defined(__i386__)
    return __rdtsc();
#else
    return static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
#endif
}

// Adds the ticks since construction to an accumulator (a RenderStats time field, which holds
// ticks until render_region converts it) when it goes out of scope.
class ScopedTimer {
  public:
    explicit ScopedTimer(double &acc) : acc_(acc), t0_(ticks()) {}
    ~ScopedTimer() { acc_ += static_cast<double>(ticks() - t0_); }
    ScopedTimer(const ScopedTimer &) = delete;
    ScopedTimer &operator=(const ScopedTimer &) = delete;

  private:
    double &acc_;
    std::uint64_t t0_;
};

}  // namespace specpoly
