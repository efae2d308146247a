"""Refraction at vertex 1 through one rational piece of sqrt (the slides' six pieces): the mapped
(u2, v2) follows the exactly refracted ray up to the approximation's error, which the exact
polish of the solver removes. Checked against numpy ray tracing."""

import numpy as np

from specpoly import _core
from helpers import interp, random_triangle, ray_triangle, scatter, side


def test_refracted_mapping_follows_the_ray():
    rng = np.random.default_rng(3)
    errs = []
    while len(errs) < 300:
        p1, n1 = random_triangle(rng, size=1.0, tilt=0.3)
        p2, n2 = random_triangle(rng, size=1.0, tilt=0.3, center=rng.normal(size=3) * 3)
        P, N = np.array([p1, p2]), np.array([n1, n2])
        a, b = rng.normal(size=3) * 4, rng.normal(size=3) * 4
        if side(p1, n1, a) == 0 or side(p2, n2, b) == 0:
            continue
        uv1 = rng.dirichlet([1, 1, 1])[1:]
        x1, nn = interp(p1, n1, uv1)
        _, nc = interp(p1, n1, [1 / 3, 1 / 3])
        w = (a - x1) / np.linalg.norm(a - x1)
        if np.sign(w @ nn) != np.sign(w @ nc):
            continue  # the mapping takes the crossing direction of the centroid
        ea, eb = (1.0, 1.5) if side(p1, n1, a) > 0 else (1.5, 1.0)
        wt = scatter(w, nn, "T", ea, eb)
        if wt is None:
            continue
        g2 = np.cross(p2[1] - p2[0], p2[2] - p2[0])
        if abs(wt @ g2) < 0.2 * np.linalg.norm(g2):
            continue  # nearly parallel to triangle 2: (u2, v2) amplifies any direction error
        _, uv2 = ray_triangle(x1, wt, p2)
        if np.abs(uv2).max() > 3:
            continue
        got = _core.solver.evaluate_mapping("TR", P, N, np.array([1.5, 1.0]), a, b, uv1[0], uv1[1])
        assert 0 <= got["piece"] <= 5 and 0 <= got["beta_scaled"] <= 1
        errs.append(np.abs(np.array([got["u2"], got["v2"]]) - uv2).max())
    errs = np.array(errs)
    # the pieces' own errors are 5e-4..9e-4 (1.7e-2 near 0), amplified by the geometry
    print(f"refracted mapping: median error {np.median(errs):.2e}, max {errs.max():.2e}")
    assert np.median(errs) < 5e-3 and errs.max() < 0.1, (np.median(errs), errs.max())
