"""The rational coordinate mapping of two-vertex chains: the reflected ray from vertex
1 traced into triangle 2 as ratios of polynomials, and the vertex-2 polynomials built on it.
Checked against numpy ray tracing and against forward-built paths."""

import numpy as np
import pytest

from specpoly import _core
from helpers import forward_chain, interp, random_triangle, ray_triangle


def _evaluate(chain, P, N, eta, a, b, uv1):
    return _core.solver.evaluate_mapping(chain, np.ascontiguousarray(P, float), np.ascontiguousarray(N, float),
                                                   np.ascontiguousarray(eta, float), np.asarray(a, float),
                                                   np.asarray(b, float), float(uv1[0]), float(uv1[1]))


def test_mapping_equals_ray_tracing():
    rng = np.random.default_rng(31)
    for _ in range(300):
        p1, n1 = random_triangle(rng, size=10 ** rng.uniform(-2, 1), tilt=0.4)
        p2, n2 = random_triangle(rng, size=10 ** rng.uniform(-2, 1), tilt=0.4, center=rng.normal(size=3) * 3)
        P, N = np.array([p1, p2]), np.array([n1, n2])
        a = rng.normal(size=3) * 5
        b = rng.normal(size=3) * 5
        uv1 = rng.dirichlet([1, 1, 1])[1:]
        x1, nn = interp(p1, n1, uv1)
        w = (x1 - a) / np.linalg.norm(x1 - a)
        w = w - 2 * (w @ nn) * nn
        _, uv2 = ray_triangle(x1, w, p2)
        got = _evaluate("RR", P, N, [1.0, 1.0], a, b, uv1)
        np.testing.assert_allclose([got["u2"], got["v2"]], uv2, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("chain", ["RR", "RT"])
def test_forward_paths_are_common_roots(chain):
    rng = np.random.default_rng(7 + len(chain) + ord(chain[1]))
    eta = np.array([1.0, 1.5])
    done = 0
    while done < 200:
        p1, n1 = random_triangle(rng, size=1.0, tilt=0.3)
        p2, n2 = random_triangle(rng, size=1.0, tilt=0.3, center=rng.normal(size=3) * 2)
        P, N = np.array([p1, p2]), np.array([n1, n2])
        out = forward_chain(rng, P, N, chain, eta)
        if out is None:
            continue
        a, b, uv = out
        got = _evaluate(chain, P, N, eta, a, b, uv[0])
        np.testing.assert_allclose([got["u2"], got["v2"]], uv[1], atol=1e-9)
        # both vertex-2 polynomials vanish there, relative to the size of their terms
        assert abs(got["coplanarity"]) < 1e-10 and abs(got["law"]) < 1e-9, got
        done += 1
