"""Bezout resultants: the slides' worked example and random checks against an independent
resultant from numpy roots (Res(f, g) = lc(f)^deg g * prod g(roots of f))."""

import numpy as np
import pytest

from specpoly import polynomial as P


def test_slides_worked_example():
    # a = u^3 + v^3 + u v - 1, b = u^2 + v^2 - 2 (Fan et al. 2024, slides "A running example")
    a = np.zeros((4, 4))
    a[3, 0], a[0, 3], a[1, 1], a[0, 0] = 1, 1, 1, -1
    b = np.zeros((3, 3))
    b[2, 0], b[0, 2], b[0, 0] = 1, 1, -2
    r = P.bezout_resultant(a, b)
    expected = [-7, -8, 10, 6, -5, -2, 2]  # 2v^6 - 2v^5 - 5v^4 + 6v^3 + 10v^2 - 8v - 7
    np.testing.assert_allclose(r[:7], expected, atol=1e-12)
    np.testing.assert_allclose(r[7:], 0, atol=1e-12)


def _numpy_resultant_at(a, b, v):
    """Resultant in u of a(u, v), b(u, v) at a fixed v, from the roots of a (numpy)."""
    fa = np.array([np.polynomial.polynomial.polyval(v, row) for row in a])
    fb = np.array([np.polynomial.polynomial.polyval(v, row) for row in b])
    roots = np.roots(fa[::-1])
    return fa[-1] ** (len(fb) - 1) * np.prod(np.polynomial.polynomial.polyval(roots, fb)).real


@pytest.mark.parametrize("du,dv", [(2, 2), (3, 2), (4, 3), (6, 2)])
def test_bezout_matches_root_product(du, dv):
    rng = np.random.default_rng(100 + du * 10 + dv)
    for _ in range(20):
        a = rng.normal(size=(du + 1, dv + 1))
        b = rng.normal(size=(du + 1, dv + 1))
        r = P.bezout_resultant(a, b)
        for v in rng.uniform(-1, 1, size=4):
            # Both have u-degree du, so det(Bezout) = +-Res with no leading-coefficient factor.
            ref = _numpy_resultant_at(a, b, v)
            got = np.polynomial.polynomial.polyval(v, r)
            assert abs(abs(got) - abs(ref)) <= 1e-8 * max(1.0, abs(ref)), (got, ref)


def test_bad_coefficient_arrays():
    with pytest.raises(ValueError, match="a"):
        P.bezout_resultant(np.ones(3), np.ones((2, 2)))
    with pytest.raises(ValueError, match="finite"):
        P.bezout_resultant(np.full((2, 2), np.nan), np.ones((2, 2)))
