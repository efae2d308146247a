// Seeds of the Newton baseline (single vertices and chains alike).
#pragma once

#include <algorithm>

namespace specpoly {

// Barycentric seeds: the centroid for count <= 1, else the centroids of the k^2 congruent
// sub-triangles of a level-k subdivision (k^2 >= count), the first min(count, max_seeds).
inline int newton_seeds(int count, double (*seeds)[2], int max_seeds) {
    if (count <= 1) {
        seeds[0][0] = seeds[0][1] = 1.0 / 3.0;
        return 1;
    }
    int k = 1;
    while (k * k < count) ++k;
    const int limit = std::min(count, max_seeds);
    int m = 0;
    const double h = 1.0 / k;
    for (int i = 0; i < k && m < limit; ++i)
        for (int j = 0; i + j < k && m < limit; ++j) {
            seeds[m][0] = (i + 1.0 / 3.0) * h;  // upward sub-triangle
            seeds[m++][1] = (j + 1.0 / 3.0) * h;
            if (i + j + 1 < k && m < limit) {
                seeds[m][0] = (i + 2.0 / 3.0) * h;  // downward sub-triangle
                seeds[m++][1] = (j + 2.0 / 3.0) * h;
            }
        }
    return m;
}

}  // namespace specpoly
