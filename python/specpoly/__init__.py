"""specpoly: every specular light path, deterministically.

Implements "Specular Polynomials" (Fan et al., SIGGRAPH 2024) over a C++ core. Conventions
(barycentrics, sides, eta, admissibility) are those of METHOD.md, section 2:

* ``x(u, v) = (1-u-v) p0 + u p1 + v p2`` and ``n(u, v)`` likewise from vertex normals;
* normals point to the outside (index 1); a refractive triangle's ``eta`` is its inside index;
* sides are decided by the geometric plane oriented like ``n0 + n1 + n2``;
* a path is admissible when every vertex is inside its triangle, on the right sides, and
  ``|normalize(h) x normalize(n)| <= 1e-9`` with ``h = eta_prev w_prev + eta_next w_next``.
"""

from ._api import BatchResult, Path, SolverConfig, Triangle, solve, solve_batch
from . import polynomial

__all__ = ["Triangle", "Path", "BatchResult", "SolverConfig", "solve", "solve_batch", "polynomial"]
__version__ = "0.1.0"
