"""Certified real-root isolation against polynomials built from known roots (including close
pairs and double roots) and against numpy on random polynomials."""

import numpy as np
import pytest

from specpoly import polynomial as P


def _from_roots(roots, complex_pairs=(), scale=1.0):
    c = np.polynomial.polynomial.polyfromroots(roots) if len(roots) else np.array([1.0])
    for re, im in complex_pairs:
        c = np.polynomial.polynomial.polymul(c, [re * re + im * im, -2 * re, 1.0])
    return scale * c


def _attainable(c, r):
    """First-order accuracy of a root r of sum c_i x^i in double: rounding of the evaluation over
    |p'(r)| (the root's condition number), with a safety factor."""
    eps = np.finfo(float).eps
    noise = eps * np.polynomial.polynomial.polyval(abs(r), np.abs(c)) * len(c)
    slope = abs(np.polynomial.polynomial.polyval(r, np.polynomial.polynomial.polyder(c)))
    return max(1e-12, 100 * noise / max(slope, 1e-300))


def test_random_known_roots():
    rng = np.random.default_rng(7)
    for _ in range(500):
        k = rng.integers(1, 9)
        roots = np.sort(rng.uniform(-0.5, 1.5, size=k))
        if len(roots) > 1 and np.min(np.diff(roots)) < 1e-3:
            continue  # close pairs have their own test
        pairs = [(rng.uniform(-1, 2), rng.uniform(0.05, 1)) for _ in range(rng.integers(0, 3))]
        c = _from_roots(roots, pairs, scale=10 ** rng.uniform(-6, 6))
        got = P.real_roots(c, 0.0, 1.0)
        want = roots[(roots >= 0) & (roots <= 1)]
        assert len(got) == len(want), (roots, got)
        for g, w in zip(got, want):
            assert abs(g - w) <= _attainable(c, w), (g, w)


@pytest.mark.parametrize("gap", [1e-3, 1e-4, 1e-5])
def test_close_root_pairs(gap):
    """Both roots of a pair are isolated separately (pairs closer than 1e-3 occur at caustic folds)."""
    rng = np.random.default_rng(int(-np.log10(gap)))
    for _ in range(100):
        r0 = rng.uniform(0.1, 0.9)
        others = rng.uniform(-1, 2, size=rng.integers(0, 6))
        others = others[np.abs(others - r0) > 0.05]
        roots = np.concatenate([[r0, r0 + gap], others])
        c = _from_roots(roots)
        got = P.real_roots(c, 0.0, 1.0)
        want = np.sort(roots[(roots >= 0) & (roots <= 1)])
        assert len(got) == len(want), (roots, got)
        for g, w in zip(got, want):
            assert abs(g - w) <= min(gap / 4, _attainable(c, w)), (g, w)


def test_nearly_double_pair_is_not_lost():
    """Closer than double precision can separate: at least one candidate at the pair."""
    rng = np.random.default_rng(9)
    for _ in range(100):
        r0 = rng.uniform(0.1, 0.9)
        c = _from_roots([r0, r0 + 1e-9, rng.uniform(1.5, 3)])
        got = P.real_roots(c, 0.0, 1.0)
        assert 1 <= len(got) <= 2 and np.max(np.abs(got - r0)) < 1e-6, (r0, got)


def test_double_roots_are_reported():
    rng = np.random.default_rng(3)
    for _ in range(200):
        r0 = rng.uniform(0.05, 0.95)
        c = _from_roots([r0, r0, rng.uniform(2, 3)], [(0.3, 0.5)])
        got = P.real_roots(c, 0.0, 1.0)
        assert len(got) >= 1 and np.min(np.abs(got - r0)) < 1e-6, (r0, got)


def test_agrees_with_numpy_on_random_polynomials():
    rng = np.random.default_rng(11)
    for _ in range(300):
        d = rng.integers(1, 13)
        c = rng.normal(size=d + 1)
        ref = np.roots(c[::-1])
        ref = np.sort(ref[(np.abs(ref.imag) < 1e-12) & (ref.real >= 0) & (ref.real <= 1)].real)
        got = P.real_roots(c, 0.0, 1.0)
        # numpy may miss or mis-classify nearly double roots; only compare well-separated cases
        if len(ref) > 1 and np.min(np.diff(ref)) < 1e-4:
            continue
        assert len(got) == len(ref), (c, got, ref)
        np.testing.assert_allclose(got, ref, atol=1e-8)


def test_endpoints_and_errors():
    np.testing.assert_allclose(P.real_roots([0.0, 1.0], 0.0, 1.0), [0.0], atol=1e-15)  # x = 0
    np.testing.assert_allclose(P.real_roots([-1.0, 1.0], 0.0, 1.0), [1.0], atol=1e-15)  # x = 1
    assert len(P.real_roots([1.0, 0.0, 1.0], -5, 5)) == 0
    with pytest.raises(ValueError, match="zero"):
        P.real_roots([0.0, 0.0], 0, 1)
    with pytest.raises(ValueError, match="lo"):
        P.real_roots([1.0, 1.0], 1, 0)
    with pytest.raises(ValueError, match="finite"):
        P.real_roots([np.inf, 1.0], 0, 1)
