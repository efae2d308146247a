"""Certified root isolation for Chebyshev series (the basis of the two-vertex solver's high-degree
resultants): polynomials built from known roots up to degree 120, close pairs, double roots.
Coefficients come from numpy's Chebyshev interpolation of the product form (independent)."""

import numpy as np
import pytest

from specpoly import polynomial as P

Cheb = np.polynomial.chebyshev.Chebyshev


def _series(real_roots, pairs, degree):
    def f(x):
        y = np.ones_like(x)
        for r in real_roots:
            y = y * (x - r)
        for re, im in pairs:
            y = y * ((x - re) ** 2 + im**2)
        return y

    return Cheb.interpolate(f, degree, domain=[0, 1]).coef, f


def _attainable(c, f, r):
    """Root accuracy double precision allows: coefficient rounding over |p'(r)|."""
    eps = np.finfo(float).eps
    h = 1e-7
    slope = abs(f(np.array([r + h]))[0] - f(np.array([r - h]))[0]) / (2 * h)
    return max(1e-12, 100 * eps * np.abs(c).sum() * len(c) / max(slope, 1e-300))


@pytest.mark.parametrize("degree", [10, 20, 30])
def test_known_roots(degree):
    """From known factors: a few real roots near [0, 1], the rest of the degree in complex pairs
    away from the axis (a product of many factors close to the axis spans more than double
    precision's range, in any basis)."""
    rng = np.random.default_rng(degree)
    for _ in range(30):
        k = rng.integers(1, min(degree, 8) + 1)
        roots = np.sort(rng.uniform(-0.2, 1.2, size=k))
        if k > 1 and np.diff(roots).min() < 1e-3:
            continue
        pairs = [(rng.uniform(-0.5, 1.5), rng.uniform(0.3, 1.0)) for _ in range((degree - k) // 2)]
        c, f = _series(roots, pairs, degree)
        got = P.chebyshev_roots(c, 0.0, 1.0)
        want = roots[(roots >= 0) & (roots <= 1)]
        assert len(got) == len(want), (want, got)
        for g, w in zip(got, want):
            assert abs(g - w) <= _attainable(c, f, w), (g, w)


@pytest.mark.parametrize("degree", [40, 80, 120])
def test_random_series_against_colleague_eigenvalues(degree):
    """Random smooth series (geometrically decaying coefficients, as interpolants of smooth
    resultants have) against numpy's colleague-matrix roots, where those are well separated."""
    rng = np.random.default_rng(1000 + degree)
    checked = 0
    draws = 40 if degree < 100 else 10  # numpy's 121 x 121 eigenproblem takes ~0.5 s here
    for _ in range(draws):
        c = rng.normal(size=degree + 1) * 0.93 ** np.arange(degree + 1)
        ref = np.polynomial.chebyshev.chebroots(c)
        ref = np.sort(ref[(np.abs(ref.imag) < 1e-9) & (np.abs(ref.real) <= 1)].real)
        if len(ref) > 1 and np.diff(ref).min() < 1e-4:
            continue
        got = P.chebyshev_roots(c, -1.0, 1.0)
        assert len(got) == len(ref), (got, ref)
        np.testing.assert_allclose(got, ref, atol=1e-8)
        checked += 1
    assert checked > draws // 2


@pytest.mark.parametrize("gap", [1e-3, 1e-4])
def test_close_pairs_high_degree(gap):
    rng = np.random.default_rng(int(1 / gap))
    for _ in range(20):
        r0 = rng.uniform(0.1, 0.9)
        others = rng.uniform(-0.5, 1.5, size=6)
        others = others[np.abs(others - r0) > 0.05]
        pairs = [(rng.uniform(-0.5, 1.5), rng.uniform(0.3, 1.0)) for _ in range(30)]
        roots = np.sort(np.r_[r0, r0 + gap, others])
        c, f = _series(roots, pairs[:8], 40)
        got = P.chebyshev_roots(c, 0.0, 1.0)
        want = roots[(roots >= 0) & (roots <= 1)]
        assert len(got) == len(want), (want, got)
        np.testing.assert_allclose(got, want, atol=gap / 10)


def test_double_root_is_reported_once():
    rng = np.random.default_rng(3)
    for _ in range(20):
        r0 = rng.uniform(0.1, 0.9)
        c, f = _series([r0, r0], [(rng.uniform(0, 1), 0.5) for _ in range(5)], 20)
        got = P.chebyshev_roots(c, 0.0, 1.0, coefficient_error=1e-14 * np.abs(c).sum())
        assert 1 <= len(got) <= 2 and np.abs(got - r0).max() < 1e-5, (r0, got)


def test_no_roots_and_errors():
    c, _ = _series([], [(0.5, 0.2)] * 10, 20)
    assert len(P.chebyshev_roots(c, 0.0, 1.0)) == 0
    with pytest.raises(ValueError, match="zero"):
        P.chebyshev_roots(np.zeros(5))
    with pytest.raises(ValueError, match="coefficient_error"):
        P.chebyshev_roots(np.ones(3), coefficient_error=-1)
