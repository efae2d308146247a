"""Polynomial machinery of the solver, exposed for tests and for users' own systems.

* ``bezout_resultant(a, b)``: ``a[i][j]`` is the coefficient of ``u^i v^j`` (shape
  ``(deg_u + 1, deg_v + 1)``, ``deg_u <= 6``, ``deg_v <= 12``). Returns the coefficients of
  ``det R(v)`` in increasing degree, where ``R`` is the Bezout matrix of ``a`` and ``b`` with
  respect to ``u`` (METHOD.md section 3.3), expanded exactly.
* ``real_roots(coefficients, lo, hi)``: every real root of ``sum c[i] x^i`` in ``[lo, hi]``,
  increasing (certified isolation: Bernstein subdivision with Descartes' rule of signs).
* ``chebyshev_roots(coefficients, lo, hi, coefficient_error=0)``: the same for a Chebyshev series
  ``sum c[j] T_j(t)`` on ``[lo, hi]`` (up to 128 terms; for high-degree resultants, which the
  monomial basis cannot represent).
"""

import numbers

import numpy as np

from . import _core
from ._api import _real_array

__all__ = ["bezout_resultant", "real_roots", "chebyshev_roots"]


def _coefficients(x, name, ndim):
    arr = np.ascontiguousarray(_real_array(x, name))
    if arr.ndim != ndim:
        raise ValueError(f"{name}: expected a {ndim}-D array of coefficients, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: coefficients must be finite")
    return arr


def bezout_resultant(a, b):
    """Resultant ``det R(v)`` of ``a(u, v)`` and ``b(u, v)`` with respect to ``u``."""
    return _core.polynomial.bezout_resultant(_coefficients(a, "a", 2), _coefficients(b, "b", 2))


def _bounds(lo, hi):
    if not all(isinstance(x, numbers.Real) for x in (lo, hi)) or not (np.isfinite(lo) and np.isfinite(hi)):
        raise ValueError(f"lo, hi: must be finite real numbers, got {lo!r}, {hi!r}")


def real_roots(coefficients, lo=0.0, hi=1.0):
    """Real roots of ``sum coefficients[i] x**i`` on ``[lo, hi]``, in increasing order."""
    c = _coefficients(coefficients, "coefficients", 1)
    _bounds(lo, hi)
    return _core.polynomial.real_roots(c, float(lo), float(hi))


def chebyshev_roots(coefficients, lo=0.0, hi=1.0, coefficient_error=0.0):
    """Real roots on ``[lo, hi]`` of the Chebyshev series ``sum c[j] T_j((2x - lo - hi)/(hi - lo))``."""
    c = _coefficients(coefficients, "coefficients", 1)
    _bounds(lo, hi)
    if not (isinstance(coefficient_error, numbers.Real) and np.isfinite(coefficient_error) and coefficient_error >= 0):
        raise ValueError("coefficient_error: must be finite and >= 0")
    return _core.polynomial.chebyshev_real_roots(c, float(lo), float(hi), float(coefficient_error))
