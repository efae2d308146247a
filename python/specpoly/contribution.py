"""What a specular path contributes (METHOD.md section 5), for the renderer and for checking it:
the Jacobian |dA/domega| from the solid angle leaving a point light to the area on the receiver,
through the path's triangles with their interpolated normals (exact, by forward-mode
differentiation of the trace in C++), and Fresnel factors.

With a light of intensity I, the irradiance the path brings to the receiver point is
E = I * T / |dA/domega|, T the product of the Fresnel (or conductor) factors along the chain.
"""

from __future__ import annotations

import numpy as np

from . import _core
from ._api import Path, Triangle, _check_chain, _finite_array

fresnel_dielectric = _core.render.fresnel_dielectric
fresnel_conductor = _core.render.fresnel_conductor


def light_jacobian(chain: str, triangles, path: Path, start, light, receiver_normal) -> dict:
    """|dA/domega| for `path` (a solution of `solve(chain, triangles, start, light)`: its vertices
    are counted from `start`, the receiver point). `receiver_normal`: (3,) the receiver's normal
    at `start` (any length). Returns {"valid", "area" (area per steradian on the receiver plane),
    "landing" (where the traced ray meets that plane: `start` up to rounding), "cos_in" (|cos| of
    incidence per vertex, counted from start)}."""
    chain = _check_chain(chain, "newton")
    triangles = list(triangles)
    if len(triangles) != len(chain) or not all(isinstance(t, Triangle) for t in triangles):
        raise ValueError(f"triangles: chain {chain!r} needs {len(chain)} specpoly.Triangle(s)")
    a = _finite_array(start, "start", (3,))
    L = _finite_array(light, "light", (3,))
    nr = _finite_array(receiver_normal, "receiver_normal", (3,))
    if not np.linalg.norm(nr) > 0:
        raise ValueError("receiver_normal: must be nonzero")
    pts = np.asarray(path.points, float)
    if pts.shape != (len(chain), 3):
        raise ValueError(f"path: expected {len(chain)} vertices, got shape {pts.shape}")
    order = list(range(len(chain)))[::-1]  # trace from the light: the last vertex first
    P = np.ascontiguousarray([triangles[i].p for i in order], float)
    N = np.ascontiguousarray([triangles[i].n for i in order], float)
    eta = np.ascontiguousarray([triangles[i].eta if triangles[i].eta is not None else 1.0 for i in order], float)
    d = pts[-1] - L
    out = _core.render.light_jacobian("".join(chain[i] for i in order), L, d / np.linalg.norm(d), P, N, eta, a, nr,
                                      np.ascontiguousarray(pts[order], float))
    out["landing"] = np.array(out["landing"])
    out["cos_in"] = out["cos_in"][::-1]
    return out
