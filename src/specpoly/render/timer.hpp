// The render's time split (RenderStats' prune, solve and ray seconds): a cheap clock and a scope
// that adds to one of those fields.
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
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

// Durations by powers of two, for the tail of a distribution (the slowest 1% of solver queries)
// without storing each: bucket b counts the spans in [2^b, 2^(b+1)) units (bucket 0 also
// spans of 0), the last bucket everything longer. Counted in ticks while the threads run, then
// rebinned to nanoseconds by the thread's seconds per tick (in_ns).
struct LogHistogram {
    static constexpr int kBuckets = 48;  // 2^47 ns is over a day
    std::array<std::uint64_t, kBuckets> count{};
    void add(std::uint64_t span) {
        const int b = span == 0 ? 0 : static_cast<int>(std::bit_width(span)) - 1;
        ++count[static_cast<std::size_t>(std::min(b, kBuckets - 1))];
    }
    // The same spans in nanoseconds, each bucket moved whole to the bucket of its geometric
    // centre times `ns_per_unit` (a factor-of-two resolution either way).
    [[nodiscard]] LogHistogram in_ns(double ns_per_unit) const {
        LogHistogram h;
        for (int b = 0; b < kBuckets; ++b) {
            const std::uint64_t n = count[static_cast<std::size_t>(b)];
            if (n == 0) continue;
            const double centre = std::ldexp(1.4142135623730951, b) * ns_per_unit;
            const int nb = centre < 1.0 ? 0 : std::min(kBuckets - 1, static_cast<int>(std::floor(std::log2(centre))));
            h.count[static_cast<std::size_t>(nb)] += n;
        }
        return h;
    }
    LogHistogram &operator+=(const LogHistogram &o) {
        for (std::size_t b = 0; b < count.size(); ++b) count[b] += o.count[b];
        return *this;
    }
};

// Adds the ticks since construction to an accumulator (a RenderStats time field, which holds
// ticks until render_region converts it) when it goes out of scope.
class ScopedTimer {
  public:
    explicit ScopedTimer(double &acc, LogHistogram *spans = nullptr) : acc_(acc), spans_(spans), t0_(ticks()) {}
    ~ScopedTimer() {
        const std::uint64_t span = ticks() - t0_;
        acc_ += static_cast<double>(span);
        if (spans_) spans_->add(span);
    }
    ScopedTimer(const ScopedTimer &) = delete;
    ScopedTimer &operator=(const ScopedTimer &) = delete;

  private:
    double &acc_;
    LogHistogram *spans_;
    std::uint64_t t0_;
};

}  // namespace specpoly
