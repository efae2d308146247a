// Seeds of the Newton baseline (single vertices and chains alike).
#pragma once

#include <cmath>
#include <cstdint>

namespace specpoly {

// `count` barycentric seeds spread over the whole triangle: the level-k subdivision into k^2
// congruent sub-triangles with k = ceil(sqrt(count)), of which every (k^2 / count)-th is taken
// (sub-triangles numbered row by row, u-index i, then v-index j, an upward one before the
// downward one beside it), its centroid the seed. count = k^2 takes them all, count = 1 is the
// centroid. Seeds are computed one at a time (no buffer, no cap); the boundary bounds count
// (config.hpp, kMaxNewtonSeedTuples), so every product below fits in 64 bits.
class SeedGrid {
  public:
    explicit SeedGrid(std::int64_t count) : count_(count < 1 ? 1 : count) {
        k_ = static_cast<std::int64_t>(std::sqrt(static_cast<double>(count_)));
        while (k_ * k_ < count_) ++k_;
        while (k_ > 1 && (k_ - 1) * (k_ - 1) >= count_) --k_;
    }
    [[nodiscard]] std::int64_t size() const { return count_; }

    // Seed m (0 <= m < size()) as (u, v).
    void seed(std::int64_t m, double &u, double &v) const {
        const std::int64_t pieces = k_ * k_;
        // the midpoint of m's share of the pieces: spread evenly, never two seeds on one piece
        const std::int64_t t = ((2 * m + 1) * pieces) / (2 * count_);
        // row i holds 2 (k - i) - 1 pieces and starts at piece i (2k - i)
        std::int64_t i = static_cast<std::int64_t>(static_cast<double>(k_) -
                                                    std::sqrt(static_cast<double>(k_ * k_ - t)));
        if (i < 0) i = 0;
        if (i > k_ - 1) i = k_ - 1;
        while (i > 0 && i * (2 * k_ - i) > t) --i;
        while (i + 1 < k_ && (i + 1) * (2 * k_ - i - 1) <= t) ++i;
        const std::int64_t r = t - i * (2 * k_ - i), j = r / 2;
        const double h = 1.0 / static_cast<double>(k_);
        const double off = r % 2 == 0 ? 1.0 / 3.0 : 2.0 / 3.0;  // upward, or the downward one after it
        u = (static_cast<double>(i) + off) * h;
        v = (static_cast<double>(j) + off) * h;
    }

  private:
    std::int64_t count_ = 1, k_ = 1;
};

}  // namespace specpoly
