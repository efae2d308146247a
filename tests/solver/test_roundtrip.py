"""Round trips: build a path forward (a point, a direction, its exact reflection or refraction,
endpoints along both), then require the solver to recover it. Thousands of seeded draws over
triangle sizes, normal variation, endpoint distances and incidence angles."""

import itertools

import numpy as np
import pytest

import specpoly
from helpers import forward_path, law_residual, random_triangle

SIZES = [1e-4, 1e-2, 1.0, 100.0]
TILTS = [0.0, 1e-6, 0.05, 0.5]
DISTANCES = [(0.1, 1.0), (1.0, 10.0), (100.0, 1000.0)]


def _draws(chain, seed, per_cell=30, cos_range=(0.05, 1.0), eta=1.5):
    rng = np.random.default_rng(seed)
    rows = []
    for size, tilt, (d0, d1) in itertools.product(SIZES, TILTS, DISTANCES):
        made = 0
        while made < per_cell:
            p, n = random_triangle(rng, size=size, tilt=tilt)
            out = forward_path(rng, p, n, chain, eta=eta, dist=(d0, d1), cos_range=cos_range)
            if out is None:
                continue
            a, b, uv = out
            rows.append((p, n, a, b, uv))
            made += 1
    p, n, a, b, uv = (np.array(x) for x in zip(*rows))
    return p[:, None], n[:, None], a, b, uv


def _recovered(res, uv, tol=1e-7):
    hit = np.zeros(len(uv), bool)
    for q, got in zip(res.query, res.uv[:, 0]):
        if np.abs(got - uv[q]).max() < tol:
            hit[q] = True
    return hit


@pytest.mark.parametrize("chain,seed", [("R", 1), ("T", 2)])
def test_forward_paths_are_recovered(chain, seed):
    p, n, a, b, uv = _draws(chain, seed)
    res = specpoly.solve_batch(chain, p, n, a, b, eta=1.5, threads=2)
    hit = _recovered(res, uv)
    missed = np.flatnonzero(~hit)
    assert hit.all(), f"{len(missed)} of {len(uv)} forward paths missed, e.g. rows {missed[:5]}"
    assert np.all(res.residual <= 1e-9)
    for q, got in zip(res.query[:300], res.uv[:300, 0]):
        assert law_residual(p[q, 0], n[q, 0], 1.5, chain, a[q], b[q], got) < 1e-9


@pytest.mark.parametrize("chain", ["R", "T"])
def test_grazing_forward_paths_are_recovered(chain):
    p, n, a, b, uv = _draws(chain, 30 + ord(chain), per_cell=4, cos_range=(0.02, 0.26), eta=1.33)
    res = specpoly.solve_batch(chain, p, n, a, b, eta=1.33)
    assert _recovered(res, uv).all()


def test_forward_paths_near_edges_are_recovered():
    rng = np.random.default_rng(44)
    for chain in "RT":
        rows = []
        while len(rows) < 400:
            p, n = random_triangle(rng, size=rng.choice(SIZES), tilt=rng.choice([0.05, 0.5]))
            # barycentrics 1e-5 .. 1e-3 from an edge or a vertex
            e = 10 ** rng.uniform(-5, -3)
            w = rng.dirichlet([1, 1, 1])
            k = rng.integers(0, 3)
            w[k] = e
            w /= w.sum()
            if rng.uniform() < 0.3:
                w = np.full(3, e)
                w[rng.integers(0, 3)] = 1 - 2 * e
            out = forward_path(rng, p, n, chain, uv=w[1:], dist=(0.5, 20))
            if out is not None:
                rows.append((p, n, *out))
        p, n, a, b, uv = (np.array(x) for x in zip(*rows))
        res = specpoly.solve_batch(chain, p[:, None], n[:, None], a, b, eta=1.5)
        assert _recovered(res, uv).all(), chain


def test_batch_equals_single_and_threads_equal_serial():
    p, n, a, b, uv = _draws("T", 7, per_cell=2)
    one = specpoly.solve_batch("T", p, n, a, b, eta=1.5, threads=1)
    two = specpoly.solve_batch("T", p, n, a, b, eta=1.5, threads=2)
    for field in ("query", "uv", "points", "residual"):
        np.testing.assert_array_equal(getattr(one, field), getattr(two, field))
    for q in range(0, len(uv), 7):
        single = specpoly.solve("T", [specpoly.Triangle(p[q, 0], n[q, 0], 1.5)], a[q], b[q])
        rows = np.flatnonzero(one.query == q)
        assert len(single) == len(rows)
        for path, r in zip(single, rows):
            np.testing.assert_array_equal(path.uv, one.uv[r])


def test_newton_baseline_is_a_subset():
    """On well-conditioned draws every Newton path is one the polynomial solver also returns
    (same validation), and Newton's recall of forward paths is lower. (On nearly flat, far-away
    cases the 1e-9 residual tolerance admits a small region rather than a point, so an
    unconverged Newton iterate can pass validation a little away from the exact root.)"""
    rng = np.random.default_rng(9)
    rows = []
    while len(rows) < 1000:
        p, n = random_triangle(rng, size=1.0, tilt=rng.uniform(0.1, 0.6))
        out = forward_path(rng, p, n, "R", dist=(0.3, 5.0))
        if out is not None:
            rows.append((p, n, *out))
    p, n, a, b, uv = (np.array(x) for x in zip(*rows))
    p, n = p[:, None], n[:, None]
    poly = specpoly.solve_batch("R", p, n, a, b)
    newton = specpoly.solve_batch("R", p, n, a, b, method="newton")
    for q, got in zip(newton.query, newton.uv[:, 0]):
        mine = poly.uv[poly.query == q, 0]
        assert len(mine) and np.abs(mine - got).max(axis=1).min() < 1e-6  # Newton stops after 5 steps
    assert _recovered(newton, uv).sum() < len(uv)
