"""The Newton baseline's seed grid: spread over the whole triangle for any count, bounded at the
API boundary (no integer overflow), and what a full output buffer drops is counted."""

import numpy as np
import pytest

import specpoly

# the README's example: three R paths through one curved triangle (the polynomial solver's answer)
TRI = specpoly.Triangle(
    p=[[-1.0, -0.81, 0.04], [1.12, -0.68, 0.02], [0.07, 1.16, -0.01]],
    n=[[1.07, 0.86, 0.96], [-1.2, 0.73, 0.98], [-0.07, -1.24, 1.01]],
)
START, END = [-0.48, 0.46, 0.57], [0.46, -0.15, 0.32]


def _newton(seeds, chain="R", tris=(TRI,), start=START, end=END):
    cfg = specpoly.SolverConfig()
    cfg.newton_seeds = seeds
    return specpoly.solve(chain, list(tris), start, end, method="newton", config=cfg)


def test_more_seeds_never_find_fewer_paths_on_the_readme_example():
    exact = specpoly.solve("R", [TRI], START, END)
    assert len(exact) == 3
    counts = [len(_newton(s)) for s in (100, 1000, 10000, 65536)]
    assert counts == sorted(counts) and counts[-1] == 3, counts
    # and every Newton path is one of the polynomial solver's
    for path in _newton(65536):
        assert min(np.abs(path.uv - p.uv).max() for p in exact) < 1e-9


def _seed_points(seeds):
    """The seeds themselves: on a flat mirror whose normals all point at the endpoint (a light
    at the camera, n(u, v) = a - x(u, v) exactly), every point reflects back, so every seed is
    a solution where it starts; a 0-iteration Newton returns the seeds."""
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    a = np.array([0.3, 0.3, 1.0])
    tri = specpoly.Triangle(p, a - p)
    cfg = specpoly.SolverConfig()
    cfg.newton_seeds = seeds
    cfg.newton_iterations = 0
    cfg.exclusion_test = False
    return specpoly.solve_batch("R", tri.p[None, None], tri.n[None, None], a, a, method="newton", config=cfg)


@pytest.mark.parametrize("seeds", [5, 7, 13, 15])
def test_seeds_cover_the_whole_triangle(seeds):
    """Any count, not only squares, spreads its seeds: each corner region of the triangle (the
    sub-triangles u > 1/2, v > 1/2 and 1 - u - v > 1/2) holds one (the old grid took the first
    seeds of a larger grid, all along the edge u = 0)."""
    res = _seed_points(seeds)
    uv = res.uv[:, 0]
    assert len(uv) == seeds and res.stats["dropped"] == 0
    assert np.all(uv > 0) and np.all(uv.sum(axis=1) < 1)
    assert (uv[:, 0] > 0.5).any() and (uv[:, 1] > 0.5).any() and (uv.sum(axis=1) < 0.5).any(), uv


def test_a_full_output_is_counted_as_dropped():
    """100 distinct solutions, 16 (kMaxVertexSolutions) returned: the other 84 are counted."""
    res = _seed_points(100)
    assert len(res) == 16 and res.stats["dropped"] == 84


@pytest.mark.parametrize("seeds,chain", [(2**31 - 1, "R"), (2**24 + 1, "R"), (4097, "RR"), (0, "R"), (-3, "R")])
def test_newton_seeds_out_of_range_is_a_clear_error(seeds, chain):
    tris = [TRI] * len(chain)
    with pytest.raises(ValueError, match="config.newton_seeds: expected an integer in 1.."):
        _newton(seeds, chain, tris)


def test_the_largest_allowed_pair_seed_count_is_accepted():
    lo = specpoly.Triangle([[-2, -2, 0], [4, -2, 0], [-2, 4, 0]], [[0, 0, 1]] * 3)
    hi = specpoly.Triangle([[-2, -2, 1], [-2, 4, 1], [4, -2, 1]], [[0, 0, -1]] * 3)
    # 64 seeds per triangle: 4096 tuples; the periscope's one path
    assert len(_newton(64, "RR", (lo, hi), [0, 0, 0.3], [1.5, 0.5, 0.6])) == 1
